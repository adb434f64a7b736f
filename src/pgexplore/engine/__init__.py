"""The engine every method runs on: the run's config and options, the registry, the loop they
share, the driver, the program, placement on devices, records, resets, metrics and summary.
It imports nothing from ``pgexplore.methods`` (a test checks it): the registry names the
methods as strings.

The names below are imported on first use, so that ``pgexplore.engine.options`` (which the
exact side's command line reads) does not import JAX.
"""

_LAZY = {"RunConfig": "pgexplore.engine.config", "load_toml": "pgexplore.engine.config",
         "prepare": "pgexplore.engine.program", "run": "pgexplore.engine.driver",
         "summarize": "pgexplore.engine.summary"}


def __getattr__(name: str):
    if name in _LAZY:
        from importlib import import_module

        value = getattr(import_module(_LAZY[name]), name)
        globals()[name] = value
        return value
    raise AttributeError(f"module 'pgexplore.engine' has no attribute {name!r}")


__all__ = ["RunConfig", "load_toml", "prepare", "run", "summarize"]
