"""Strict JSON: what pgexplore writes for machines holds no bare NaN or Infinity."""

from __future__ import annotations

import math

import numpy as np


def strict_json(obj: object) -> object:
    """``obj`` with every NaN or infinite float (NumPy's too) replaced by None, so that it
    encodes as strict JSON (bare NaN and Infinity are not JSON: browsers and jq refuse them)."""
    if isinstance(obj, dict):
        return {k: strict_json(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [strict_json(v) for v in obj]
    if isinstance(obj, (float, np.floating)):
        return float(obj) if math.isfinite(obj) else None
    return obj
