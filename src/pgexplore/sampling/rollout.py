"""Trajectories of a fixed length H or until a terminal state (thesis Def 1.7, 1.9, 1.35).

``rollout`` is pure: the key decides everything, so the same key gives the same trajectory
jitted or not and inside a vmap over any number of runs. All uniforms are drawn up front
(``u_action``, ``u_next``), which is what lets the NumPy reference replay a trajectory exactly.
"""

from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp

from pgexplore.policies import sample_from_cdf
from pgexplore.sampling.tables import EnvTables


class Trajectory(NamedTuple):
    """One trajectory of fixed array length H; entries after the end are masked out.

    states, actions: (H,) int32, s_t and a_t;  rewards: (H,) r(s_t, a_t);  valid: (H,) bool,
    whether step t happened;  last_state: s_len, the state after the last step (for
    bootstrapping when truncated);  length: number of steps taken;  terminated: reached a
    terminal state;  truncated: stopped by the horizon H without terminating.
    """

    states: jax.Array
    actions: jax.Array
    rewards: jax.Array
    valid: jax.Array
    last_state: jax.Array
    length: jax.Array
    terminated: jax.Array
    truncated: jax.Array


def rollout_from_uniforms(
    env: EnvTables, pi_cdf: jax.Array, s0: jax.Array, u_action: jax.Array, u_next: jax.Array
) -> Trajectory:
    """Roll out from ``s0`` using the given uniforms (each of shape (H,)).

    Step t: a_t = inverse-CDF(pi(.|s_t), u_action[t]), s_{t+1} = inverse-CDF(P(.|s_t, a_t),
    u_next[t]). The trajectory stops, before acting, at a terminal state.
    """

    def step(carry, u):
        s, done = carry
        ua, us = u
        done = done | env.terminal[s]
        a = sample_from_cdf(pi_cdf[s], ua)
        s_next = sample_from_cdf(env.P_cdf[s, a], us)
        out = (s, a, env.r[s, a], ~done)
        return (jnp.where(done, s, s_next), done), out

    s0 = jnp.asarray(s0, dtype=jnp.int32)
    (last, done), (states, actions, rewards, valid) = jax.lax.scan(
        step, (s0, jnp.asarray(False)), (u_action, u_next)
    )
    terminated = done | env.terminal[last]
    length = jnp.sum(valid).astype(jnp.int32)
    return Trajectory(states, actions, jnp.where(valid, rewards, 0.0), valid, last, length,
                      terminated, ~terminated)


def rollout(key: jax.Array, env: EnvTables, pi_cdf: jax.Array, s0: jax.Array, horizon: int) -> Trajectory:
    """Sample a trajectory of at most ``horizon`` steps from ``s0`` following ``pi``.

    Args:
        key: PRNG key (consumed).  env: the MDP's tables.  pi_cdf: (S, A) ``policy_cdf(pi)``.
        s0: start state.  horizon: static maximum length H.
    """
    k_a, k_s = jax.random.split(key)
    u_a = jax.random.uniform(k_a, (horizon,))
    u_s = jax.random.uniform(k_s, (horizon,))
    return rollout_from_uniforms(env, pi_cdf, s0, u_a, u_s)
