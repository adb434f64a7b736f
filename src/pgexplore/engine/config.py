"""The run configuration: what every run shares, plus the options of its method.

``RunConfig`` holds the MDP, the sampling model, runs, budget, seed, gamma, metrics and
checkpoints; ``options`` holds the method's own frozen dataclass (``Method.config``, e.g.
``ExploreConfig``). Flat keyword arguments and flat TOML files keep working: a key that
belongs to the run's method goes to its options; a key of another method is ignored (one
sweep file serves several methods), except a ``strict`` one (``options.option``) given away
from its default, which is refused. TOML files may also use tables, ``[run]`` for the shared keys and one
named after a method (``[explore]``) for its options; the run's method picks its own table.
Unknown keys, wrong types and conflicting options are errors that name the key.
"""

from __future__ import annotations

import typing
import warnings
from dataclasses import asdict, dataclass, fields, replace
from pathlib import Path

from pgexplore.engine import registry
from pgexplore.engine.options import (
    Int,
    Num,
    OneOf,
    RenamedOptionWarning,
    check_fields,
    coerce,
    defaults,
    field_name,
    option,
    read_toml,
    toml_name,
    toml_value,
    unknown,
)
from pgexplore.errors import InvalidArgumentError

SAMPLINGS = ("start", "uniform", "generative")
# The discounted setting of the thesis, or the finite-horizon episodic one of the peers'
# papers (Azar et al. 2017, Osband et al. 2013): ``engine.program.prepare``, docs/algorithms.md.
SETTINGS = ("discounted", "finite")
# A run's curves hold about this many bytes per run and recorded episode (eight float64
# columns), checked against the memory cap before anything runs.
CURVE_BYTES = 64
MAX_MEMORY_BYTES = 16 << 30


def max_memory_bytes() -> int:
    """The cap on a run's estimated memory: ``PGEXPLORE_MAX_MEMORY_BYTES`` if set (bytes),
    else MAX_MEMORY_BYTES (16 GiB)."""
    import os

    text = os.environ.get("PGEXPLORE_MAX_MEMORY_BYTES", "")
    return int(text) if text.isdigit() else MAX_MEMORY_BYTES


