"""The pieces every config is made of: an option with its help text, the checks that name the
offending key, the type check of a TOML value, the nearest valid key, and reading TOML."""

from __future__ import annotations

import difflib
import math
import tomllib
import types
import typing
from dataclasses import MISSING, field, fields
from pathlib import Path

from pgexplore.errors import InvalidArgumentError

MAX_MESSAGE = 300  # a first error a user meets fits on one line


def option(default, help: str, strict: bool = False):
    """A config field with its ``--help`` text. ``strict``: given (not at its default) to a
    method that lacks it, it is an error rather than ignored (a user who gives it means the
    method it belongs to)."""
    return field(default=default, metadata={"help": help, "strict": strict})


def help_of(cls, name: str) -> str:
    return next(f.metadata.get("help", "") for f in fields(cls) if f.name == name)


def defaults(cls) -> dict:
    return {f.name: f.default for f in fields(cls) if f.default is not MISSING}


def toml_name(name: str) -> str:
    """A field's name in TOML files and on the command line (``lambda`` for ``lambda_``)."""
    return "lambda" if name == "lambda_" else name


def field_name(key: str) -> str:
    return "lambda_" if key == "lambda" else key


def one_of(key: str, value, allowed) -> None:
    if value not in allowed:
        raise InvalidArgumentError(f"{key} = {value!r} must be one of {', '.join(allowed)}")


def positive_int(key: str, value, low: int = 1, optional: bool = False) -> None:
    if value is None and optional:
        return
    if isinstance(value, bool) or not isinstance(value, int) or value < low:
        raise InvalidArgumentError(f"{key} = {value!r} must be an integer >= {low}")


def number(key: str, value, lo=None, hi=None, lo_open=False, hi_open=False, optional=False) -> None:
    if value is None and optional:
        return
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise InvalidArgumentError(f"{key} = {value!r} must be a finite number")
    if lo is not None and (value <= lo if lo_open else value < lo):
        raise InvalidArgumentError(f"{key} = {value!r} is out of range")
    if hi is not None and (value >= hi if hi_open else value > hi):
        raise InvalidArgumentError(f"{key} = {value!r} is out of range")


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
    path = Path(path)
    try:
        return tomllib.loads(path.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise InvalidArgumentError(f"no such config file: {path}") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise InvalidArgumentError(f"cannot read {path}: {exc}") from None
    except tomllib.TOMLDecodeError as exc:
        raise InvalidArgumentError(f"{path} is not valid TOML: {exc}") from None


def toml_value(value) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, str):
        return '"' + value.replace("\\", "\\\\").replace('"', '\\"') + '"'
    return repr(value)
