"""Built-in MDPs by name, and spec strings ``NAME`` or ``NAME:key=value,key=value``.

Parameter types come from each factory's annotations: int, float, bool (true/false/1/0/yes/no),
str, ``int | None`` (``none``), and tuples written with ``/`` between items
(``multipath:lengths=2/4/8``). Every MDP also takes ``reward_noise=SIGMA``: Gaussian reward
noise of standard deviation SIGMA on every pair (``FiniteMDP.reward_noise``; the exact side
keeps the mean rewards); a factory that declares the parameter itself (``deepsea``) reads it.
"""

from __future__ import annotations

import inspect
import types
import typing
from collections.abc import Callable
from dataclasses import dataclass

from pgexplore.envs.combination_lock import combination_lock
from pgexplore.envs.crossroads import crossroads
from pgexplore.envs.deepsea import deepsea
from pgexplore.envs.gridworld import gridworld
from pgexplore.envs.multipath import multipath
from pgexplore.envs.nonconcave import nonconcave
from pgexplore.envs.random_mdp import random_mdp, random_sparse
from pgexplore.envs.recycling import recycling_robot, recycling_robot_levels
from pgexplore.envs.riverswim import riverswim
from pgexplore.envs.stochastic_chain import stochastic_chain
from pgexplore.envs.toy_text import cliffwalking, frozenlake, taxi
from pgexplore.errors import InvalidArgumentError, SpecError
from pgexplore.mdp.finite import FiniteMDP
from pgexplore.mdp.sparse import SparseMDP

REGISTRY: dict[str, Callable[..., FiniteMDP | SparseMDP]] = {
    "recycling": recycling_robot,
    "recycling-levels": recycling_robot_levels,
    "gridworld": gridworld,
    "nonconcave": nonconcave,
    "crossroads": crossroads,
    "multipath": multipath,
    "combination-lock": combination_lock,
    "deepsea": deepsea,
    "riverswim": riverswim,
    "stochastic-chain": stochastic_chain,
    "random": random_mdp,
    "random-sparse": random_sparse,
    "frozenlake": frozenlake,
    "cliffwalking": cliffwalking,
    "taxi": taxi,
}


@dataclass(frozen=True)
class Param:
    """One factory parameter: its name, annotation, default and the text shown by ``list``."""

    name: str
    annotation: object
    default: object

    @property
    def type_name(self) -> str:
        return _type_name(self.annotation)


REWARD_NOISE = Param("reward_noise", float | None, None)


def params_of(name: str) -> list[Param]:
    """The parameters of a built-in MDP, in signature order, then ``reward_noise`` where the
    factory does not declare it."""
    factory = _factory(name)
    hints = typing.get_type_hints(factory)
    own = [Param(p.name, hints[p.name], p.default)
           for p in inspect.signature(factory).parameters.values()]
    return own if any(p.name == REWARD_NOISE.name for p in own) else [*own, REWARD_NOISE]


def _declares_noise(factory: Callable) -> bool:
    return REWARD_NOISE.name in inspect.signature(factory).parameters


def summary_of(name: str) -> str:
    """The first sentence of a built-in MDP's docstring (its first paragraph, up to a full
    stop before a space or its end, not an ellipsis or an abbreviation), in plain text: no
    reST double backticks."""
    paragraph = " ".join((inspect.getdoc(_factory(name)) or "").split("\n\n")[0].split())
    cut = next((i + 1 for i, c in enumerate(paragraph) if c == "." and paragraph[i - 1] != "."
                and (i + 1 == len(paragraph) or paragraph[i + 1] == " ")
                and not paragraph[max(i - 3, 0):i + 1].endswith(("e.g.", "i.e.", "al."))),
               len(paragraph))
    return paragraph[:cut].replace("``", "")


def _factory(name: str) -> Callable[..., FiniteMDP]:
    try:
        return REGISTRY[name]
    except KeyError:
        raise SpecError(f"unknown MDP {name!r}; built-in: {', '.join(REGISTRY)}") from None


def _type_name(ann: object) -> str:
    origin = typing.get_origin(ann)
    if origin in (types.UnionType, typing.Union):
        return " | ".join(_type_name(a) for a in typing.get_args(ann))
    if origin is tuple:
        return f"{_type_name(typing.get_args(ann)[0])}/..."
    return "none" if ann is type(None) else getattr(ann, "__name__", str(ann))


