"""``random``: the uniform policy, the floor every method should clear. It learns nothing;
its curves are those of pi(a|s) = 1/|A| sampled from the same resets."""

from __future__ import annotations

from pgexplore.methods.value import family as value_based
from pgexplore.methods.value.config import ValueConfig


def _act(params, values):
    return value_based.uniform_policy(values)


def _learn(static, params, st, s, a, r, nxt, alive, t):
    return st


METHOD = value_based.make_method("random", ValueConfig, _act, value_based.Learner(_learn),
                                 policy=value_based.UNIFORM, settings=("discounted", "finite"))
