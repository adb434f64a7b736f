"""Trajectories of a fixed length H or until a terminal state (thesis Def 1.7, 1.9, 1.35).

``rollout`` is pure: the key decides everything, so the same key gives the same trajectory
jitted or not and inside a vmap over any number of runs. All uniforms are drawn up front
(``u_action``, ``u_next``), which is what lets the NumPy reference replay a trajectory exactly.
"""

from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp

from pgexplore.policies import pick, sample_from_cdf
from pgexplore.sampling.tables import EnvTables, has_reward_noise, is_deterministic, next_state
from pgexplore.sampling.threefry import uniform


class Trajectory(NamedTuple):
    """One trajectory of fixed array length H; entries after the end are masked out.

    states, actions: (H,) int32, s_t and a_t;  rewards: (H,) the rewards drawn, r(s_t, a_t)
    plus sigma(s_t, a_t) eps_t where the MDP has reward noise;  valid: (H,) bool,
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
    env: EnvTables, pi_cdf: jax.Array, s0: jax.Array, u_action: jax.Array,
    u_next: jax.Array | None, eps: jax.Array | None = None,
) -> Trajectory:
    """Roll out from ``s0`` using the given uniforms (each of shape (H,)).

    Step t: a_t = inverse-CDF(pi(.|s_t), u_action[t]), s_{t+1} = inverse-CDF(P(.|s_t, a_t),
    u_next[t]), r_t = r(s_t, a_t) + sigma(s_t, a_t) eps[t] (``eps`` (H,) standard normals,
    needed exactly when the MDP has reward noise). The trajectory stops, before acting, at a
    terminal state. ``u_next`` may be None when the MDP is deterministic
    (``is_deterministic``): no draw picks s_{t+1} then.
    """

    # Terminal states are absorbing in the tables (``sparse_env_tables``), so the loop only
    # chains draws; whether step t happened is read off afterwards: the state is terminal from
    # the first terminal visit on. On XLA's CPU backend gathers dominate (measured: about 5 ns
    # per element gathered after the loop, about 0.5 ns per entry of a row read inside it),
    # so while the tables are small against H a step reads two short rows: the policy CDF of
    # s with the code s A (+ S A when s is terminal), then, at s A + a, the reward, the
    # successors and (stochastic MDPs) their CDF. The loop emits the code plus a_t and r_t;
    # states, actions and validity follow by arithmetic. Otherwise the rewards and flags are
    # gathered after the loop. Both give the same numbers (tested).
    S, A = pi_cdf.shape
    s0 = jnp.asarray(s0, dtype=jnp.int32)
    if _joint_rows(env, pi_cdf, u_action.shape[0]):
        K, dtype = env.succ.shape[-1], pi_cdf.dtype
        term = env.terminal[:, None]
        rows = jnp.concatenate([pi_cdf, (jnp.arange(S)[:, None] * A + term * (S * A)).astype(dtype)],
                               axis=-1)
        parts = [jnp.where(term, 0.0, env.r)[..., None], env.succ]
        if K > 1:
            parts.append(env.succ_cdf)
        pairs = jnp.concatenate([x.astype(dtype) for x in parts], axis=-1).reshape(S * A, -1)

        def step(s, u):
            ua, us = u
            row = rows[s]
            a = sample_from_cdf(row[:A], ua)
            pair = pairs[s * A + a]
            nxt = pair[1] if K == 1 else pick(pair[1:K + 1], sample_from_cdf(pair[K + 1:], us))
            return nxt.astype(jnp.int32), (row[A].astype(jnp.int32) + a, pair[0])

        last, (code, rewards) = jax.lax.scan(step, s0, (u_action, u_next))
        valid = code < S * A
        sa = jnp.where(valid, code, code - S * A)
    else:
        def step(s, u):
            ua, us = u
            a = sample_from_cdf(pi_cdf[s], ua)
            return next_state(env, s, a, us), s * A + a

        last, sa = jax.lax.scan(step, s0, (u_action, u_next))
        valid = ~env.terminal[sa // A]
        rewards = jnp.where(valid, env.r.reshape(-1)[sa], 0.0)
    if has_reward_noise(env):
        rewards = rewards + jnp.where(valid, env.r_noise.reshape(-1)[sa] * eps, 0.0)
    states = sa // A
    actions = sa - states * A
    terminated = env.terminal[last]
    return Trajectory(states, actions, rewards, valid, last, _count(valid), terminated, ~terminated)


def drawn_rewards(env: EnvTables, traj: Trajectory, eps: jax.Array | None) -> jax.Array:
    """The MDP's own rewards along ``traj`` as they were drawn, (H,): r(s_t, a_t) + sigma(s_t,
    a_t) eps_t where the MDP has reward noise, 0 after the end (whatever reward ``traj`` was
    rolled out under: an inner reward or a bonus leaves these unchanged)."""
    r = env.r[traj.states, traj.actions]
    if has_reward_noise(env):
        r = r + env.r_noise[traj.states, traj.actions] * eps
    return jnp.where(traj.valid, r, 0.0)


def _count(mask: jax.Array) -> jax.Array:
    """The number of True entries of a (H,) mask, int32.

    As a dot with ones: under vmap XLA's CPU backend sums the (H, R) mask over t as a windowed
    reduction (13 us per episode at R = 50, H = 200; REINFORCE at R = 100 90.9 -> 96.6 million
    steps/s), the dot is one matrix-vector product; a count below 2^24 is exact in float32
    whatever the order of the sum.
    """
    if mask.shape[0] >= 2**24:
        return jnp.sum(mask, dtype=jnp.int32)
    return jnp.dot(mask.astype(jnp.float32), jnp.ones(mask.shape[0], jnp.float32)).astype(jnp.int32)


# Building the rows costs about 1 ns per entry and episode; reading them instead of
# gathering saves about 12 ns per step (measured: REINFORCE on crossroads depth 20 47 -> 70
# million steps/s at R = 100, a deterministic 10,000 x 10 MDP at H = 200 lost 27% with rows
# of 3A + 1 entries). Rows are built when they hold at most this many entries per step.
JOINT_ROW_ENTRIES_PER_STEP = 8


def _joint_rows(env: EnvTables, pi_cdf: jax.Array, horizon: int) -> bool:
    """Whether the rollout reads its rows (see ``rollout_from_uniforms``): the S (A + 1) +
    S A (1 + K) entries (1 + 2K when K > 1) at most JOINT_ROW_ENTRIES_PER_STEP per step of
    the horizon, codes up to 2 S A and states that the CDF's float type holds exactly, and
    successor CDFs of that type (so that no draw is rounded differently)."""
    n_states, n_actions = pi_cdf.shape
    k = env.succ.shape[-1]
    entries = n_states * (n_actions + 1) + n_states * n_actions * (1 + k + (k if k > 1 else 0))
    return (2 * n_states * n_actions <= 2 ** (jnp.finfo(pi_cdf.dtype).nmant + 1)
            and env.succ_cdf.dtype == pi_cdf.dtype
            and entries <= JOINT_ROW_ENTRIES_PER_STEP * horizon)


def rollout(key: jax.Array, env: EnvTables, pi_cdf: jax.Array, s0: jax.Array, horizon: int) -> Trajectory:
    """Sample a trajectory of at most ``horizon`` steps from ``s0`` following ``pi``.

    Args:
        key: PRNG key (consumed).  env: the MDP's tables.  pi_cdf: (S, A) ``policy_cdf(pi)``.
        s0: start state.  horizon: static maximum length H.
    """
    eps = None
    if has_reward_noise(env):  # its own key: a noise-free MDP keeps its bits
        key, k_eps = jax.random.split(key)
        eps = jax.random.normal(k_eps, (horizon,), pi_cdf.dtype)
    u_a, u_s = rollout_uniforms(key, env, horizon)
    return rollout_from_uniforms(env, pi_cdf, s0, u_a, u_s, eps)


def rollout_uniforms(key: jax.Array, env: EnvTables, horizon: int) -> tuple[jax.Array, jax.Array | None]:
    """The uniforms ``rollout(key, ...)`` uses: (u_action, u_next), u_next None if deterministic.

    One call of the unrolled Threefry of ``sampling.threefry`` (the bits of
    ``jax.random.uniform`` in JAX's original counter layout); a deterministic MDP skips the H
    next-state numbers. The engine draws a whole episode of R runs at once instead
    (``engine.resets.episode_noises``)."""
    if is_deterministic(env):
        return uniform(key, horizon), None
    u = uniform(key, 2 * horizon)
    return u[:horizon], u[horizon:]


def truncate(traj: Trajectory, horizon: jax.Array) -> Trajectory:
    """Cut a trajectory sampled with the maximum horizon to its scheduled H^k."""
    H = traj.states.shape[0]
    t = jnp.arange(H)
    cut = traj.length > horizon
    valid = traj.valid & (t < horizon)
    ext = jnp.concatenate([traj.states, traj.last_state[None]])
    last = jnp.where(cut, ext[jnp.minimum(horizon, H)], traj.last_state)
    return Trajectory(traj.states, traj.actions, jnp.where(valid, traj.rewards, 0.0), valid, last,
                      jnp.minimum(traj.length, horizon), traj.terminated & ~cut,
                      traj.truncated | cut)
