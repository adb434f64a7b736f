"""The policy-gradient family: Algorithms 1 and 2 (``policy_gradient.py``) and pg-bonus, with
their options (``config.py``), presets, schedule and step rules (``schedule.py``) and the
update (``steps.py``). Algorithm 5's family (``methods.explore``) builds on them. Importing the
package imports no JAX (the options are read first)."""
