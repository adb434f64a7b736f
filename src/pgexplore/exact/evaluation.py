"""Exact policy evaluation in the normalized convention (thesis (1.11)-(1.17), (5.1)).

All values carry the factor (1 - gamma): V, Q lie in [r_inf, r_sup] and V = sum d r (Lemma 4.1).
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from pgexplore.errors import InvalidArgumentError
from pgexplore.mdp.checks import check_distribution, check_gamma, row_sum_tolerance
from pgexplore.mdp.finite import FiniteMDP


class PolicyValues(NamedTuple):
    """V (S,), Q (S, A) and A = Q - V (S, A) of one policy, normalized (1.11), (1.12), (1.17)."""

    V: np.ndarray
    Q: np.ndarray
    A: np.ndarray


def policy_matrix(mdp: FiniteMDP, pi: object) -> np.ndarray:
    """Return ``pi`` as an (S, A) row-stochastic float64 matrix.

    Accepts an (S, A) matrix of probabilities or an (S,) vector of action indices (a
    deterministic policy, Definition 1.5). Errors name the offending state.
    """
    S, A = mdp.n_states, mdp.n_actions
    arr = np.asarray(pi)
    if arr.ndim == 1 and np.issubdtype(arr.dtype, np.integer):
        if arr.shape != (S,):
            raise InvalidArgumentError(f"deterministic policy has shape {arr.shape}, expected ({S},)")
        bad = np.flatnonzero((arr < 0) | (arr >= A))
        if bad.size:
            s = bad[0]
            raise InvalidArgumentError(f"policy action {arr[s]} in state {s} is out of range [0, {A})")
        out = np.zeros((S, A))
        out[np.arange(S), arr] = 1.0
        return out
    in_dtype = arr.dtype if np.issubdtype(arr.dtype, np.floating) else np.float64
    arr = np.asarray(pi, dtype=np.float64)
    if arr.shape != (S, A):
        raise InvalidArgumentError(f"policy has shape {arr.shape}, expected ({S}, {A})")
    bad = np.argwhere(~np.isfinite(arr) | (arr < 0))
    if bad.size:
        s, a = bad[0]
        raise InvalidArgumentError(f"policy pi[{s}, {a}] = {arr[s, a]} is not a probability")
    sums = arr.sum(axis=1)
    tol = max(row_sum_tolerance(A, in_dtype), 1e-9)
    bad = np.flatnonzero(np.abs(sums - 1.0) > tol)
    if bad.size:
        s = bad[0]
        raise InvalidArgumentError(
            f"policy row for state {s} sums to {float(sums[s]):.12g}, expected 1 (tolerance {tol:.1e})"
        )
    return arr / sums[:, None]


def as_distribution(mdp: FiniteMDP, rho: object = None, name: str = "rho") -> np.ndarray:
    """Return a state distribution: None or "start" (the MDP's), "uniform", a state, or a vector.
    Also for a ``SparseMDP`` (states by index only)."""
    S = mdp.n_states
    if rho is None or (isinstance(rho, str) and rho == "start"):
        return np.asarray(mdp.start, dtype=np.float64)
    if isinstance(rho, str) and rho == "uniform":
        return np.full(S, 1.0 / S)
    if isinstance(rho, (str, int, np.integer)) and not isinstance(rho, bool):
        out = np.zeros(S)
        out[mdp.state_index(rho)] = 1.0
        return out
    return check_distribution(rho, S, name)


def transition_matrix(mdp: FiniteMDP, pi: np.ndarray) -> np.ndarray:
    """P_pi[s, s'] = sum_a pi(a|s) P(s'|s, a), shape (S, S)."""
    return np.einsum("sa,sat->st", pi, mdp.P)


def evaluate_policy(mdp: FiniteMDP, pi: object, gamma: float | None = None) -> PolicyValues:
    """Solve the Bellman equations (1.15)-(1.16) for V, Q, A of ``pi`` by one linear solve.

    V = (I - gamma P_pi)^{-1} (1 - gamma) r_pi;  Q = (1 - gamma) r + gamma P V  (1.14).
    """
    g = mdp.resolve_gamma(gamma)
    pm = policy_matrix(mdp, pi)
    P_pi = transition_matrix(mdp, pm)
    r_pi = np.einsum("sa,sa->s", pm, mdp.r)
    V = np.linalg.solve(np.eye(mdp.n_states) - g * P_pi, (1.0 - g) * r_pi)
    Q = (1.0 - g) * mdp.r + g * mdp.P @ V
    return PolicyValues(V=V, Q=Q, A=Q - V[:, None])


def policy_value(
    mdp: FiniteMDP, pi: object, gamma: float | None = None, rho: object = None
) -> float:
    """V^pi(rho) = E_{s ~ rho} V^pi(s), (1.27)."""
    return float(as_distribution(mdp, rho) @ evaluate_policy(mdp, pi, gamma).V)


def truncated_value(
    mdp: FiniteMDP, pi: object, horizon: int, gamma: float | None = None, rho: object = None
) -> float:
    """Truncated value (5.1): (1 - gamma) E_rho E[sum_{t < H} gamma^t r(s_t, a_t)]."""
    if isinstance(horizon, bool) or not isinstance(horizon, (int, np.integer)) or horizon < 0:
        raise InvalidArgumentError(f"horizon must be a non-negative integer, got {horizon!r}")
    g = mdp.resolve_gamma(gamma)
    pm = policy_matrix(mdp, pi)
    P_pi = transition_matrix(mdp, pm)
    r_pi = np.einsum("sa,sa->s", pm, mdp.r)
    x = as_distribution(mdp, rho)
    total, weight = 0.0, 1.0
    for _ in range(int(horizon)):
        total += weight * float(x @ r_pi)
        x = x @ P_pi
        weight *= g
    return (1.0 - g) * total


__all__ = [
    "PolicyValues",
    "as_distribution",
    "check_gamma",
    "evaluate_policy",
    "policy_matrix",
    "policy_value",
    "transition_matrix",
    "truncated_value",
]
