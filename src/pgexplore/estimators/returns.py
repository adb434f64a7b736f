"""Return targets from one trajectory, all in the normalized convention (values in [0, 1]).

Q-hat (4.10), one-step TD, n-step TD and lambda-returns (4.3.3-4.3.4). A trajectory that was
truncated bootstraps from the critic at its last state; a terminated one does not (terminal
states are absorbing with zero reward, so their value is 0).
"""

from __future__ import annotations

import jax
import jax.numpy as jnp

from pgexplore.sampling.rollout import Trajectory


def reverse_linear_recurrence(a: jax.Array, b: jax.Array, init: jax.Array) -> jax.Array:
    """x_t = b_t + a_t x_{t+1} for t = H-1, ..., 0 with x_H = ``init``; shape (H,).

    A plain reverse scan: on a CPU under vmap it ran about 2x faster than
    ``lax.associative_scan``'s log-depth passes.
    """

    def back(x, ab):
        x = ab[1] + ab[0] * x
        return x, x

    _, xs = jax.lax.scan(back, init, (a, b), reverse=True)
    return xs


def discounted_returns(traj: Trajectory, gamma: jax.Array) -> jax.Array:
    """Q-hat(s_t, a_t) = (1 - gamma) sum_{t' = t}^{H-1} gamma^{t' - t} r_{t'}, shape (H,)."""
    r = traj.rewards
    G = reverse_linear_recurrence(jnp.full_like(r, gamma), r, jnp.zeros((), r.dtype))
    return (1.0 - gamma) * G


def next_states(traj: Trajectory) -> jax.Array:
    """s_{t+1} for every step t (the state after the last step at t = length - 1)."""
    return jnp.concatenate([traj.states[1:], traj.last_state[None]])


def bootstrap_value(traj: Trajectory, V: jax.Array, terminal: jax.Array) -> jax.Array:
    """V(s_len) for a truncated trajectory, 0 for a terminated one."""
    return jnp.where(traj.terminated | terminal[traj.last_state], 0.0, V[traj.last_state])


def td_targets(traj: Trajectory, V: jax.Array, terminal: jax.Array, gamma: jax.Array) -> jax.Array:
    """One-step TD target (1 - gamma) r_t + gamma V(s_{t+1}), V = 0 at terminal states."""
    s_next = next_states(traj)
    v_next = jnp.where(terminal[s_next], 0.0, V[s_next])
    return (1.0 - gamma) * traj.rewards + gamma * v_next


def nstep_targets(
    traj: Trajectory, V: jax.Array, terminal: jax.Array, gamma: jax.Array, n: int
) -> jax.Array:
    """n-step target (1 - gamma) sum_{k<n} gamma^k r_{t+k} + gamma^n V(s_{t+n}), (4.3.4).

    Near the end of the trajectory the sum stops at its length L and bootstraps with
    gamma^(L - t) V(s_L) (zero if it terminated). ``n`` is static.
    """
    H = traj.rewards.shape[0]
    t = jnp.arange(H)
    L = traj.length
    r_pad = jnp.concatenate([traj.rewards, jnp.zeros(n, traj.rewards.dtype)])
    ks = jnp.arange(n)
    window = r_pad[t[:, None] + ks[None, :]]  # (H, n); rewards beyond L are already 0
    partial = (window * gamma ** ks[None, :]).sum(axis=1)
    end = jnp.minimum(t + n, L)
    ext_states = jnp.concatenate([traj.states, traj.last_state[None]])
    s_end = ext_states[jnp.minimum(end, H)]
    v_end = jnp.where(terminal[s_end] | ((end == L) & traj.terminated), 0.0, V[s_end])
    return (1.0 - gamma) * partial + gamma ** (end - t).astype(V.dtype) * v_end


def lambda_returns(
    traj: Trajectory, V: jax.Array, terminal: jax.Array, gamma: jax.Array, td_lambda: jax.Array
) -> jax.Array:
    """G^lambda_t = (1 - lambda) sum_n lambda^(n-1) G^(n)_t, by the backward recursion
    G_t = (1 - gamma) r_t + gamma ((1 - lambda) V(s_{t+1}) + lambda G_{t+1})."""
    s_next = next_states(traj)
    v_next = jnp.where(terminal[s_next], 0.0, V[s_next])
    boot = bootstrap_value(traj, V, terminal)

    # Past the end (not ok) the recursion restarts at the bootstrap value: a = 0, b = V(s_len).
    a = jnp.where(traj.valid, gamma * td_lambda, 0.0)
    b = jnp.where(traj.valid,
                  (1.0 - gamma) * traj.rewards + gamma * (1.0 - td_lambda) * v_next, boot)
    return reverse_linear_recurrence(a, b, boot)
