"""The methods, one module each, and the registry that names them (``--algorithm``).

Each module builds a ``protocol.Method``; adding a method is its module, one line here, and
its docs and tests (docs/architecture.md). ``register`` adds one at run time (a method of
your own, or a test's), under pgexplore's own registry only.
"""

from __future__ import annotations

from importlib import import_module

from pgexplore.algorithms.protocol import Method

_HERE = __name__
# --algorithm name -> "module:attribute" of its Method, imported on first use.
REGISTRY: dict[str, str | Method] = {
    "pg": f"{_HERE}.pg:PG",
    "phased": f"{_HERE}.pg:PHASED",
    "pg-bonus": f"{_HERE}.pg_bonus:METHOD",
    "explore": f"{_HERE}.explore:METHOD",
    "maxent": f"{_HERE}.maxent:METHOD",
    "pcpg": f"{_HERE}.pcpg:METHOD",
    "random": f"{_HERE}.random:METHOD",
    "qlearning": f"{_HERE}.qlearning:METHOD",
    "ucb-q": f"{_HERE}.ucb_q:METHOD",
    "ucbvi": f"{_HERE}.ucbvi:METHOD",
    "optimistic-npg": f"{_HERE}.optimistic_npg:METHOD",
    "psrl": f"{_HERE}.psrl:METHOD",
    "rlsvi": f"{_HERE}.rlsvi:METHOD",
}


def get(name: str) -> Method:
    """The method registered as ``name``."""
    entry = REGISTRY[name]
    if isinstance(entry, str):
        module, attr = entry.split(":")
        entry = REGISTRY[name] = getattr(import_module(module), attr)
    return entry


def register(name: str, method: Method | str) -> None:
    """Make ``method`` (a Method, or "module:attribute") runnable as ``--algorithm name``."""
    REGISTRY[name] = method


def names() -> tuple[str, ...]:
    return tuple(REGISTRY)
