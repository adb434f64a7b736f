"""``ucb-q``: Q-learning with a Hoeffding UCB bonus in its discounted form (Dong, Wang, Chen
and Wang 2020, "Q-learning with UCB exploration is sample efficient for infinite-horizon
MDP", Algorithm 1, the discounted version of Jin, Allen-Zhu, Bubeck and Jordan 2018): the
k-th visit of (s, a) updates

    Q(s, a) <- (1 - alpha_k) Q(s, a) + alpha_k (r + b_k + gamma V-hat(s')),
    Q-hat(s, a) <- min(Q-hat(s, a), Q(s, a)),  V-hat(s) = max_a Q-hat(s, a),
    alpha_k = (H + 1)/(H + k),  b_k = c r_max/(1 - gamma) sqrt(H iota(k) / k),
    iota(k) = ln(S A (k + 1)(k + 2) / delta),  H = ln(1/((1 - gamma) eps_1)) / ln(1/gamma),

Q = Q-hat = r_max/(1 - gamma) at the start (optimism), and the agent acts greedily on Q-hat.
Rewards are scaled by r_max = max |r| as the paper assumes r in [0, 1]; eps_1 = 0.1, delta =
0.1. The paper's c is 4 sqrt(2) (its proof's constant); ``bonus_scale`` sets it (default
1e-4: docs/baselines.md has the sweep behind it).

In the finite setting (``setting = finite``) ``ucb-q`` is Jin, Allen-Zhu, Bubeck and Jordan
(2018)'s Algorithm 1 (Q-learning with UCB-Hoeffding): a table per step h = 0, ..., H - 1,
Q_h(s, a) = H r_max and N_h(s, a) = 0 at the start, and step h of an episode
acts greedily on Q_h and, at its t-th visit of (s, a) at step h,

    Q_h(s, a) <- (1 - alpha_t) Q_h(s, a) + alpha_t (r + b_t + gamma V_{h+1}(s')),
    V_h(s) = min(H r_max, max_a Q_h(s, a)),  V_H = 0 (and 0 at terminal states),
    alpha_t = (H + 1)/(H + t),  b_t = c r_max sqrt(H^3 iota / t),  iota = ln(S A T / delta),

T = episodes x H and delta = UCB_DELTA (``stage_bonus``; H r_max is V_max at gamma < 1, the
H-step discounted sum). The paper's c is "an absolute constant" its proof leaves unnamed;
``stage_bonus_scale`` sets it: UCB_Q_PAPER_SCALE = 1 under preset ``theory``, else the
measured UCB_Q_STAGE_SCALE (docs/baselines.md, "The finite setting"). Step h acts on the table
as it was at the episode's start (the plan's stages), which is Q_h as it is then: Q_h changes
only at step h itself. rlberry-research's ``OptQLAgent`` differs by construction: its bonus is
c sqrt(1/t) + (H - h)/t (a simplified Bernstein one) and Q_h starts at H - h.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from pgexplore.methods.value import family as value_based
from pgexplore.methods.value.config import (
    UCB_DELTA,
    UCB_EPSILON,
    UCB_Q_PAPER_SCALE,
    UCB_Q_STAGE_SCALE,
    UcbQConfig,
    check_setting_keys,
)
from pgexplore.methods.value.family import act_greedy


class UcbQParams(NamedTuple):
    bonus: jax.Array        # c
    ucb_horizon: jax.Array  # H


class StageParams(NamedTuple):
    """The finite setting's numbers: c and iota = ln(S A T/delta)."""

    bonus: jax.Array
    iota: jax.Array


class StageTables(NamedTuple):
    """The finite setting's tables: Q_h (H, S, A) and the visit counts N_h (H, S, A)."""

    q: jax.Array
    visits: jax.Array


def ucb_horizon(gamma: float) -> float:
    """H = ln(1/((1 - gamma) eps_1)) / ln(1/gamma) of Dong et al. (eps_1 = UCB_EPSILON)."""
    return math.log(1.0 / ((1.0 - gamma) * UCB_EPSILON)) / math.log(1.0 / gamma)


