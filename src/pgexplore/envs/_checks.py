"""Parameter checks shared by the MDP factories: each error names the parameter and value."""

from __future__ import annotations

import math

from pgexplore.errors import InvalidArgumentError


def require_int(key: str, value: object, low: int | None = None, high: int | None = None) -> int:
    if isinstance(value, bool) or not isinstance(value, int):
        raise InvalidArgumentError(f"parameter {key} = {value!r} must be an integer")
    if (low is not None and value < low) or (high is not None and value > high):
        rng = f"[{low if low is not None else '-inf'}, {high if high is not None else 'inf'}]"
        raise InvalidArgumentError(f"parameter {key} = {value} is out of range {rng}")
    return value


def require_float(
    key: str, value: object, low: float | None = None, high: float | None = None,
    low_open: bool = False, high_open: bool = False,
) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise InvalidArgumentError(f"parameter {key} = {value!r} must be a number")
    v = float(value)
    if math.isnan(v) or math.isinf(v):
        raise InvalidArgumentError(f"parameter {key} = {v} must be finite")
    bad_low = low is not None and (v <= low if low_open else v < low)
    bad_high = high is not None and (v >= high if high_open else v > high)
    if bad_low or bad_high:
        lo = "(" if low_open else "["
        hi = ")" if high_open else "]"
        raise InvalidArgumentError(f"parameter {key} = {v} is out of range {lo}{low}, {high}{hi}")
    return v


def require_probability(key: str, value: object) -> float:
    return require_float(key, value, 0.0, 1.0)


def require_gamma(key: str, value: object) -> float:
    return require_float(key, value, 0.0, 1.0, high_open=True)
