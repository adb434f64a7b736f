"""The value family: random, Q-learning, UCB-Q, UCBVI, optimistic NPG, PSRL and RLSVI, one
module each, on what the family shares (``family.py``: a Learner, a Host and a Policy
composed into a Method; ``optimism.py``: the counts' model and its backups), with their
options (``config.py``). Importing the package imports no JAX (the options are read first)."""
