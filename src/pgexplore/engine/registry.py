"""The registry of methods (``--algorithm``): one line per method, naming its module and its
options class together.

Each method's module builds a ``protocol.Method``; adding a method is its module, one line
here, and its docs and tests (docs/architecture.md). ``register`` adds one at run time (a
method of your own, or a test's), under pgexplore's own registry only. The engine names no
method anywhere else: the lines below are strings, imported on first use, so that the options
(and the command line's checks) load without JAX and without the methods.
"""

from __future__ import annotations

from importlib import import_module
from typing import TYPE_CHECKING, NamedTuple

if TYPE_CHECKING:  # the protocol imports JAX; the registry and the options do not
    from pgexplore.engine.protocol import Method


class Entry(NamedTuple):
    """A built-in method: its Method and its options class, each as "module:attribute"."""

    method: str
    config: str


_PG, _EX, _VA = "pgexplore.methods.pg", "pgexplore.methods.explore", "pgexplore.methods.value"
# --algorithm name -> its Entry (a built-in) or its Method (registered at run time).
REGISTRY: dict[str, Entry | Method] = {
    "pg-bonus": Entry(f"{_PG}.bonus:METHOD", f"{_PG}.config:PgBonusConfig"),
    "explore": Entry(f"{_EX}.method:METHOD", f"{_EX}.config:ExploreConfig"),
    "maxent": Entry(f"{_EX}.maxent:METHOD", f"{_EX}.config:MaxentConfig"),
    "pcpg": Entry(f"{_EX}.pcpg:METHOD", f"{_EX}.config:PcpgConfig"),
    "pg": Entry(f"{_PG}.policy_gradient:PG", f"{_PG}.config:PGConfig"),
    "phased": Entry(f"{_PG}.policy_gradient:PHASED", f"{_PG}.config:PhasedConfig"),
    "random": Entry(f"{_VA}.random:METHOD", f"{_VA}.config:ValueConfig"),
    "qlearning": Entry(f"{_VA}.qlearning:METHOD", f"{_VA}.config:QLearningConfig"),
    "ucb-q": Entry(f"{_VA}.ucb_q:METHOD", f"{_VA}.config:UcbQConfig"),
    "ucbvi": Entry(f"{_VA}.ucbvi:METHOD", f"{_VA}.config:UcbviConfig"),
    "optimistic-npg": Entry(f"{_VA}.optimistic_npg:METHOD", f"{_VA}.config:OptimisticNpgConfig"),
    "psrl": Entry(f"{_VA}.psrl:METHOD", f"{_VA}.config:PsrlConfig"),
    "rlsvi": Entry(f"{_VA}.rlsvi:METHOD", f"{_VA}.config:RlsviConfig"),
}

# The method a run runs when it names none (Algorithm 1).
DEFAULT = "pg"

# The methods ``pgexplore benchmark`` leaves out (its columns are every other registered
# method, in the registry's order): ``phased`` is Algorithm 2, the phased doubling schedule of
# Algorithm 1 with restarts, a variant of ``pg``, which the grid measures itself.
NOT_BENCHMARKED = frozenset({"phased"})

_LOADED: dict[str, Method] = {}


def _attribute(path: str):
    module, attr = path.split(":")
    return getattr(import_module(module), attr)


def config_of(name: str) -> type:
    """The options class of the method registered as ``name``, without importing the method
    (and JAX) where it is a built-in."""
    entry = REGISTRY[name]
    return _attribute(entry.config) if isinstance(entry, Entry) else entry.config


def get(name: str) -> Method:
    """The method registered as ``name``."""
    entry = REGISTRY[name]
    if not isinstance(entry, Entry):
        return entry
    if name not in _LOADED:
        _LOADED[name] = _attribute(entry.method)
    return _LOADED[name]


def register(name: str, method: Method | str) -> None:
    """Make ``method`` (a Method, or "module:attribute") runnable as ``--algorithm name``."""
    REGISTRY[name] = _attribute(method) if isinstance(method, str) else method
    _LOADED.pop(name, None)


def names() -> tuple[str, ...]:
    return tuple(REGISTRY)


def benchmarked() -> tuple[str, ...]:
    """The benchmark's methods: every registered one not in ``NOT_BENCHMARKED``."""
    return tuple(n for n in REGISTRY if n not in NOT_BENCHMARKED)
