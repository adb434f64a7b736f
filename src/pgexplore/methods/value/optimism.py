"""Optimistic evaluation on the empirical model of a run's counts, shared by ``ucbvi``
(the greedy value, V(s) = max_a Q(s, a)) and ``optimistic-npg`` (the current policy's value,
V(s) = sum_a pi(a|s) Q(s, a)). In unnormalized values, V_max = r_max/(1 - gamma):

    Q(s, a) = min(V_max, r(s, a) + b(s, a) + gamma sum_s' P-hat(s'|s, a) V(s')),
    P-hat(s'|s, a) = n(s, a, s')/n(s, a),   Q(s, a) = V_max where n(s, a) = 0,

with one of two bonuses, c a scale and L = ln(5 S A T/delta) (Azar, Osband and Munos 2017;
their episodic H becomes V_max):

- ``hoeffding`` (UCBVI-CH): b = c V_max sqrt(L/n);
- ``bernstein`` (UCBVI-BF, its first two terms): b = c (sqrt(8 L Var/n) + 14 V_max L/(3 n)),
  Var = Var_{s' ~ P-hat(.|s, a)} V(s') of the current sweep's V. The paper's third term, a
  correction for V-hat's own error summed over successors, is left out, as empirical-Bernstein
  implementations do (it is of lower order in n).

Counts sit in the successor slots of the tables (slot k: successor env.succ[s, a, k]), the same
n(s, a, s') in O(S A K) memory instead of O(S^2 A). The model-based methods (``ucbvi``,
``optimistic-npg``, ``psrl``, ``rlsvi``) count them with ``count_successor`` and, where their
``*_rewards`` option resolves to ``empirical`` (by default on an MDP with reward noise), sum
the rewards they draw with ``learn_reward``: r-hat(s, a) = sum of draws / n(s, a).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from pgexplore.methods.value.family import Learner
from pgexplore.policies import sample_from_cdf


def optimistic_sweeps(Q0: jax.Array, value: Callable, trans: jax.Array, visits: jax.Array, env,
                      c, r_max, log_term, sweeps: int, bonus: str = "hoeffding",
                      r: jax.Array | None = None, variance: tuple | None = None) -> jax.Array:
    """``sweeps`` sweeps of the optimistic backup (module docstring) from Q0 (S, A): value(Q)
    -> V (S,) before terminal states are zeroed; trans (S, A, K) and visits (S, A) the counts;
    r (S, A) the rewards (default env.r, the known ones); ``variance`` (c_v, Var_r): adds the
    empirical-Bernstein width of the one-step target, c_v sqrt(2 L (Var_r + gamma^2
    Var_{P-hat} V)/n), Var_r (S, A) the rewards' variance (``target_width``). Returns Q (S, A),
    unnormalized."""
    gamma = env.gamma
    v_max = r_max / (1.0 - gamma)
    n = jnp.maximum(visits, 1.0)
    p_hat = trans / n[..., None]
    rewards = env.r if r is None else r
    hoeffding = c * v_max * jnp.sqrt(log_term / n)

    def sweep(Q, _):
        V = jnp.where(env.terminal, 0.0, value(Q))
        nxt = V[env.succ]
        mean = jnp.sum(p_hat * nxt, axis=-1)
        if bonus == "hoeffding":
            b = hoeffding
        else:
            var = jnp.maximum(jnp.sum(p_hat * nxt * nxt, axis=-1) - mean * mean, 0.0)
            b = c * (jnp.sqrt(8.0 * log_term * var / n) + 14.0 * v_max * log_term / (3.0 * n))
        if variance is not None:
            b = b + target_width(variance[0], variance[1], p_hat, nxt, mean, n, gamma, log_term)
        Q = rewards + b + gamma * mean
        return jnp.where(visits > 0, jnp.minimum(Q, v_max), v_max), None

    return jax.lax.scan(sweep, Q0, None, length=sweeps)[0]


def target_width(c_v, reward_var, p_hat, nxt, mean, n, gamma, log_term) -> jax.Array:
    """c_v sqrt(2 L (Var_r + gamma^2 Var_{P-hat} V)/n) (S, A): the leading term of the
    empirical-Bernstein width (Maurer and Pontil 2009) of the one-step target r + gamma V(s'),
    whose variance is Var_r + gamma^2 Var V when reward and next state are drawn independently.
    It is 0 where the pair's reward and successor are deterministic, so a deterministic MDP
    plans as without it."""
    var_v = jnp.sum(p_hat * jnp.square(nxt - mean[..., None]), axis=-1)  # exactly 0 if one successor
    return c_v * jnp.sqrt(2.0 * log_term * (reward_var + gamma * gamma * var_v) / n)


def successor_slot(static, env, s, a, u_s):
    """The successor slot k of (s, a) that u_s draws (its successor is env.succ[s, a, k])."""
    return jnp.int32(0) if static.own.successors == 1 else sample_from_cdf(env.succ_cdf[s, a], u_s)


class ModelCounts(NamedTuple):
    """A model-based run's own tables: successor counts n(s, a, k) (S, A, K) and the sums of
    the rewards drawn at (s, a) (S, A; kept only where rewards are learned)."""

    trans: jax.Array
    reward_sum: jax.Array


def model_counts(static, start=None) -> ModelCounts:
    """Zero counts for one run (a ``family.Learner``'s ``tables``)."""
    S, A = static.n_states, static.n_actions
    return ModelCounts(np.zeros((S, A, static.own.successors), np.float32),
                       np.zeros((S, A), np.float32))


def count_successor(static, params, st, s, a, u_s, alive):
    """A ``value_based.Learner``'s ``moves``: the next state's successor slot, counted in
    ``st.extra.trans`` (n(s, a, s') per slot)."""
    env, tables = params.env, st.extra
    slot = successor_slot(static, env, s, a, u_s)
    trans = tables.trans.at[s, a, slot].add(alive.astype(tables.trans.dtype))
    return env.succ[s, a, slot], st._replace(extra=tables._replace(trans=trans))


def learn_reward(static, params, st, s, a, r, nxt, alive, t):
    """A ``value_based.Learner``'s ``learn``: where rewards are learned, add the drawn r to
    ``st.extra.reward_sum``; else nothing."""
    if not static.own.rewards.learns:
        return st
    tables = st.extra
    return st._replace(extra=tables._replace(
        reward_sum=tables.reward_sum.at[s, a].add(jnp.where(alive, r, 0.0))))


def model_rewards(static, st) -> jax.Array | None:
    """The rewards a plan uses: None (the table r) when known, else r-hat = sums / max(n, 1)."""
    return static.own.rewards.model(st)


# The model-based methods' learning: successor counts, and the rewards drawn where learned.
MODEL = Learner(learn_reward, model_counts, count_successor)
