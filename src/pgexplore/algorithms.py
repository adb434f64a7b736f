"""Run the methods (Algorithms 1, 2 and 5 of thesis chapter 5, Algorithm 4 being the first
stage of 5, and the field's baselines): the public entry points of ``pgexplore.engine``,
``RunConfig``, ``load_toml``, ``prepare``, ``run`` and ``summarize``, imported on first use (so
that importing this module imports no JAX)."""

_NAMES = ("RunConfig", "load_toml", "prepare", "run", "summarize")


def __getattr__(name: str):
    if name in _NAMES:
        from pgexplore import engine

        value = getattr(engine, name)
        globals()[name] = value
        return value
    raise AttributeError(f"module 'pgexplore.algorithms' has no attribute {name!r}")


__all__ = list(_NAMES)