def ucb_bonus(k, n_states: int, n_actions: int, gamma, H, c, r_max=1.0):
    """b_k = c r_max/(1 - gamma) sqrt(H iota(k)/k), iota(k) = ln(S A (k + 1)(k + 2)/delta)."""
    iota = jnp.log(n_states * n_actions * (k + 1.0) * (k + 2.0) / UCB_DELTA)
    return c * r_max / (1.0 - gamma) * jnp.sqrt(H * iota / k)


def stage_bonus(t, H, c, iota, r_max=1.0):
    """b_t = c r_max sqrt(H^3 iota / t) (Jin et al. 2018, Algorithm 1)."""
    return c * r_max * jnp.sqrt(H**3 * iota / t)


def _learn_stage(static, params, st, s, a, r, nxt, alive, h):
    """Step h's update of the finite setting (module docstring)."""
    env, own = params.env, params.own
    q, n = st.extra.q, st.extra.visits
    H = static.max_horizon
    cap = own.start
    v_next = jnp.where(env.terminal[nxt] | (h + 1 >= H), 0.0,
                       jnp.minimum(cap, jnp.max(q[jnp.minimum(h + 1, H - 1), nxt])))
    t = n[h, s, a] + 1.0
    lr = (H + 1.0) / (H + t)
    b = stage_bonus(t, H, own.extra.bonus, own.extra.iota, own.r_max)
    new = (1.0 - lr) * q[h, s, a] + lr * (r + b + env.gamma * v_next)
    return st._replace(extra=StageTables(q.at[h, s, a].set(jnp.where(alive, new, q[h, s, a])),
                                         n.at[h, s, a].add(alive.astype(n.dtype))))


def _learn(static, params, st, s, a, r, nxt, alive, t):
    if static.setting == "finite":
        return _learn_stage(static, params, st, s, a, r, nxt, alive, t)
    env, own = params.env, params.own
    low, q = st.table, st.extra  # the running minimum of Q acted on, and Q
    v_next = jnp.where(env.terminal[nxt], 0.0, jnp.max(low[nxt]))
    k = st.visits[s, a] + 1.0
    H = own.extra.ucb_horizon
    lr = (H + 1.0) / (H + k)
    b = ucb_bonus(k, static.n_states, static.n_actions, env.gamma, H, own.extra.bonus, own.r_max)
    new_q = (1.0 - lr) * q[s, a] + lr * (r + b + env.gamma * v_next)
    return st._replace(
        extra=q.at[s, a].set(jnp.where(alive, new_q, q[s, a])),
        table=low.at[s, a].set(jnp.where(alive, jnp.minimum(low[s, a], new_q), low[s, a])))


def _tables(static, start):
    shape = (static.n_states, static.n_actions)
    if static.setting == "finite":  # Q_h from H r_max, N_h from 0
        H = static.max_horizon
        return StageTables(np.full((H, *shape), start, np.float32),
                           np.zeros((H, *shape), np.float32))
    return np.full(shape, start, np.float32)  # Q, from V_max


def _plan(static, params, states, n, keys):
    """The finite setting acts on Q_h at step h: stages[j] = Q_{H-1-j}; else no plan."""
    if static.setting != "finite":
        return states, None
    return states, jnp.flip(states.extra.q, axis=1)


def _host(config, ctx, schedule) -> value_based.Host:
    check_setting_keys("ucb-q", config, ctx.horizon is not None,
                       (("bonus_scale", "stage_bonus_scale"),))
    if ctx.horizon is None:
        return value_based.Host(UcbQParams(jnp.float32(config.bonus_scale),
                                           jnp.float32(ucb_horizon(float(ctx.env.gamma)))))
    c = config.stage_bonus_scale
    if c is None:
        c = UCB_Q_PAPER_SCALE if config.preset == "theory" else UCB_Q_STAGE_SCALE
    steps = schedule.episodes * schedule.max_horizon
    iota = math.log(ctx.n_states * ctx.n_actions * steps / UCB_DELTA)
    return value_based.Host(StageParams(jnp.float32(c), jnp.float32(iota)))


METHOD = value_based.make_method("ucb-q", UcbQConfig, act_greedy, value_based.Learner(_learn, _tables),
                                 host=_host, plan=_plan, optimistic=True,
                                 settings=("discounted", "finite"))
