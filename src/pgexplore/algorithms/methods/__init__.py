"""The methods, one module each, and the registry that names them (``--algorithm``).

Each module builds a ``protocol.Method``; adding a method is its module, one line here, and
its docs and tests (docs/architecture.md). ``register`` adds one at run time (a method of
your own, or a test's), under pgexplore's own registry only.
"""

from __future__ import annotations

from importlib import import_module
from typing import TYPE_CHECKING

if TYPE_CHECKING:  # the protocol imports JAX; the registry and the options do not
    from pgexplore.algorithms.protocol import Method

_HERE = __name__
# --algorithm name -> "module:attribute" of its Method, imported on first use.
REGISTRY: dict[str, str | Method] = {
    "pg-bonus": f"{_HERE}.pg_bonus:METHOD",
    "explore": f"{_HERE}.explore:METHOD",
    "maxent": f"{_HERE}.maxent:METHOD",
    "pcpg": f"{_HERE}.pcpg:METHOD",
    "pg": f"{_HERE}.pg:PG",
    "phased": f"{_HERE}.pg:PHASED",
    "random": f"{_HERE}.random:METHOD",
    "qlearning": f"{_HERE}.qlearning:METHOD",
    "ucb-q": f"{_HERE}.ucb_q:METHOD",
    "ucbvi": f"{_HERE}.ucbvi:METHOD",
    "optimistic-npg": f"{_HERE}.optimistic_npg:METHOD",
    "psrl": f"{_HERE}.psrl:METHOD",
    "rlsvi": f"{_HERE}.rlsvi:METHOD",
}

# The methods ``pgexplore benchmark`` leaves out (its columns are every other registered
# method, in the registry's order): ``phased`` is Algorithm 2, the phased doubling schedule of
# Algorithm 1 with restarts, a variant of ``pg``, which the grid measures itself.
NOT_BENCHMARKED = frozenset({"phased"})


# --algorithm name -> its options class in ``configs`` (no JAX: the command line's option table
# and its checks read these before the engine loads). A method registered at run time names
# its options through its Method (``config``).
CONFIGS: dict[str, str] = {
    "pg": "PGConfig", "phased": "PhasedConfig", "pg-bonus": "PgBonusConfig",
    "explore": "ExploreConfig", "maxent": "MaxentConfig", "pcpg": "PcpgConfig",
    "random": "ValueConfig", "qlearning": "QLearningConfig", "ucb-q": "UcbQConfig",
    "ucbvi": "UcbviConfig", "optimistic-npg": "OptimisticNpgConfig", "psrl": "PsrlConfig",
    "rlsvi": "RlsviConfig",
}


def config_of(name: str) -> type:
    """The options class of the method registered as ``name``, without importing the method
    (and JAX) where ``CONFIGS`` names it."""
    if name in CONFIGS and isinstance(REGISTRY.get(name), str):
        from pgexplore.algorithms.methods import configs

        return getattr(configs, CONFIGS[name])
    return get(name).config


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


def benchmarked() -> tuple[str, ...]:
    """The benchmark's methods: every registered one not in ``NOT_BENCHMARKED``."""
    return tuple(n for n in REGISTRY if n not in NOT_BENCHMARKED)