def _convert(key: str, text: str, ann: object) -> object:
    origin = typing.get_origin(ann)
    if origin in (types.UnionType, typing.Union):
        args = typing.get_args(ann)
        if type(None) in args and text.lower() in ("none", "null"):
            return None
        errors = []
        for arg in args:
            if arg is type(None):
                continue
            try:
                return _convert(key, text, arg)
            except SpecError as exc:
                errors.append(str(exc))
        raise SpecError(errors[0])
    if origin is tuple:
        item = typing.get_args(ann)[0]
        return tuple(_convert(key, part, item) for part in text.split("/"))
    if ann is bool:
        low = text.lower()
        if low in ("true", "1", "yes", "on"):
            return True
        if low in ("false", "0", "no", "off"):
            return False
        raise SpecError(f"parameter {key} = {text!r} is not a boolean (true or false)")
    if ann is int:
        try:
            return int(text)
        except ValueError:
            raise SpecError(f"parameter {key} = {text!r} is not an integer") from None
    if ann is float:
        try:
            value = float(text)
        except ValueError:
            raise SpecError(f"parameter {key} = {text!r} is not a number") from None
        if value != value or value in (float("inf"), float("-inf")):
            raise SpecError(f"parameter {key} = {text!r} must be finite")
        return value
    return text


# Gymnasium's ids of the toy_text MDPs converted exactly: the id as a spec is the built-in with
# these parameters (``FrozenLake-v1`` is ``frozenlake``; keys after ":" may add others).
GYMNASIUM_IDS = {"frozenlake-v1": ("frozenlake", {}),
                 "frozenlake8x8-v1": ("frozenlake", {"map": "8x8"}),
                 "cliffwalking-v1": ("cliffwalking", {}), "cliffwalking-v0": ("cliffwalking", {}),
                 "taxi-v3": ("taxi", {}), "taxi-v4": ("taxi", {})}


def parse_spec(spec: str) -> tuple[str, dict[str, object]]:
    """Split ``NAME:key=value,...`` into the MDP name and typed parameters; NAME may be a
    Gymnasium id of ``GYMNASIUM_IDS`` (case-insensitive)."""
    if not isinstance(spec, str) or not spec.strip():
        raise SpecError(f"an MDP spec must be a non-empty string, got {spec!r}")
    name, _, rest = spec.strip().partition(":")
    name = name.strip().lower()
    name, implied = GYMNASIUM_IDS.get(name, (name, {}))
    params = {p.name: p for p in params_of(name)}
    values: dict[str, object] = dict(implied)
    if rest.strip():
        for item in rest.split(","):
            key, eq, text = item.partition("=")
            key = key.strip()
            if not eq or not key:
                raise SpecError(f"spec item {item!r} in {spec!r} is not key=value")
            if key not in params:
                raise SpecError(
                    f"unknown parameter {key!r} for MDP {name!r}; known: {', '.join(params)}"
                )
            if key in values and key not in implied:
                raise SpecError(f"parameter {key!r} is given twice in {spec!r}")
            values[key] = _convert(key, text.strip(), params[key].annotation)
    return name, values


def _known(name: str, params: dict) -> Callable[..., FiniteMDP]:
    factory = _factory(name)
    known = {p.name for p in params_of(name)}
    unknown = sorted(set(params) - known)
    if unknown:
        raise SpecError(f"unknown parameter {unknown[0]!r} for MDP {name!r}; known: {', '.join(known)}")
    return factory


def check_spec(spec: str) -> None:
    """Refuse a spec whose MDP name, parameter names or parameter types are wrong, without
    building the MDP (a sweep checks every cell's spec before it runs any)."""
    name, params = parse_spec(spec)
    _known(name, params)


def make(name: str, **params: object) -> FiniteMDP:
    """Build a built-in MDP by name; bad parameter values raise naming the parameter."""
    factory = _known(name, params)
    params = dict(params)
    noise = None if _declares_noise(factory) else params.pop(REWARD_NOISE.name, None)
    if noise is not None and not noise >= 0:
        raise SpecError(f"{name}: parameter reward_noise = {noise!r} must be >= 0 (a standard "
                        "deviation)")
    try:
        mdp = factory(**params)
    except InvalidArgumentError as exc:
        raise SpecError(f"{name}: {exc}") from None
    return mdp if noise is None else mdp.replace(reward_noise=noise)


def from_spec(spec: str) -> FiniteMDP:
    """Build the MDP a spec string names, e.g. ``crossroads:depth=20``."""
    name, params = parse_spec(spec)
    return make(name, **params)
