"""``random``: the uniform policy, the floor every method should clear. It learns nothing;
its curves are those of pi(a|s) = 1/|A| sampled from the same resets."""

from __future__ import annotations

import jax.numpy as jnp

from pgexplore.algorithms.methods import value_based
from pgexplore.algorithms.methods.configs import ValueConfig


def _act(params, values):
    return jnp.full(values.shape, 1.0 / values.shape[0], values.dtype)


def _learn(static, params, st, s, a, r, nxt, alive):
    return st


METHOD = value_based.make_method("random", ValueConfig, _act, _learn,
                                 extra=lambda static, start: (), uniform=True)
