"""``ucbvi``: model-based optimism (Azar, Osband and Munos 2017, UCBVI), in discounted form: at
the start of each episode it plans on the empirical model P-hat(s'|s, a) = n(s, a, s')/n(s, a)
with the known rewards (``optimism.optimistic_sweeps`` with V(s) = max_a Q(s, a)), and acts
greedily on Q for the episode. ``rewards``: ``auto`` (the default) plans with the
table's r(s, a) on an MDP without reward noise and with the mean reward drawn at (s, a),
r-hat(s, a), on one with noise; ``known`` or ``empirical`` force either. The paper's analysis
takes rewards as known; with learned rewards the same bonus covers them (its c V_max
sqrt(L/n) is at least the Hoeffding width c r_max sqrt(L/n) of a reward in [0, r_max], as
the unknown-reward analyses fold it in), so no separate reward bonus is added.
The bonus is Hoeffding's (UCBVI-CH, the default) or Bernstein's (UCBVI-BF, ``bonus =
"bernstein"``); the paper's episodic H becomes V_max = r_max/(1 - gamma), T = episodes x H
the steps of the budget, delta = 0.1, and c is ``bonus_scale`` (default 1e-3: the sweep
of docs/baselines.md).
Planning is UCBVI_SWEEPS sweeps of value iteration per episode, warm-started from the last
episode's Q (the optimistic values only fall as counts grow, so they converge over episodes
rather than within one).
"""

from __future__ import annotations

import math
from typing import NamedTuple

import jax
import jax.numpy as jnp

from pgexplore.methods.value import family as value_based
from pgexplore.methods.value.config import UCBVI_DELTA, UCBVI_SWEEPS, UcbviConfig
from pgexplore.methods.value.family import act_greedy
from pgexplore.methods.value.optimism import (
    MODEL,
    model_rewards,
    optimistic_sweeps,
)


class UcbviParams(NamedTuple):
    bonus: jax.Array     # c
    log_term: jax.Array  # L


def ucbvi_plan(Q0: jax.Array, trans: jax.Array, visits: jax.Array, env, c: jax.Array,
               r_max: jax.Array, log_term: jax.Array, sweeps: int,
               bonus: str = "hoeffding", r: jax.Array | None = None) -> jax.Array:
    """UCBVI's optimistic Q (module docstring) by ``sweeps`` sweeps of value iteration from
    Q0 on the empirical model of the counts ``trans`` (S, A, K) (slot k: successor
    env.succ[s, a, k]) with rewards r (default the table's); (S, A)."""
    return optimistic_sweeps(Q0, lambda Q: jnp.max(Q, axis=-1), trans, visits, env, c, r_max,
                             log_term, sweeps, bonus, r)


def _plan(static, params, states, n, keys):
    own = params.own

    def one(st):
        return st._replace(table=ucbvi_plan(st.table, st.extra.trans, st.visits, params.env,
                                            own.extra.bonus, own.r_max, own.extra.log_term,
                                            UCBVI_SWEEPS, static.own.options,
                                            model_rewards(static, st)))

    return jax.vmap(one)(states), None


def _host(config, ctx, schedule) -> value_based.Host:
    S, A = ctx.n_states, ctx.n_actions
    steps = schedule.episodes * schedule.max_horizon
    return value_based.Host(UcbviParams(jnp.float32(config.bonus_scale),
                                        jnp.float32(math.log(5 * S * A * steps / UCBVI_DELTA))),
                            config.bonus, config.rewards)


METHOD = value_based.make_method("ucbvi", UcbviConfig, act_greedy, MODEL, host=_host, plan=_plan,
                                 optimistic=True)
