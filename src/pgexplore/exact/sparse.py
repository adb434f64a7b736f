"""Exact quantities of a ``SparseMDP`` by iterations on its successor lists, float64.

The dense solvers of ``pgexplore.exact`` need the S x A x S kernel; these need only the lists,
held as a SciPy CSR matrix P (S A x S, S A K entries) or P_pi (S x S): each Bellman sweep is
one sparse product. They iterate to a tolerance on the sweep's change: a sweep that moves V
by at most ``tol`` (1 - gamma) leaves |V - V_limit| <= tol (the contraction bound), values
measured in units of max(1, max |r|) (``reward_scale``); each
stops after enough sweeps to converge from any start, an error then, naming the MDP.
Where that would take more than ``DIRECT_SWEEPS`` sweeps (gamma near 1: crossroads depth
10,000 has gamma = 0.9999, about 320,000 sweeps), the linear systems are solved directly by
SciPy's sparse LU (``spsolve``) and V* by policy iteration on them.
"""

from __future__ import annotations

import math

import numpy as np
import scipy.sparse as sp

from pgexplore.errors import NumericalError
from pgexplore.mdp.sparse import SparseMDP

TOLERANCE = 1e-10
DIRECT_SWEEPS = 5000


def sweep_cap(gamma: float, tol: float) -> int:
    """Sweeps that bring any start within ``tol`` (1 - gamma) of the fixed point, plus 10."""
    return 10 if gamma == 0 else math.ceil(math.log(tol * (1 - gamma) / 2) / math.log(gamma)) + 10


def kernel(mdp: SparseMDP) -> sp.csr_matrix:
    """P as an (S A) x S CSR matrix: row s A + a holds P(.|s, a)."""
    S, A, K = mdp.succ.shape
    # Copies: SciPy sorts its index arrays in place, and the MDP's arrays are read-only.
    return sp.csr_matrix((mdp.prob.reshape(-1).copy(), mdp.succ.reshape(-1).copy(),
                          np.arange(0, S * A * K + 1, K)), shape=(S * A, S))


def policy_kernel(mdp: SparseMDP, pi: np.ndarray) -> sp.csr_matrix:
    """P_pi(s, s') = sum_a pi(a|s) P(s'|s, a) as an S x S CSR matrix (duplicates summed)."""
    S, A, K = mdp.succ.shape
    w = (pi[..., None] * mdp.prob).reshape(-1)
    m = sp.csr_matrix((w, mdp.succ.reshape(-1).copy(), np.arange(0, S * A * K + 1, A * K)),
                      shape=(S, S))
    m.sum_duplicates()
    return m


def q_values(mdp: SparseMDP, V: np.ndarray, gamma: float, P: sp.csr_matrix | None = None) -> np.ndarray:
    """Q(s, a) = (1 - gamma) r(s, a) + gamma sum_s' P(s'|s, a) V(s'), (1.14); (S, A)."""
    P = kernel(mdp) if P is None else P
    return (1.0 - gamma) * mdp.r + gamma * (P @ V).reshape(mdp.r.shape)


def reward_scale(mdp: SparseMDP) -> float:
    """max(1, max |r|): the tolerances are relative to it, as float64 cannot resolve 1e-13 on
    values of thousands (RiverSwim's 3,000)."""
    return max(1.0, float(np.max(np.abs(mdp.r), initial=0.0)))


def _direct(gamma: float, tol: float) -> bool:
    return sweep_cap(gamma, tol) > DIRECT_SWEEPS


def _solve(P_pi: sp.csr_matrix, b: np.ndarray, gamma: float, transpose: bool = False) -> np.ndarray:
    """x with (I - gamma P_pi) x = b (or its transpose), by sparse LU."""
    from scipy.sparse.linalg import spsolve

    M = sp.identity(P_pi.shape[0], format="csc") - gamma * (P_pi.T if transpose else P_pi).tocsc()
    return np.asarray(spsolve(M, b))


def optimal_values(mdp: SparseMDP, gamma: float, tol: float = TOLERANCE,
                   direct: bool | None = None) -> tuple[np.ndarray, np.ndarray]:
    """(V*, Q*) by value iteration, the Bellman optimality operator (Theorem 1.30), or by
    policy iteration with direct solves when gamma is near 1 (``direct`` forces either)."""
    P = kernel(mdp)
    if _direct(gamma, tol) if direct is None else direct:
        gain = tol * (1 - gamma) * reward_scale(mdp)  # an improvement above round-off
        actions = np.zeros(mdp.n_states, int)
        for _ in range(10 * mdp.n_states + 10):
            pi = np.eye(mdp.n_actions)[actions]
            V = _solve(policy_kernel(mdp, pi), (1.0 - gamma) * mdp.r[np.arange(mdp.n_states), actions], gamma)
            Q = q_values(mdp, V, gamma, P)
            better = Q.max(axis=1) > Q[np.arange(mdp.n_states), actions] + gain
            if not better.any():
                return V, Q
            actions = np.where(better, Q.argmax(axis=1), actions)
        raise NumericalError(f"policy iteration on {mdp.name!r} did not converge")
    V = np.zeros(mdp.n_states)
    stop = tol * (1 - gamma) * reward_scale(mdp)
    for _ in range(sweep_cap(gamma, tol)):
        new = q_values(mdp, V, gamma, P).max(axis=1)
        if np.max(np.abs(new - V)) <= stop:
            return new, q_values(mdp, new, gamma, P)
        V = new
    raise NumericalError(f"value iteration on {mdp.name!r} did not converge")


def policy_values(mdp: SparseMDP, pi: np.ndarray, gamma: float, tol: float = TOLERANCE,
                  V0: np.ndarray | None = None) -> np.ndarray:
    """V^pi (1.11) by iterating V = (1 - gamma) r_pi + gamma P_pi V from ``V0``; (S,)."""
    P_pi = policy_kernel(mdp, pi)
    base = (1.0 - gamma) * (pi * mdp.r).sum(axis=1)
    if _direct(gamma, tol):
        return _solve(P_pi, base, gamma)
    V = np.zeros(mdp.n_states) if V0 is None else np.asarray(V0, dtype=np.float64)
    stop = tol * (1 - gamma) * reward_scale(mdp)
    for _ in range(sweep_cap(gamma, tol)):
        new = base + gamma * (P_pi @ V)
        if np.max(np.abs(new - V)) <= stop:
            return new
        V = new
    raise NumericalError(f"policy evaluation on {mdp.name!r} did not converge")


def visitation(mdp: SparseMDP, pi: np.ndarray, gamma: float, rho: np.ndarray,
               tol: float = TOLERANCE) -> np.ndarray:
    """d^pi_rho = (1 - gamma) sum_t gamma^t rho P_pi^t (1.5), by the fixed point
    d = (1 - gamma) rho + gamma P_pi^T d (it contracts by gamma in l1); (S,)."""
    if _direct(gamma, tol):
        return np.clip(_solve(policy_kernel(mdp, pi), (1.0 - gamma) * rho, gamma, transpose=True), 0.0, None)
    P_t = policy_kernel(mdp, pi).T.tocsr()
    d = (1.0 - gamma) * rho
    for _ in range(sweep_cap(gamma, tol)):
        new = (1.0 - gamma) * rho + gamma * (P_t @ d)
        if np.abs(new - d).sum() <= tol * (1 - gamma):
            return np.clip(new, 0.0, None)
        d = new
    raise NumericalError(f"visitation on {mdp.name!r} did not converge")
