"""Run the methods (Algorithms 1, 2 and 5 of thesis chapter 5, Algorithm 4 being the first
stage of 5, and the field's baselines): the public entry points of ``pgexplore.engine``,
``RunConfig``, ``load_toml``, ``prepare``, ``run`` and ``summarize``, imported on first use (so
that importing this module imports no JAX)."""

from pgexplore.engine import _LAZY
from pgexplore.lazy import lazy_getattr

__getattr__ = lazy_getattr(__name__, _LAZY)
__all__ = list(_LAZY)
