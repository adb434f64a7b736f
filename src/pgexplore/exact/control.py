"""Exact control problems at scale, on successor lists (float64): V* for any size, and the S
reach problems behind the exploitation coefficient (Definition 3.11).

``optimal`` takes a ``FiniteMDP`` or a ``SparseMDP``: a small dense MDP keeps the dense policy
iteration (``exact.solve``); any other is solved on its successor lists
(``exact.sparse.optimal_values``: value iteration to ``TIGHT`` on the sweep's change, or
policy iteration with sparse LU where gamma is near 1), so V* of 100,000 states costs sweeps
of S A K products instead of S x S solves.

``max_visitation`` is max_pi d^pi_mu(s) for every s: the optimal normalized value from mu of
the MDP with reward 1{s} (Lemma 4.1), one control problem per state. Each is solved by policy
iteration with a sparse LU of (I - gamma P_pi) restricted to the states reachable from mu
(the others are never visited: their entry is 0), starting from the policy that is greedy
for the one-step reward. Cost: S problems of a few sparse solves each, where the dense loop
paid S dense policy iterations with S x S solves.
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp

from pgexplore.errors import NumericalError
from pgexplore.exact import sparse as sparse_exact
from pgexplore.exact.evaluation import as_distribution
from pgexplore.mdp.finite import FiniteMDP
from pgexplore.mdp.sparse import SparseMDP, sparse_from_dense

# Dense MDPs up to this many states keep the dense solvers (exact and fast when small).
DENSE_MAX_STATES = 64
# The sparse solvers' tolerance on a sweep's change: |V - V*| <= TIGHT.
TIGHT = 1e-13


def as_lists(mdp: FiniteMDP | SparseMDP) -> SparseMDP:
    """``mdp`` as successor lists (a ``SparseMDP`` as it is)."""
    return mdp if isinstance(mdp, SparseMDP) else sparse_from_dense(mdp)


def optimal(mdp: FiniteMDP | SparseMDP, gamma: float) -> tuple[np.ndarray, np.ndarray]:
    """(V*, Q*) (Theorem 1.30): dense policy iteration up to DENSE_MAX_STATES states, the
    successor-list solvers beyond (within TIGHT of the dense answer)."""
    if isinstance(mdp, FiniteMDP) and mdp.n_states <= DENSE_MAX_STATES:
        from pgexplore.exact.optimality import solve

        sol = solve(mdp, gamma)
        return sol.V, sol.Q
    return sparse_exact.optimal_values(as_lists(mdp), gamma, tol=TIGHT)


def reachable(lists: SparseMDP, mu: np.ndarray) -> np.ndarray:
    """The states some policy reaches from the support of mu, (S,) bool (a graph search)."""
    S = lists.n_states
    on = lists.prob.reshape(-1) > 0
    source = np.repeat(np.arange(S), lists.succ[0].size)[on]
    graph = sp.csr_matrix((np.ones(int(on.sum())), (source, lists.succ.reshape(-1)[on])),
                          shape=(S, S))
    seen = mu > 0
    frontier = seen.copy()
    while frontier.any():
        nxt = (graph.T @ frontier.astype(float)) > 0
        frontier = nxt & ~seen
        seen |= nxt
    return seen


def _restricted(lists: SparseMDP, keep: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """succ / prob of the states ``keep``, renumbered (their successors are in ``keep``)."""
    index = np.full(lists.n_states, -1)
    index[keep] = np.arange(int(keep.sum()))
    return index[lists.succ[keep]], lists.prob[keep]


def max_visitation(mdp: FiniteMDP | SparseMDP, gamma: float | None = None, mu: object = None,
                   max_iterations: int = 1000) -> np.ndarray:
    """max_pi d^pi_mu(s) for every state s, (S,) (the terms of Definition 3.11).

    Problem s maximizes V_s(mu), V_s the normalized value of the reward 1{x = s} (every
    action; a terminal target counts, as its absorbing loop is visited), by policy iteration:
    evaluate (I - gamma P_pi) V = (1 - gamma) r_pi with SciPy's sparse LU, switch each state
    to an action that improves by more than 1e-14, until none does."""
    from scipy.sparse.linalg import splu

    g = mdp.resolve_gamma(gamma)
    lists = as_lists(mdp)
    m = as_distribution(mdp, mu, "mu")
    keep = reachable(lists, m)
    succ, prob = _restricted(lists, keep)
    n, _, K = succ.shape
    rows = np.repeat(np.arange(n), K)
    mu_k = m[keep]
    out = np.zeros(lists.n_states)
    targets = np.flatnonzero(keep)
    eye = sp.identity(n, format="csc")
    for t, s in enumerate(targets):
        # The one-step greedy start: at s any action, elsewhere the action most likely to
        # step onto s (ties: action 0).
        onto = (prob * (succ == t)).sum(axis=-1)
        actions = onto.argmax(axis=1)
        for _ in range(max_iterations):
            P_pi = sp.csr_matrix((prob[np.arange(n), actions].reshape(-1),
                                  (rows, succ[np.arange(n), actions].reshape(-1))), shape=(n, n))
            b = np.zeros(n)
            b[t] = 1.0 - g
            V = splu((eye - g * P_pi).tocsc()).solve(b)
            Q = g * (prob * V[succ]).sum(axis=-1)
            Q[t] += 1.0 - g
            better = Q.max(axis=1) > Q[np.arange(n), actions] + 1e-14
            if not better.any():
                break
            actions = np.where(better, Q.argmax(axis=1), actions)
        else:
            raise NumericalError(f"policy iteration for max d(s = {s}) did not converge")
        out[s] = float(mu_k @ V)
    return out


def visitation(mdp: FiniteMDP | SparseMDP, pi: np.ndarray, gamma: float, rho: object) -> np.ndarray:
    """d^pi_rho (1.5): the dense solve up to DENSE_MAX_STATES states, the successor lists'
    fixed point beyond; (S,)."""
    x = as_distribution(mdp, rho)
    if isinstance(mdp, FiniteMDP) and mdp.n_states <= DENSE_MAX_STATES:
        from pgexplore.exact.visitation import state_visitation

        return state_visitation(mdp, pi, gamma, x)
    return sparse_exact.visitation(as_lists(mdp), pi, gamma, x, tol=TIGHT)
