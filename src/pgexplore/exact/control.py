"""Exact control problems at scale, on successor lists (float64): the S reach problems behind
the exploitation coefficient (Definition 3.11), reachability and the mismatch coefficient.
V*, the values of a policy and its visitation, for any size, are the MDP's solver's
(``exact.solver``: dense solves when small, the successor lists beyond).

``max_visitation`` is max_pi d^pi_mu(s) for every s: the optimal normalized value from mu of
the MDP with reward 1{s} (Lemma 4.1), one control problem per state reachable from mu (the
others are never visited: their entry is 0). On a deterministic MDP, or with gamma near 1,
each is solved by policy iteration with a sparse LU of (I - gamma P_pi), starting from the
policy that steps toward s (one or two solves each: taxi's 500 in 0.3 s); on a stochastic MDP
by value iteration on blocks of targets at once (a random graph's LU fills in). The dense loop
paid S dense policy iterations with S x S solves (taxi 78 s).
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp

from pgexplore.errors import NumericalError
from pgexplore.exact import sparse as sparse_exact
from pgexplore.exact.evaluation import as_distribution
from pgexplore.exact.solver import DIRECT_SWEEPS, TIGHT, solver
from pgexplore.mdp.finite import FiniteMDP
from pgexplore.mdp.sparse import SparseMDP


def transition_graph(succ: np.ndarray, prob: np.ndarray) -> sp.csr_matrix:
    """The transition graph (S x S): an edge s -> s' where some action reaches s'."""
    S = succ.shape[0]
    on = prob.reshape(-1) > 0
    source = np.repeat(np.arange(S), succ[0].size)[on]
    return sp.csr_matrix((np.ones(int(on.sum())), (source, succ.reshape(-1)[on])), shape=(S, S))


def reachable(lists: SparseMDP, mu: np.ndarray) -> np.ndarray:
    """The states some policy reaches from the support of mu, (S,) bool (a graph search)."""
    graph = transition_graph(lists.succ, lists.prob)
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
    to an action that improves by more than 1e-14, until none does. It starts from the policy
    that steps toward s (least expected graph distance to s; on a deterministic MDP that is
    already optimal for reaching s), so that most problems take one or two evaluations."""
    from scipy.sparse.csgraph import shortest_path
    from scipy.sparse.linalg import splu

    g = mdp.resolve_gamma(gamma)
    lists = solver(mdp).lists
    m = as_distribution(mdp, mu, "mu")
    keep = reachable(lists, m)
    succ, prob = _restricted(lists, keep)
    n, _, K = succ.shape
    if K > 1 and sparse_exact.sweep_cap(g, TIGHT) <= DIRECT_SWEEPS:
        out = np.zeros(lists.n_states)
        out[keep] = _max_visitation_sweeps(succ, prob, g, m[keep])
        return out
    reverse = transition_graph(succ, prob).T.tocsr()
    mu_k = m[keep]
    out = np.zeros(lists.n_states)
    here = np.arange(n)
    # Row x of (I - gamma P_pi) in CSR: its diagonal, then x's K successors under pi.
    indptr = np.arange(0, n * (K + 1) + 1, K + 1)
    for t, s in enumerate(np.flatnonzero(keep)):
        # steps to t: the reversed graph's distances from t
        dist = shortest_path(reverse, indices=t, unweighted=True, directed=True).reshape(-1)
        dist = np.where(np.isfinite(dist), dist, 2.0 * n)
        actions = (prob * dist[succ]).sum(axis=-1).argmin(axis=1)
        for _ in range(max_iterations):
            cols = np.concatenate([here[:, None], succ[here, actions]], axis=1).reshape(-1)
            data = np.concatenate([np.ones((n, 1)), -g * prob[here, actions]], axis=1).reshape(-1)
            M = sp.csr_matrix((data, cols, indptr), shape=(n, n))
            M.sum_duplicates()
            b = np.zeros(n)
            b[t] = 1.0 - g
            # CSR of M is CSC of its transpose: factor M^T, solve with M (trans="T").
            V = splu(sp.csc_matrix((M.data, M.indices, M.indptr), shape=(n, n))).solve(b, trans="T")
            Q = g * (prob * V[succ]).sum(axis=-1)
            Q[t] += 1.0 - g
            better = Q.max(axis=1) > Q[here, actions] + 1e-14
            if not better.any():
                break
            actions = np.where(better, Q.argmax(axis=1), actions)
        else:
            raise NumericalError(f"policy iteration for max d(s = {s}) did not converge")
        out[s] = float(mu_k @ V)
    return out


def _max_visitation_sweeps(succ: np.ndarray, prob: np.ndarray, g: float, mu: np.ndarray,
                           block: int = 256) -> np.ndarray:
    """``max_visitation`` of a stochastic MDP by value iteration on blocks of targets at once:
    V (n, T), each sweep one sparse product P V (a random MDP's LU fills in and its policy
    iteration takes many steps: 500 states 33 s by policy iteration, against sweeps of all the
    targets together), until a sweep moves V by at most TIGHT (1 - gamma)."""
    n, A, K = succ.shape
    P = sp.csr_matrix((prob.reshape(-1), succ.reshape(-1), np.arange(0, n * A * K + 1, K)),
                      shape=(n * A, n))
    out = np.empty(n)
    for lo in range(0, n, block):
        T = np.arange(lo, min(lo + block, n))
        V = np.zeros((n, T.size))
        for _ in range(sparse_exact.sweep_cap(g, TIGHT)):
            new = g * (P @ V).reshape(n, A, T.size).max(axis=1)
            new[T, np.arange(T.size)] += 1.0 - g
            if np.max(np.abs(new - V)) <= TIGHT * (1.0 - g):
                break
            V = new
        else:
            raise NumericalError("value iteration for max d(s) did not converge")
        out[T] = mu @ new
    return out


def mismatch(d: np.ndarray, mu: np.ndarray) -> float:
    """|| d / mu ||_inf over the states d visits, (3.6): inf where mu misses one, 0 if none."""
    visited = d > 0
    if np.any(visited & (mu == 0)):
        return float("inf")
    return float(np.max(d[visited] / mu[visited])) if visited.any() else 0.0
