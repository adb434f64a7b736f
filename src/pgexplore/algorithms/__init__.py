"""The methods (Algorithms 1, 2 and 5 of thesis chapter 5, Algorithm 4 being the first stage
of 5, and the field's baselines), the loop they share, and the driver that runs them.

The names below are imported on first use, so that ``pgexplore.algorithms.options`` (which the
exact side's command line reads) does not import JAX.
"""

_LAZY = {"RunConfig": "pgexplore.algorithms.config", "load_toml": "pgexplore.algorithms.config",
         "prepare": "pgexplore.algorithms.program", "run": "pgexplore.algorithms.driver",
         "summarize": "pgexplore.algorithms.summary"}


def __getattr__(name: str):
    if name in _LAZY:
        from importlib import import_module

        value = getattr(import_module(_LAZY[name]), name)
        globals()[name] = value
        return value
    raise AttributeError(f"module 'pgexplore.algorithms' has no attribute {name!r}")


__all__ = ["RunConfig", "load_toml", "prepare", "run", "summarize"]
