"""Discounted state and state-action visitation distributions (thesis (1.5)-(1.7), (1.26))."""

from __future__ import annotations

import numpy as np

from pgexplore.exact.evaluation import as_distribution, policy_matrix, transition_matrix
from pgexplore.mdp.finite import FiniteMDP


def state_visitation(
    mdp: FiniteMDP, pi: object, gamma: float | None = None, rho: object = None
) -> np.ndarray:
    """d^pi_rho(s) = (1 - gamma) sum_t gamma^t P(s_t = s), (1.5) and (1.26); shape (S,).

    Solved as the row vector d = (1 - gamma) rho^T (I - gamma P_pi)^{-1}. ``rho`` is a state,
    a distribution, "start" (default) or "uniform".
    """
    g = mdp.resolve_gamma(gamma)
    P_pi = transition_matrix(mdp, policy_matrix(mdp, pi))
    x = as_distribution(mdp, rho)
    d = np.linalg.solve((np.eye(mdp.n_states) - g * P_pi).T, (1.0 - g) * x)
    return np.clip(d, 0.0, None)  # solve can leave -1e-18 where d is exactly 0


def state_action_visitation(
    mdp: FiniteMDP, pi: object, gamma: float | None = None, rho: object = None
) -> np.ndarray:
    """d^pi_rho(s, a) = pi(a|s) d^pi_rho(s), (1.6)-(1.7); shape (S, A)."""
    pm = policy_matrix(mdp, pi)
    return state_visitation(mdp, pm, gamma, rho)[:, None] * pm
