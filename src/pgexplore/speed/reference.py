"""Plain-NumPy reference of the core loops: a rollout and the REINFORCE estimate (4.10).

Written as careful scalar loops with no JAX, to check the engine against (tests: same
uniforms, same trajectory, same gradient) and to time it against (benchmarks). Sampling uses
the same rule as the engine: index = #{i < n-1 : cdf[i] <= u * cdf[-1]}.
"""

from __future__ import annotations

import numpy as np


def sample_index(cdf_row: np.ndarray, u: float) -> int:
    """Inverse-CDF draw with the engine's rule (zero-mass entries are never chosen)."""
    x = np.float32(u) * cdf_row[-1]
    return int(np.searchsorted(cdf_row[:-1], x, side="right"))


def rollout(P_cdf, r, terminal, pi_cdf, s0, u_action, u_next, succ=None):
    """Return (states, actions, rewards, length, terminated, last_state) as lists/ints.

    ``P_cdf`` is (S, A, S) dense rows, or with ``succ`` (S, A, K) the CDFs over each pair's
    successor list (``pgexplore.sampling.successor_lists``); K = 1 needs no draw (u_next unused).
    ``pi_cdf``: (S, A), or (T, S, A) for a non-stationary policy (step t acts by pi_cdf[t]).
    """
    states, actions, rewards = [], [], []
    s = int(s0)
    terminated = bool(terminal[s])
    per_step = np.ndim(pi_cdf) == 3
    for t, (ua, us) in enumerate(zip(u_action, u_next, strict=True)):
        if terminal[s]:
            terminated = True
            break
        a = sample_index(pi_cdf[t][s] if per_step else pi_cdf[s], ua)
        states.append(s)
        actions.append(a)
        rewards.append(float(r[s, a]))
        if succ is None:
            s = sample_index(P_cdf[s, a], us)
        else:
            s = int(succ[s, a, 0 if succ.shape[2] == 1 else sample_index(P_cdf[s, a], us)])
    terminated = terminated or bool(terminal[s])
    return states, actions, rewards, len(states), terminated, s


def reinforce_gradient(states, actions, rewards, pi, gamma, beta, horizon, lambda_,
                       discount_weight=True):
    """(4.10) with the gamma^t weight: sum_{t <= floor(beta H)} gamma^t Q-hat_t (e_{s,a} - pi(s))
    plus lambda (1/S)(1/A - pi), in float64."""
    pi = np.asarray(pi, dtype=np.float64)
    S, A = pi.shape
    grad = np.zeros((S, A))
    T = len(rewards)
    q = np.zeros(T)
    acc = 0.0
    for t in range(T - 1, -1, -1):
        acc = rewards[t] + gamma * acc
        q[t] = (1 - gamma) * acc
    cutoff = np.floor(beta * horizon)
    for t in range(T):
        if t > cutoff:
            break
        w = (gamma**t if discount_weight else 1.0) * q[t]
        s, a = states[t], actions[t]
        grad[s] -= w * pi[s]
        grad[s, a] += w
    return grad + lambda_ * (1.0 / A - pi) / S
