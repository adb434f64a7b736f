"""Softmax and direct parametrizations, regularizers and exact gradients (thesis 2.2, 3.1, 4).

Everything is in the normalized convention (1.11), so the policy gradient theorem carries a
factor 1/(1 - gamma):  dV(mu)/dtheta_{s,a} = d_mu(s) pi(a|s) A(s, a) / (1 - gamma), as in (4.5).
(The thesis writes (2.7) without it, in the unnormalized convention.)
"""

from __future__ import annotations

import numpy as np

from pgexplore.errors import InvalidArgumentError
from pgexplore.exact.evaluation import as_distribution, evaluate_policy
from pgexplore.exact.visitation import state_visitation
from pgexplore.mdp.finite import FiniteMDP


def _theta(mdp: FiniteMDP, theta: object) -> np.ndarray:
    arr = np.asarray(theta, dtype=np.float64)
    if arr.shape != (mdp.n_states, mdp.n_actions):
        raise InvalidArgumentError(
            f"theta has shape {arr.shape}, expected ({mdp.n_states}, {mdp.n_actions})"
        )
    bad = np.argwhere(~np.isfinite(arr))
    if bad.size:
        s, a = bad[0]
        raise InvalidArgumentError(f"theta[{s}, {a}] = {arr[s, a]} is not finite")
    return arr


def log_softmax(theta: np.ndarray) -> np.ndarray:
    """log pi_theta(a|s), shifted by the row max so that logits of +-1e300 stay finite."""
    theta = np.asarray(theta, dtype=np.float64)
    z = theta - theta.max(axis=-1, keepdims=True)
    return z - np.log(np.exp(z).sum(axis=-1, keepdims=True))


def softmax(theta: np.ndarray) -> np.ndarray:
    """pi_theta(a|s) = exp(theta_{s,a}) / sum_b exp(theta_{s,b}) (section 2.2.1), stable."""
    return np.exp(log_softmax(theta))


def value_gradient_softmax(
    mdp: FiniteMDP, theta: object, gamma: float | None = None, mu: object = None
) -> np.ndarray:
    """Exact gradient of V^{pi_theta}(mu) for the softmax parametrization, (2.10)/(4.5).

    Returns (S, A): d_mu(s) pi(a|s) A(s, a) / (1 - gamma).
    """
    from pgexplore.exact.solver import solver

    g = mdp.resolve_gamma(gamma)
    pi = softmax(_theta(mdp, theta))
    sol = solver(mdp)
    d = sol.visitation(pi, g, as_distribution(mdp, mu, "mu"))
    _, Q = sol.policy_q(pi, g)
    # A(s, a) = sum_b pi(b|s) (Q(s, a) - Q(s, b)): exact where Q - V would cancel to round-off
    # at near-deterministic policies (Lemma 3.2's vanishing gradient stays ~0, not ~1e-16).
    A = np.einsum("sb,sab->sa", pi, Q[:, :, None] - Q[:, None, :])
    return d[:, None] * pi * A / (1.0 - g)


def value_gradient_direct(
    mdp: FiniteMDP, pi: object, gamma: float | None = None, mu: object = None
) -> np.ndarray:
    """Exact gradient of V^pi(mu) w.r.t. the direct parameters pi(a|s), (2.7) normalized.

    Returns (S, A): d_mu(s) Q(s, a) / (1 - gamma), the derivative of the value as a function
    of the S*A table entries (before any projection onto the simplex).
    """
    g = mdp.resolve_gamma(gamma)
    values = evaluate_policy(mdp, pi, g)
    d = state_visitation(mdp, pi, g, as_distribution(mdp, mu, "mu"))
    return d[:, None] * values.Q / (1.0 - g)


def log_barrier(theta: object) -> float:
    """R(theta) = (1/(S A)) sum_{s,a} log pi_theta(a|s), the regularizer of (4.1).

    This is -KL(Unif_A, pi(.|s)) averaged over states minus log|A| (Definition 3.5 up to the
    constant): the objective L_lambda = V + lambda R penalizes small probabilities.
    """
    logp = log_softmax(np.asarray(theta, dtype=np.float64))
    return float(logp.mean())


def log_barrier_gradient(theta: object) -> np.ndarray:
    """dR/dtheta_{s,a} = (1/S) (1/A - pi(a|s)), the second term of (4.5); shape (S, A)."""
    theta = np.asarray(theta, dtype=np.float64)
    S, A = theta.shape
    return (1.0 / A - softmax(theta)) / S


def entropy(theta: object) -> float:
    """R^E(theta) = (1/S) sum_s H(pi_theta(.|s)), Definition 3.4."""
    logp = log_softmax(np.asarray(theta, dtype=np.float64))
    return float(-(np.exp(logp) * logp).sum(axis=1).mean())


def entropy_gradient(theta: object) -> np.ndarray:
    """dR^E/dtheta_{s,a} = -(1/S) pi(a|s) (log pi(a|s) + H(pi(.|s))); shape (S, A)."""
    theta = np.asarray(theta, dtype=np.float64)
    logp = log_softmax(theta)
    pi = np.exp(logp)
    H = -(pi * logp).sum(axis=1, keepdims=True)
    return -pi * (logp + H) / theta.shape[0]


def objective(
    mdp: FiniteMDP, theta: object, lambda_: float, gamma: float | None = None, mu: object = None
) -> float:
    """L_lambda(theta) = V^{pi_theta}(mu) + lambda R(theta), (4.1)."""
    theta = _theta(mdp, theta)
    g = mdp.resolve_gamma(gamma)
    v = float(as_distribution(mdp, mu, "mu") @ evaluate_policy(mdp, softmax(theta), g).V)
    return v + float(lambda_) * log_barrier(theta)


def objective_gradient(
    mdp: FiniteMDP, theta: object, lambda_: float, gamma: float | None = None, mu: object = None
) -> np.ndarray:
    """grad L_lambda(theta), (4.5): d_mu(s,a) A(s,a)/(1-gamma) + (lambda/S)(1/A - pi(a|s))."""
    theta = _theta(mdp, theta)
    return value_gradient_softmax(mdp, theta, gamma, mu) + float(lambda_) * log_barrier_gradient(
        theta
    )
