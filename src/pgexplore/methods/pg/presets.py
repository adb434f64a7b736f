"""The policy-gradient family's presets as plain values: the choices a config leaves open (None)
filled in by its ``preset`` (``theory`` or ``practical``; ``PRESETS`` of each config in
``config.py``, ``resolved()``). A given value always wins over its preset's."""


# The thesis as written: REINFORCE (4.10), one trajectory per decaying step (Theorem 5.1),
# the barrier (4.1) at every state, the running baseline over every visit.
THESIS = {"estimator": "reinforce", "step_rule": "decay", "minibatch": 1, "barrier_states": "all",
          "baseline_window": 0}


# REINFORCE with a running baseline, minibatches of 4 and the rms step.
PRACTICAL = {**THESIS, "estimator": "reinforce-baseline", "step_rule": "rms", "minibatch": 4}
