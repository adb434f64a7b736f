"""The engine every method runs on: the run's config and options, the registry, the loop they
share, the driver, the program, placement on devices, records, resets, metrics and summary.
It imports nothing from ``pgexplore.methods`` (a test checks it): the registry names the
methods as strings.

The names below are imported on first use, so that ``pgexplore.engine.options`` (which the
exact side's command line reads) does not import JAX.
"""

from pgexplore.lazy import lazy_getattr

_LAZY = {"RunConfig": "pgexplore.engine.config", "load_toml": "pgexplore.engine.config",
         "prepare": "pgexplore.engine.program", "run": "pgexplore.engine.driver",
         "summarize": "pgexplore.engine.summary"}


__getattr__ = lazy_getattr(__name__, _LAZY)


__all__ = ["RunConfig", "load_toml", "prepare", "run", "summarize"]
