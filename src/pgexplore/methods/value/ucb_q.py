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
"""

from __future__ import annotations

import math
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from pgexplore.methods.value import family as value_based
from pgexplore.methods.value.config import UCB_DELTA, UCB_EPSILON, UcbQConfig
from pgexplore.methods.value.family import act_greedy


class UcbQParams(NamedTuple):
    bonus: jax.Array        # c
    ucb_horizon: jax.Array  # H


def ucb_horizon(gamma: float) -> float:
    """H = ln(1/((1 - gamma) eps_1)) / ln(1/gamma) of Dong et al. (eps_1 = UCB_EPSILON)."""
    return math.log(1.0 / ((1.0 - gamma) * UCB_EPSILON)) / math.log(1.0 / gamma)


def ucb_bonus(k, n_states: int, n_actions: int, gamma, H, c, r_max=1.0):
    """b_k = c r_max/(1 - gamma) sqrt(H iota(k)/k), iota(k) = ln(S A (k + 1)(k + 2)/delta)."""
    iota = jnp.log(n_states * n_actions * (k + 1.0) * (k + 2.0) / UCB_DELTA)
    return c * r_max / (1.0 - gamma) * jnp.sqrt(H * iota / k)


def _learn(static, params, st, s, a, r, nxt, alive):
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
    return np.full((static.n_states, static.n_actions), start, np.float32)  # Q, from V_max


def _host(config, ctx, schedule) -> value_based.Host:
    return value_based.Host(UcbQParams(jnp.float32(config.bonus_scale),
                                       jnp.float32(ucb_horizon(float(ctx.env.gamma)))))


METHOD = value_based.make_method("ucb-q", UcbQConfig, act_greedy, value_based.Learner(_learn, _tables),
                                 host=_host, optimistic=True)
