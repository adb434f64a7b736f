"""Learning the task from another policy's trajectories: per-decision importance weights.

The thesis' first "further improvement" (Conclusions): let Algorithm 5's final policy learn
from the trajectories sampled while the cover is built. A trajectory of the behaviour policy
b (an inner iterate, known exactly) estimates the gradient of the task's V^pi(mu) for the
target pi_theta (mu: the behaviour episodes' start distribution) as

    g = sum_t gamma^t W_t (1 - gamma) G_t (e_{a_t} - pi(.|s_t)),
    W_t = prod_{i <= t} c_i,   G_t = r_t + gamma c_{t+1} G_{t+1},
    c_i = min(c-bar, pi(a_i|s_i) / b(a_i|s_i)),

with the task's rewards r_t (per-decision importance sampling, Precup, Sutton and Singh 2000).
With c-bar = inf (no truncation) it is unbiased: each reward is weighted by the ratio of the
path up to it. Truncated weights (Retrace's and V-trace's min(c-bar, ratio), c-bar = 1 by
default) bound the variance and bias the estimate: its expectation is the same expression
with the path measure and the values of the sub-stochastic policy pi~ = min(pi, c-bar b)
(``truncated_expectation``, exact), and the bias obeys

    || E g - grad V^pi(mu) ||_inf <= (1 + gamma) delta r_max / (1 - gamma)^2,
    delta = max_s sum_a (pi(a|s) - c-bar b(a|s))^+

(the mass the truncation removes per step, r_max = max |r|; derived in docs/exploration.md).
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np

from pgexplore.estimators.estimators import score_sum
from pgexplore.estimators.returns import reverse_linear_recurrence
from pgexplore.sampling.rollout import Trajectory


def reuse_gradient(traj: Trajectory, pi: jax.Array, behaviour: jax.Array, rewards: jax.Array,
                   gamma: jax.Array, truncation: jax.Array) -> jax.Array:
    """g above for one trajectory of ``behaviour`` (S, A), target ``pi`` (S, A), the task's
    per-step rewards (H,) (0 after the end); ``truncation`` c-bar (inf: none); (S, A)."""
    H = traj.rewards.shape[0]
    s, a = traj.states, traj.actions
    ratio = pi[s, a] / behaviour[s, a]
    c = jnp.where(traj.valid, jnp.minimum(truncation, ratio), 1.0)
    W = jnp.exp(jnp.cumsum(jnp.log(c)))
    r = jnp.where(traj.valid, rewards, 0.0)
    nxt = jnp.concatenate([c[1:], jnp.ones(1, c.dtype)])
    G = reverse_linear_recurrence(gamma * nxt, r, jnp.zeros((), r.dtype))
    t = jnp.arange(H, dtype=r.dtype)
    w = jnp.where(traj.valid, (1.0 - gamma) * gamma**t * W * G, 0.0)
    return score_sum(traj, pi, w)


def truncation_mass(pi: np.ndarray, behaviour: np.ndarray, truncation: float) -> float:
    """delta = max_s sum_a (pi(a|s) - c-bar b(a|s))^+, the mass truncation removes per step."""
    return float(np.max(np.clip(pi - truncation * behaviour, 0.0, None).sum(axis=1)))


def bias_bound(pi: np.ndarray, behaviour: np.ndarray, truncation: float, gamma: float,
               r_max: float) -> float:
    """The bound above on || E g - grad V^pi(mu) ||_inf."""
    return (1 + gamma) * truncation_mass(pi, behaviour, truncation) * r_max / (1 - gamma) ** 2


def truncated_expectation(P: np.ndarray, r: np.ndarray, gamma: float, pi: np.ndarray,
                          behaviour: np.ndarray, mu: np.ndarray, truncation: float) -> np.ndarray:
    """E g exactly (infinite horizon), float64: sum_s d~(s) sum_a pi~(a|s) Q~(s, a)
    (e_a - pi(.|s)), with pi~ = min(pi, c-bar b), d~ = mu^T (I - gamma P_pi~)^{-1} and
    Q~ = (1 - gamma) r + gamma P V~ its values. c-bar = inf gives grad V^pi(mu) (4.5)."""
    S = r.shape[0]
    sub = np.minimum(pi, truncation * behaviour)
    P_sub = np.einsum("sa,sat->st", sub, P)
    M = np.eye(S) - gamma * P_sub
    d = np.linalg.solve(M.T, mu)
    V = np.linalg.solve(M, (1 - gamma) * (sub * r).sum(axis=1))
    Q = (1 - gamma) * r + gamma * np.einsum("sat,t->sa", P, V)
    weight = d[:, None] * sub * Q  # (S, A)
    return weight - weight.sum(axis=1, keepdims=True) * pi
