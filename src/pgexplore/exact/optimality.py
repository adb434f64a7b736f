"""Optimal values and policies (thesis (1.18)-(1.25), Theorems 1.29-1.30).

Three independent solvers, which the tests require to agree: value iteration, policy
iteration, and the linear program over value functions solved by HiGHS.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from pgexplore.errors import InvalidArgumentError
from pgexplore.exact.evaluation import evaluate_policy
from pgexplore.mdp.finite import FiniteMDP


class OptimalSolution(NamedTuple):
    """V* (S,), Q* (S, A), a deterministic optimal policy (S,) and the iterations used."""

    V: np.ndarray
    Q: np.ndarray
    policy: np.ndarray
    iterations: int


def bellman_optimality(mdp: FiniteMDP, V: np.ndarray, gamma: float) -> np.ndarray:
    """Q(s, a) = (1 - gamma) r(s, a) + gamma sum_s' P(s'|s, a) V(s'), the operator in (1.23)."""
    return (1.0 - gamma) * mdp.r + gamma * mdp.P @ V


def value_iteration(
    mdp: FiniteMDP, gamma: float | None = None, tol: float = 1e-12, max_iter: int = 1_000_000
) -> OptimalSolution:
    """Iterate V <- max_a Q until ||V - V*||_inf <= tol (contraction bound gamma/(1-gamma))."""
    g = mdp.resolve_gamma(gamma)
    V = np.zeros(mdp.n_states)
    stop = tol * (1.0 - g) / max(g, 1e-300)
    for it in range(1, max_iter + 1):
        V_new = bellman_optimality(mdp, V, g).max(axis=1)
        converged = np.max(np.abs(V_new - V)) <= stop
        V = V_new
        if converged:
            Q = bellman_optimality(mdp, V, g)
            return OptimalSolution(V=V, Q=Q, policy=Q.argmax(axis=1), iterations=it)
    raise InvalidArgumentError(f"value iteration did not converge in {max_iter} iterations")


def policy_iteration(
    mdp: FiniteMDP, gamma: float | None = None, max_iter: int = 10_000
) -> OptimalSolution:
    """Howard's policy iteration with exact evaluation; switches action only on strict gain.

    The strict-gain rule (tolerance relative to the reward scale) keeps it from cycling
    between tied actions, so it stops at an exact fixed point of (1.23).
    """
    g = mdp.resolve_gamma(gamma)
    scale = max(1.0, float(np.abs(mdp.r).max()))
    policy = np.zeros(mdp.n_states, dtype=np.int64)
    for it in range(1, max_iter + 1):
        V = evaluate_policy(mdp, policy, g).V
        Q = bellman_optimality(mdp, V, g)
        best = Q.argmax(axis=1)
        gain = Q[np.arange(mdp.n_states), best] - Q[np.arange(mdp.n_states), policy]
        improve = gain > 1e-12 * scale
        if not improve.any():
            return OptimalSolution(V=V, Q=Q, policy=policy, iterations=it)
        policy = np.where(improve, best, policy)
    raise InvalidArgumentError(f"policy iteration did not converge in {max_iter} iterations")


def solve_lp(mdp: FiniteMDP, gamma: float | None = None) -> np.ndarray:
    """V* as the solution of the primal LP  min sum_s V(s)  s.t.  V >= T_a V  for all a.

    Each constraint is V(s) - gamma sum_s' P(s'|s,a) V(s') >= (1 - gamma) r(s, a). With all
    weights positive the unique optimum is V* (solved by SciPy's HiGHS).
    """
    g = mdp.resolve_gamma(gamma)
    S, A = mdp.n_states, mdp.n_actions
    eye = np.eye(S)
    # rows (s, a): -(e_s - gamma P[s, a]) V <= -(1 - gamma) r(s, a)
    A_ub = -(eye[:, None, :] - g * mdp.P).reshape(S * A, S)
    b_ub = -(1.0 - g) * mdp.r.reshape(S * A)
    from scipy.optimize import linprog  # lazy: importing SciPy's optimize costs 0.3 s

    res = linprog(np.ones(S), A_ub=A_ub, b_ub=b_ub, bounds=[(None, None)] * S, method="highs")
    if res.status != 0:
        raise InvalidArgumentError(f"the LP for V* failed: {res.message}")
    return np.asarray(res.x)


def optimal_actions(Q: np.ndarray, tol: float | None = None) -> list[list[int]]:
    """argmax_a Q*(s, a) per state (Theorem 1.30), ties within ``tol`` (default 1e-9 * scale)."""
    Q = np.asarray(Q, dtype=np.float64)
    if tol is None:
        tol = 1e-9 * max(1.0, float(np.abs(Q).max()))
    best = Q.max(axis=1, keepdims=True)
    return [np.flatnonzero(row).tolist() for row in best - tol <= Q]


def optimal_policy_uniform(Q: np.ndarray, tol: float | None = None) -> np.ndarray:
    """The optimal policy that spreads uniformly over each state's optimal actions, (S, A)."""
    pi = np.zeros_like(np.asarray(Q, dtype=np.float64))
    for s, acts in enumerate(optimal_actions(Q, tol)):
        pi[s, acts] = 1.0 / len(acts)
    return pi


def solve(mdp: FiniteMDP, gamma: float | None = None) -> OptimalSolution:
    """V*, Q* and an optimal deterministic policy, by policy iteration (exact)."""
    return policy_iteration(mdp, gamma)
