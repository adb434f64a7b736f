"""``ucbvi``: model-based optimism (Azar, Osband and Munos 2017, UCBVI with the Hoeffding
bonus, "UCBVI-CH"), in discounted form: at the start of each episode it plans on the
empirical model P-hat(s'|s, a) = n(s, a, s')/n(s, a) with the known rewards,

    Q(s, a) = min(V_max, r(s, a) + b(s, a) + gamma sum_s' P-hat(s'|s, a) V(s')),
    b(s, a) = c V_max sqrt(L / n(s, a)),  L = ln(5 S A T / delta),  V_max = r_max/(1 - gamma)

(Q = V_max where n(s, a) = 0), and acts greedily on Q for the episode. The paper's episodic
bonus is 7 H L sqrt(1/n); here H becomes V_max, T = episodes x H the steps of the budget,
delta = 0.1, and c is ``ucbvi_bonus_scale`` (default 1e-3: the sweep of docs/baselines.md).
Planning is UCBVI_SWEEPS sweeps of value iteration per episode, warm-started from the last
episode's Q (the optimistic values only fall as counts grow, so they converge over episodes
rather than within one). Counts are kept per successor slot of the tables: the same
n(s, a, s') in O(S A K) memory instead of O(S^2 A).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from pgexplore.algorithms.methods import value_based
from pgexplore.algorithms.methods.value_based import ValueConfig, greedy_policy
from pgexplore.algorithms.options import number, option
from pgexplore.policies import sample_from_cdf

UCBVI_SWEEPS = 20        # value-iteration sweeps per episode (warm-started)
UCBVI_DELTA = 0.1
UCBVI_BONUS_SCALE = 1e-3


@dataclass(frozen=True)
class UcbviConfig(ValueConfig):
    """UCBVI's bonus constant c."""

    ucbvi_bonus_scale: float = option(UCBVI_BONUS_SCALE, "c of the bonus c V_max sqrt(L/n)")

    def __post_init__(self) -> None:
        super().__post_init__()
        number("ucbvi_bonus_scale", self.ucbvi_bonus_scale, 0)


class UcbviParams(NamedTuple):
    bonus: jax.Array     # c
    log_term: jax.Array  # L


def ucbvi_plan(Q0: jax.Array, trans: jax.Array, visits: jax.Array, env, c: jax.Array,
               r_max: jax.Array, log_term: jax.Array, sweeps: int) -> jax.Array:
    """UCBVI's optimistic Q (module docstring) by ``sweeps`` sweeps of value iteration from
    Q0 on the empirical model of the counts ``trans`` (S, A, K) (slot k: successor
    env.succ[s, a, k]); (S, A)."""
    gamma = env.gamma
    v_max = r_max / (1.0 - gamma)
    n = jnp.maximum(visits, 1.0)
    p_hat = trans / n[..., None]
    bonus = c * v_max * jnp.sqrt(log_term / n)

    def sweep(Q, _):
        V = jnp.where(env.terminal, 0.0, jnp.max(Q, axis=-1))
        Q = env.r + bonus + gamma * jnp.sum(p_hat * V[env.succ], axis=-1)
        return jnp.where(visits > 0, jnp.minimum(Q, v_max), v_max), None

    return jax.lax.scan(sweep, Q0, None, length=sweeps)[0]


def _act(params, values):
    return greedy_policy(values)


def _learn(static, params, st, s, a, r, nxt, alive):
    return st


def _move(static, params, st, s, a, u_s, alive):
    """The next state's successor slot, counted: n(s, a, s') per slot."""
    env = params.env
    slot = (jnp.int32(0) if static.own.successors == 1
            else sample_from_cdf(env.succ_cdf[s, a], u_s))
    return env.succ[s, a, slot], st._replace(extra=st.extra.at[s, a, slot].add(
        alive.astype(st.extra.dtype)))


def _plan(static, params, st):
    own = params.own
    return st._replace(theta=ucbvi_plan(st.theta, st.extra, st.visits, params.env, own.extra.bonus,
                                        own.r_max, own.extra.log_term, UCBVI_SWEEPS))


def _build_extra(config, ctx, schedule) -> UcbviParams:
    S, A = ctx.n_states, ctx.n_actions
    steps = schedule.episodes * schedule.max_horizon
    return UcbviParams(jnp.float32(config.ucbvi_bonus_scale),
                       jnp.float32(math.log(5 * S * A * steps / UCBVI_DELTA)))


METHOD = value_based.make_method(
    "ucbvi", UcbviConfig, _act, _learn, optimistic=True, moves=_move, plan=_plan, build_extra=_build_extra,
    extra=lambda static, start: np.zeros((static.n_states, static.n_actions,
                                          static.own.successors), np.float32))
