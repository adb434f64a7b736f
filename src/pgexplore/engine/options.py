"""The pieces every config is made of: an option with its help text and declared range check
(naming the offending key), the type check of a TOML value, the nearest valid key, and reading TOML."""

from __future__ import annotations

import difflib
import math
import tomllib
import types
import typing
from dataclasses import MISSING, field, fields
from pathlib import Path
from typing import NamedTuple

from pgexplore.errors import InvalidArgumentError

MAX_MESSAGE = 300  # a first error a user meets fits on one line


def option(default, help: str, check=None, strict: bool = False, instead: str = "",
           was: str = ""):
    """A config field with its ``--help`` text and its range check (``OneOf``, ``Int``, ``Num``;
    run by ``check_fields``). ``strict``: given (not at its default) to a method that lacks
    it, it is an error rather than ignored (a user who gives it means the method it belongs
    to); ``instead``: the key that error suggests for the other methods; ``was``: the key's
    old, prefixed spelling (``bonus_scale`` for UCBVI's ``bonus_scale``), still read
    (``config.renamed``) with a one-line notice."""
    return field(default=default, metadata={"help": help, "check": check, "strict": strict,
                                            "instead": instead, "was": was})


def help_of(cls, name: str) -> str:
    return next(f.metadata.get("help", "") for f in fields(cls) if f.name == name)


def defaults(cls) -> dict:
    return {f.name: f.default for f in fields(cls) if f.default is not MISSING}


def toml_name(name: str) -> str:
    """A field's name in TOML files and on the command line (``lambda`` for ``lambda_``)."""
    return "lambda" if name == "lambda_" else name


def field_name(key: str) -> str:
    return "lambda_" if key == "lambda" else key


class RenamedOptionWarning(FutureWarning):
    """An option given by its old, prefixed key (``option(was=...)``): read as the new one."""


class OneOf(NamedTuple):
    """The names a string option may take."""

    allowed: tuple

    def __call__(self, key: str, value) -> None:
        if value not in self.allowed:
            raise InvalidArgumentError(f"{key} = {value!r} must be one of {', '.join(self.allowed)}")


class Int(NamedTuple):
    """An integer option's least value, and optionally its largest."""

    low: int = 1
    high: int | None = None

    def __call__(self, key: str, value) -> None:
        if isinstance(value, bool) or not isinstance(value, int) or value < self.low:
            raise InvalidArgumentError(f"{key} = {value!r} must be an integer >= {self.low}")
        if self.high is not None and value > self.high:
            raise InvalidArgumentError(f"{key} = {value!r} is over its cap of {self.high:,}")


FLOAT32_MAX = 3.4028234663852886e38


class Num(NamedTuple):
    """A number option's range: lo and hi (None: unbounded), each closed or open; ``finite``
    False lets +inf through (a bound that means "none")."""

    lo: float | None = None
    hi: float | None = None
    lo_open: bool = False
    hi_open: bool = False
    finite: bool = True

    def __call__(self, key: str, value) -> None:
        if (isinstance(value, bool) or not isinstance(value, (int, float)) or math.isnan(value)
                or (self.finite and not math.isfinite(value))):
            raise InvalidArgumentError(f"{key} = {value!r} must be a {'finite ' * self.finite}number")
        if math.isfinite(value) and abs(value) > FLOAT32_MAX:
            # the engine computes in float32: 1e308 would become inf in its first step
            raise InvalidArgumentError(f"{key} = {value!r} is beyond float32's range "
                                       f"({FLOAT32_MAX:.3g}), in which the engine computes")
        if self.lo is not None and (value <= self.lo if self.lo_open else value < self.lo):
            raise InvalidArgumentError(f"{key} = {value!r} is out of range {self._range()}")
        if self.hi is not None and (value >= self.hi if self.hi_open else value > self.hi):
            raise InvalidArgumentError(f"{key} = {value!r} is out of range {self._range()}")

    def _range(self) -> str:
        lo = "-inf" if self.lo is None else f"{self.lo:g}"
        hi = "inf" if self.hi is None else f"{self.hi:g}"
        return f"{'(' if self.lo_open or self.lo is None else '['}{lo}, {hi}" \
               f"{')' if self.hi_open or self.hi is None else ']'}"


def check_fields(config) -> None:
    """Each field's declared check (``option(check=...)``), in declaration order; a None passes
    where the field's default is None (left to a preset or a formula)."""
    for f in fields(config):
        check = f.metadata.get("check")
        value = getattr(config, f.name)
        if check is None or (value is None and f.default is None):
            continue
        check(toml_name(f.name), value)


def unknown(kind: str, name: str, known, source: str = "") -> InvalidArgumentError:
    """"unknown key 'episodez' (did you mean 'episodes'?)", one line of at most MAX_MESSAGE."""
    near = difflib.get_close_matches(name, sorted(known), n=1, cutoff=0.6)
    hint = f" (did you mean {near[0]!r}?)" if near else ""
    text = f"{source + ': ' if source else ''}unknown {kind} {name!r}{hint}"
    if len(text) > MAX_MESSAGE:
        text = text[:MAX_MESSAGE - 3] + "..."
    return InvalidArgumentError(text)


def coerce(key: str, value: object, ann: object) -> object:
    """Check a TOML value's type against an annotation (ints for floats are fine; a Path takes
    a string; a list checks each item)."""
    args = typing.get_args(ann) if typing.get_origin(ann) in (types.UnionType, typing.Union) else (ann,)
    for t in args:
        if t is type(None) and value is None:
            return None
        if t is bool and isinstance(value, bool):
            return value
        if t is int and isinstance(value, int) and not isinstance(value, bool):
            return value
        if t is float and isinstance(value, (int, float)) and not isinstance(value, bool):
            return float(value)
        if t is str and isinstance(value, str):
            return value
        if t is Path and isinstance(value, str):
            return Path(value)
        if typing.get_origin(t) is list and isinstance(value, list):
            return [coerce(key, v, typing.get_args(t)[0]) for v in value]
    names = " or ".join(getattr(t, "__name__", str(t)) for t in args if t is not type(None))
    raise InvalidArgumentError(f"config key {key!r} must be {names}, got {value!r}")


def read_toml(path: str | Path) -> dict:
    """A TOML file as a dict; a missing, unreadable or invalid file is an error naming it."""
    from pgexplore.inputs import read_text

    path = Path(path)
    text = read_text(path, InvalidArgumentError, "config file")
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise InvalidArgumentError(f"{path} is not valid TOML: {exc}") from None
    except RecursionError:
        raise InvalidArgumentError(f"{path} nests too deep to parse") from None


def toml_value(value) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, str):
        return '"' + value.replace("\\", "\\\\").replace('"', '\\"') + '"'
    return repr(value)
