"""The estimators' names and choices (section 4.3), without the estimators: what an option
check needs, importable without JAX."""

ESTIMATORS = ("reinforce", "reinforce-baseline", "actor-critic", "nstep", "td-lambda", "npg")
BASELINES = ("constant", "running", "critic")
REGULARIZERS = ("log-barrier", "entropy", "none")
# Where the regularizer applies: every state (4.1), or only the states whose critic value is
# <= 0 (``unrewarded``: no positive return seen there yet; ``barrier_mask``).
BARRIER_STATES = ("all", "unrewarded")