@dataclass(frozen=True, init=False)
class RunConfig:
    """What ``pgexplore run`` runs. Sizes: runs, episodes (the budget in calls to the real
    sampling model, exploration included). ``options``: the method's own config; any of its
    fields can also be given here by name (``RunConfig(algorithm=NAME, key=value)``);
    it is read back from the options (``config.options.explore_steps``): no attribute of the
    run stands for an option."""

    mdp: str = option("crossroads:depth=10", "built-in spec (e.g. crossroads:depth=20) or "
                                             ".json/.npz file")
    algorithm: str = option(registry.DEFAULT, "the method: each has its panel of options below")
    sampling: str = option("start", "start (s0-reset) | uniform | generative", OneOf(SAMPLINGS))
    rho: str = option("start", "error distribution: start | uniform", OneOf(("start", "uniform")))
    setting: str = option("discounted", "discounted: (1.11)'s normalized values | finite: "
                                         "episodes of exactly H = --horizon steps, a policy "
                                         "per step, values the H-step sum", OneOf(SETTINGS))
    gamma: float | None = option(None, "discount in [0, 1) (default: the MDP's); finite "
                                       "setting: in [0, 1], default 1", Num(0, 1))
    runs: int = option(10, "independent runs R (one batch)", Int())
    episodes: int = option(1000, "budget: calls to the real sampling model", Int())
    seed: int = option(0, "root seed; run i uses fold_in(seed, i)", Int(0, 2**32 - 1))
    metrics: bool = option(True, "exact V^pi_k(rho), err and regret on a grid of episodes")
    metrics_every: int | None = option(None, "metric grid: every K-th episode and the last (default: "
                                             "at most ~500 points and about 20% of the run's time)",
                                       Int())
    regret: str = option("truncated", "regret terms: truncated, V* - V_H (5.2) | full, V* - V "
                                      "(1.30), no H-step evaluation", OneOf(("truncated", "full")))
    checkpoint_every: int = option(1000, "episodes between checkpoints (and jit chunk size)", Int())
    record_every: int = option(1, "keep every k-th episode in curves", Int())
    options: object = None

    def __init__(self, *, options=None, **given) -> None:
        shared = {f.name for f in fields(RunConfig)} - {"options"}
        values = {**defaults(RunConfig), **{k: v for k, v in given.items() if k in shared}}
        for key, value in values.items():
            object.__setattr__(self, key, value)
        OneOf(registry.names())("algorithm", self.algorithm)
        cls = registry.config_of(self.algorithm)
        own = {k: v for k, v in given.items() if k not in shared}
        object.__setattr__(self, "options", _method_options(self.algorithm, cls, options, own))
        self._check()

    def _check(self) -> None:
        check_fields(self)
        if not isinstance(self.mdp, str) or not self.mdp:
            raise InvalidArgumentError(f"mdp = {self.mdp!r} must be a spec or a file path")
        if self.gamma == 1 and self.setting != "finite":
            raise InvalidArgumentError("gamma = 1.0 is outside [0, 1): the discounted setting "
                                       "needs gamma < 1 (setting = finite allows 1)")
        if self.setting == "finite" and getattr(self.options, "horizon", None) is None:
            raise InvalidArgumentError("setting = finite needs horizon = H (--horizon H), the "
                                       "length of every episode")
        points = self.runs * -(-self.episodes // self.record_every)
        if points * CURVE_BYTES > max_memory_bytes():
            raise InvalidArgumentError(
                f"runs = {self.runs:,} x episodes = {self.episodes:,} / record_every = "
                f"{self.record_every:,} gives curves of about {points * CURVE_BYTES / 2**30:,.1f} "
                f"GiB, over the cap of {max_memory_bytes() / 2**30:,.1f} GiB (set "
                "PGEXPLORE_MAX_MEMORY_BYTES to lift it, or keep fewer points with record_every)")
        check = getattr(self.options, "check_run", None)
        if check is not None:
            check(self)

    def resolved(self) -> RunConfig:
        """The same config with the method's open choices (None) filled in by its preset."""
        return replace(self, options=self.options.resolved())

    def to_dict(self) -> dict:
        """The shared keys and the method's options, flat (TOML names), None left out."""
        d = {k: v for k, v in asdict(self).items() if k != "options"}
        d.update(asdict(self.options))
        return {toml_name(k): v for k, v in d.items() if v is not None}

    def replace(self, **changes) -> RunConfig:
        """A copy with ``changes`` (shared keys or the method's options, by name); a new
        ``algorithm`` keeps the options the two methods share."""
        shared = {f.name: getattr(self, f.name) for f in fields(self) if f.name != "options"}
        own = asdict(self.options)
        return RunConfig(**{**shared, **own, **changes})


def _method_options(algorithm: str, cls: type, options, own: dict):
    """The method's options from an ``options`` object and/or flat keys."""
    if options is not None and not isinstance(options, cls):
        raise InvalidArgumentError(f"options of algorithm {algorithm!r} must be a {cls.__name__}, "
                                   f"got {type(options).__name__}")
    mine = {f.name for f in fields(cls)}
    old = renamed()
    for key in [k for k in own if k not in mine and k in old]:  # the old, prefixed spellings
        method, new = read_renamed(key, None, "RunConfig")
        value = own.pop(key)
        if method == algorithm:
            own.setdefault(new, value)
    other = {k: v for k, v in own.items() if k not in mine}
    for key, value in other.items():
        owned = {name: f for name, c in all_configs().items() for f in fields(c) if f.name == key}
        if not owned:
            raise unknown("key", toml_name(key), all_keys())
        f = next(iter(owned.values()))
        if f.metadata.get("strict") and value != f.default:
            raise InvalidArgumentError(f"{toml_name(key)} = {value!r} applies to algorithm "
                                       f"{', '.join(list(owned)[:4])}, not {algorithm!r}"
                                       + (f"; use {f.metadata['instead']}"
                                          if f.metadata.get("instead") else ""))
    kept = {k: v for k, v in own.items() if k in mine}
    return replace(options, **kept) if options is not None else cls(**kept)


def all_configs() -> dict[str, type]:
    """Each registered method's options class."""
    return {name: registry.config_of(name) for name in registry.names()}


def all_keys() -> set[str]:
    """Every key a config file or the command line takes (TOML names)."""
    keys = {toml_name(f.name) for f in fields(RunConfig) if f.name != "options"}
    for cls in all_configs().values():
        keys |= {toml_name(f.name) for f in fields(cls)}
    return keys


def renamed() -> dict[str, tuple[str, str]]:
    """Each old, prefixed key (``bonus_scale``) -> (its method, its key in the method's
    table: ``bonus_scale``), from the options' ``was`` (``options.option``)."""
    return {f.metadata["was"]: (name, f.name) for name, cls in all_configs().items()
            for f in fields(cls) if f.metadata.get("was")}


def read_renamed(key: str, table: str | None, source: str) -> tuple[str, str]:
    """(method, new key) of an old key, with its one-line notice (``RenamedOptionWarning``);
    in another method's table it is an error naming the table it belongs to."""
    method, new = renamed()[key]
    if table is not None and table != method:
        raise InvalidArgumentError(f"{source}: {key} is an option of {method!r}, not of {table!r}")
    warnings.warn(RenamedOptionWarning(
        f"{source}: {key} is now {new} in [{method}] (--{new.replace('_', '-')} with "
        f"--algorithm {method}); read as that"), stacklevel=3)
    return method, new


def key_types() -> dict[str, object]:
    """The annotation of each key (field names), shared and every method's."""
    out = {}
    for cls in (*all_configs().values(), RunConfig):
        out.update(typing.get_type_hints(cls))
    out.pop("options", None)
    out.pop("PRESETS", None)
    return out


def config_from_mapping(data: dict, source: str = "config", table: str | None = None,
                        nested: bool = False) -> dict:
    """Validate a mapping of config keys (TOML names, flat or in ``[run]`` / ``[<method>]``
    tables) and return RunConfig keyword arguments. A method's table is kept whole under
    ``"<table> NAME"`` until the run's algorithm is known (``build``); an old, prefixed key
    (``renamed``) goes to its method's table, with a notice."""
    types_ = key_types()
    names = registry.names()
    old = renamed()
    out: dict = {}
    mine = None
    if table is not None:  # a method's table holds the shared keys and its own options
        mine = ({f.name for f in fields(RunConfig)} - {"options"}) | {
            f.name for f in fields(registry.config_of(table))}
    for key, value in data.items():
        if isinstance(value, dict) and nested:
            raise InvalidArgumentError(f"{source}: [{key}] is a table inside a table; tables "
                                       "do not nest (use [run] and one [METHOD] each)")
        if isinstance(value, dict) and table is None and (key == "run" or key in names):
            inner = config_from_mapping(value, f"{source} [{key}]", None if key == "run" else key,
                                        nested=True)
            if key == "run":
                out.update(inner)
            else:
                tab = out.setdefault(f"<table> {key}", {})
                tab.update({k: v for k, v in inner.items() if k != f"<table> {key}"})
                tab.update(inner.get(f"<table> {key}", {}))
            continue
        if isinstance(value, dict):
            raise unknown("table", key, {"run", *names}, source)
        if key in old:
            method, new = read_renamed(key, table, source)
            tab = out if table is not None else out.setdefault(f"<table> {method}", {})
            tab[new] = _coerce(key, value, types_[new], source)
            continue
        name = field_name(key)
        if name not in types_ or key == "lambda_":
            raise unknown("key", key, all_keys(), source)
        if mine is not None and name not in mine:
            owners = sorted(n for n, c in all_configs().items()
                            if name in {f.name for f in fields(c)})
            raise InvalidArgumentError(f"{source}: {key!r} is not an option of {table} (it is "
                                       f"{', '.join(owners)}'s); move it to that table")
        out[name] = _coerce(key, value, types_[name], source)
    return out


def _coerce(key: str, value, ann, source: str):
    """``options.coerce``, its error naming the file (or "command line") it came from."""
    try:
        return coerce(key, value, ann)
    except InvalidArgumentError as exc:
        raise InvalidArgumentError(f"{source}: {exc}") from None


def build(*layers: dict) -> RunConfig:
    """A RunConfig from ``config_from_mapping`` layers, later layers winning: the flat keys
    first, then the run's method's table of each layer in order."""
    flat: dict = {}
    for layer in layers:
        flat.update({k: v for k, v in layer.items() if not k.startswith("<table> ")})
    algorithm = flat.get("algorithm", defaults(RunConfig)["algorithm"])
    merged: dict = {}
    for layer in layers:
        merged.update({k: v for k, v in layer.items() if not k.startswith("<table> ")})
        merged.update(layer.get(f"<table> {algorithm}", {}))
    return RunConfig(**merged)


def load_toml(path: str | Path) -> dict:
    """Read a TOML config file into ``build``'s layer (errors name the key)."""
    return config_from_mapping(read_toml(path), str(path))


def to_toml(config: RunConfig) -> str:
    """The config as TOML: ``[run]`` and the method's table."""
    shared = {f.name for f in fields(RunConfig)} - {"options"}
    run = {k: v for k, v in config.to_dict().items() if field_name(k) in shared}
    own = {toml_name(k): v for k, v in asdict(config.options).items() if v is not None}
    lines = ["[run]"] + [f"{k} = {toml_value(v)}" for k, v in run.items()]
    lines += ["", f'[{config.algorithm}]'] + [f"{k} = {toml_value(v)}" for k, v in own.items()]
    return "\n".join(lines) + "\n"
