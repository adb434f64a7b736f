"""Gradient estimators of section 4.3 and their diagnostics (Assumption 3.8).

The names below are imported on first use, so that ``pgexplore.estimators.names`` (which the
options' checks read) does not import JAX.
"""

_NAMES = ("BARRIER_STATES", "BASELINES", "ESTIMATORS", "REGULARIZERS")
_ESTIMATORS = ("CriticState", "EstimatorParams", "EstimatorSpec", "barrier_mask", "estimate",
               "estimate_minibatch", "init_critic", "regularizer_gradient", "score_sum")


def __getattr__(name: str):
    if name in _NAMES or name in _ESTIMATORS:
        from importlib import import_module

        module = "names" if name in _NAMES else "estimators"
        value = getattr(import_module(f"pgexplore.estimators.{module}"), name)
        globals()[name] = value
        return value
    raise AttributeError(f"module 'pgexplore.estimators' has no attribute {name!r}")


__all__ = [*_NAMES, *_ESTIMATORS]
