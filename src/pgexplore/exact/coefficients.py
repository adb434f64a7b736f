"""Error, regret and the exploration coefficients of thesis chapter 3.

err (1.29), regret (1.30)/(5.2), distribution mismatch coefficient (3.6), exploitation
coefficient (Def 3.11) and the optimal explorative policy pi^E with d-tilde (Def 3.14).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import NamedTuple

import numpy as np

from pgexplore.errors import InvalidArgumentError
from pgexplore.exact.evaluation import as_distribution, policy_value, truncated_value
from pgexplore.exact.optimality import solve
from pgexplore.exact.visitation import state_visitation
from pgexplore.mdp.finite import FiniteMDP


def error(mdp: FiniteMDP, pi: object, gamma: float | None = None, rho: object = None) -> float:
    """err_rho(pi) = V*(rho) - V^pi(rho), (1.29)."""
    g = mdp.resolve_gamma(gamma)
    x = as_distribution(mdp, rho)
    return float(x @ solve(mdp, g).V) - policy_value(mdp, pi, g, x)


def regret(
    mdp: FiniteMDP,
    policies: Sequence[object],
    gamma: float | None = None,
    rho: object = None,
    horizons: Sequence[int] | None = None,
) -> float:
    """regret(K) = sum_{k<K} (V*(rho) - V^{pi_k}(rho)), (1.30).

    With ``horizons`` (one H^k per policy) the truncated value (5.1) replaces V^{pi_k}, as in
    (5.2), which is what an algorithm whose episodes stop after H^k steps can measure.
    """
    g = mdp.resolve_gamma(gamma)
    x = as_distribution(mdp, rho)
    v_star = float(x @ solve(mdp, g).V)
    if horizons is not None and len(horizons) != len(policies):
        raise InvalidArgumentError(
            f"got {len(horizons)} horizons for {len(policies)} policies; they must match"
        )
    total = 0.0
    for k, pi in enumerate(policies):
        v = policy_value(mdp, pi, g, x) if horizons is None else truncated_value(
            mdp, pi, horizons[k], g, x
        )
        total += v_star - v
    return total


def mismatch_coefficient(
    mdp: FiniteMDP, pi: object, gamma: float | None = None, rho: object = None, mu: object = "uniform"
) -> float:
    """|| d^pi_rho / mu ||_inf, (3.6); inf when mu misses a state that d^pi_rho visits."""
    from pgexplore.exact.control import mismatch

    return mismatch(state_visitation(mdp, pi, gamma, rho), as_distribution(mdp, mu, "mu"))


def max_visitation(mdp: FiniteMDP, gamma: float | None = None, mu: object = None) -> np.ndarray:
    """max_pi d^pi_mu(s) for every state s, shape (S,).

    For each s this is the optimal normalized value from mu of the MDP with reward 1{s' = s}
    (Lemma 4.1: V = sum d r), solved exactly by policy iteration on the successor lists,
    restricted to the states reachable from mu (``exact.control.max_visitation``; a test
    checks it against one dense policy iteration per state).
    """
    from pgexplore.exact.control import max_visitation as by_lists

    return by_lists(mdp, gamma, mu)


def exploitation_coefficient(
    mdp: FiniteMDP, gamma: float | None = None, mu: object = None
) -> float:
    """sum_s max_pi d^pi_mu(s), Definition 3.11 (mu defaults to the start distribution)."""
    return float(max_visitation(mdp, gamma, mu).sum())


def occupancy_constraints(
    mdp: FiniteMDP, gamma: float, mu: np.ndarray, sparse: bool = False
) -> tuple[np.ndarray, np.ndarray]:
    """Flow constraints of discounted occupancy measures d(s, a) >= 0 started from mu.

    sum_a d(s', a) - gamma sum_{s,a} P(s'|s, a) d(s, a) = (1 - gamma) mu(s') for every s'.
    Returns (A_eq of shape (S, S*A), b_eq of shape (S,)); ``sparse``: A_eq as a SciPy CSR
    matrix with S A (K + 1) entries (K successors a pair) instead of S^2 A.
    """
    S, A = mdp.n_states, mdp.n_actions
    if sparse:
        import scipy.sparse as sp

        from pgexplore.exact.solver import solver

        P = solver(mdp).kernel
        flows = sp.kron(sp.identity(S, format="csr"), np.ones((1, A)), format="csr")
        return (flows - gamma * P.T).tocsr(), (1.0 - gamma) * mu
    A_eq = np.repeat(np.eye(S), A, axis=1) - gamma * mdp.P.reshape(S * A, S).T
    return A_eq, (1.0 - gamma) * mu


SIMPLEX_MAX_STATES = 200


class ExplorativePolicy(NamedTuple):
    """pi^E (S, A), d-tilde = min_s d^{pi^E}_mu(s), and d^{pi^E}_mu (S,) (Definition 3.14)."""

    policy: np.ndarray
    d_tilde: float
    visitation: np.ndarray


def optimal_explorative_policy(
    mdp, gamma: float | None = None, mu: object = None, exclude_terminal: bool = False
) -> ExplorativePolicy:
    """pi^E in argmax_pi min_s d^pi_mu(s), Definition 3.14, by an LP over occupancy measures.

    maximize t  s.t.  sum_a d(s, a) >= t for all s, d in the occupancy polytope of mu (HiGHS,
    fed sparse constraint matrices: S A (K + 1) + S (A + 1) entries, not S^2 A).
    pi^E(a|s) = d(s, a) / sum_a d(s, a), uniform where d(s) = 0 (only when d-tilde = 0).
    ``exclude_terminal`` takes the min over non-terminal states only (samplers never start an
    episode in a terminal state). Note: on crossroads the max-min policy is not the thesis'
    "always a0" of section 6.2.2: returning to s0 from s_H raises the deepest states' mass.
    ``mdp``: a FiniteMDP or a SparseMDP (its successor lists give the constraints).
    """
    g = mdp.resolve_gamma(gamma)
    m = as_distribution(mdp, mu, "mu")
    S, A = mdp.n_states, mdp.n_actions
    import scipy.sparse as sp

    A_eq, b_eq = occupancy_constraints(mdp, g, m, sparse=True)
    A_eq = sp.hstack([A_eq, sp.csr_matrix((S, 1))], format="csr")
    rows = np.flatnonzero(~mdp.terminal) if exclude_terminal else np.arange(S)
    if rows.size == 0:
        raise InvalidArgumentError("every state is terminal: there is nothing to explore")
    flows = sp.kron(sp.identity(S, format="csr"), np.ones((1, A)), format="csr")[rows]
    A_ub = sp.hstack([-flows, sp.csr_matrix(np.ones((rows.size, 1)))], format="csr")
    c = np.zeros(S * A + 1)
    c[-1] = -1.0
    from scipy.optimize import linprog  # lazy: importing SciPy's optimize costs 0.3 s

    # HiGHS's dual simplex up to SIMPLEX_MAX_STATES states, its interior point beyond (random
    # sparse MDPs, 4 actions: 1,000 states 70 s by simplex, 8 s by the interior point).
    method = "highs" if S <= SIMPLEX_MAX_STATES else "highs-ipm"
    res = linprog(c, A_ub=A_ub, b_ub=np.zeros(rows.size), A_eq=A_eq, b_eq=b_eq,
                  bounds=[(0, None)] * (S * A + 1), method=method)
    if res.status != 0:
        raise InvalidArgumentError(f"the LP for the explorative policy failed: {res.message}")
    d_sa = np.clip(res.x[:-1].reshape(S, A), 0.0, None)
    d_s = d_sa.sum(axis=1)
    pi = np.full((S, A), 1.0 / A)
    pos = d_s > 0
    pi[pos] = d_sa[pos] / d_s[pos, None]
    from pgexplore.exact.solver import solver

    visitation = solver(mdp).visitation(pi, g, m)
    return ExplorativePolicy(policy=pi, d_tilde=float(visitation[rows].min()),
                             visitation=visitation)
