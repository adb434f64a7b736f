"""How an MDP's exact quantities are computed: asked once per MDP, here and nowhere else.

``solver(mdp)`` decides, for a ``FiniteMDP`` or a ``SparseMDP``, which of two solvers answers
every exact question a run, its metrics, its records, the sampler's tables and the Gymnasium
env ask, and keeps the answer with the MDP (it is immutable, hashed by identity):

- ``Dense``: a ``FiniteMDP`` of at most ``DENSE_MAX_STATES`` states. Its dense kernel P
  (S, A, S) gives exact linear solves (policy iteration for V*, one ``np.linalg.solve`` per
  policy) and the engine's dense metrics (an S^3 matrix product per point, cheap when small).
- ``Lists``: any other MDP, on its successor lists (``SparseMDP``; a dense one's made once):
  value iteration to ``TIGHT`` on the sweep's change, or policy iteration with sparse LU
  where gamma is near 1 (``exact.sparse``), and the engine's sparse metrics. A dense MDP and
  its successor-list twin give the same V*, values and visitations within ``TIGHT``.

The one threshold: dense kernels up to 32 states (the engine's dense metrics cost about
0.005 S^3 (log2 H + 2) rollout steps a point, which passes the sparse sweeps' cost near 32
states on the crossroads; the dense solves were measured no faster than the lists beyond it).
Storage is another question, decided when a file is read (``mdp.sparse.SPARSE_FROM_BYTES``:
a kernel over 256 MiB is never made dense).
"""

from __future__ import annotations

import weakref
from dataclasses import dataclass
from functools import cached_property

import numpy as np
import scipy.sparse as sp

from pgexplore.exact import sparse as sparse_exact
from pgexplore.exact.evaluation import as_distribution
from pgexplore.mdp.finite import FiniteMDP
from pgexplore.mdp.sparse import SparseMDP, sparse_from_dense, successor_lists

# Dense kernels (solves and metrics) up to this many states; successor lists beyond.
DENSE_MAX_STATES = 32
# The successor-list solvers' tolerance on a sweep's change: |V - V*| <= TIGHT.
TIGHT = 1e-13
# V* by policy iteration with sparse LU instead of value iteration where that needs more than
# this many sweeps, up to DIRECT_MAX_STATES states (taxi, gamma 0.99: 3,500 sweeps 1.1 s,
# policy iteration 0.1 s); beyond, a random graph's LU can fill in, and sweeps stay cheap.
DIRECT_SWEEPS = 1000
DIRECT_MAX_STATES = 50_000


@dataclass(frozen=True, eq=False)
class Solver:
    """What both solvers share: the MDP, its successor lists and its (S A) x S kernel."""

    mdp: FiniteMDP | SparseMDP

    dense = False  # whether the dense kernel P answers (``Dense``)

    @property
    def P(self) -> np.ndarray | None:  # noqa: N802 (the thesis' P)
        """The dense kernel (S, A, S) where this solver uses it, else None."""
        return None

    @cached_property
    def lists(self) -> SparseMDP:
        """The MDP as successor lists (a ``SparseMDP`` as it is), made once."""
        return self.mdp if isinstance(self.mdp, SparseMDP) else sparse_from_dense(self.mdp)

    def successors(self) -> tuple[np.ndarray, np.ndarray]:
        """(succ (S, A, K) int32, prob (S, A, K)): each pair's successors in increasing state
        order, as the sampler and the Gymnasium env draw them (the same uniform picks the same
        state as a draw from the dense row); a dense MDP's from its kernel, as given."""
        if isinstance(self.mdp, SparseMDP):
            return self.mdp.succ, self.mdp.prob
        return successor_lists(self.mdp.P)

    def with_reward(self, r: np.ndarray) -> Dense | Lists:
        """The same kind of solver for the MDP with reward ``r`` (S, A) (an inner problem)."""
        return type(self)(self.mdp.replace(r=r) if self.dense else self.lists.replace(r=r))

    @cached_property
    def kernel(self) -> sp.csr_matrix:
        """P as an (S A) x S CSR matrix: row s A + a holds P(.|s, a)."""
        return sparse_exact.kernel(self.lists)


class Dense(Solver):
    """A small ``FiniteMDP``: dense linear solves on P."""

    dense = True

    @property
    def P(self) -> np.ndarray:  # noqa: N802
        return self.mdp.P

    def optimal(self, gamma: float) -> tuple[np.ndarray, np.ndarray]:
        """(V*, Q*) (Theorem 1.30) by dense policy iteration."""
        from pgexplore.exact.optimality import solve

        sol = solve(self.mdp, gamma)
        return sol.V, sol.Q

    def policy_q(self, pi: np.ndarray, gamma: float) -> tuple[np.ndarray, np.ndarray]:
        """(V^pi, Q^pi) (1.11), (1.14) by one dense solve."""
        from pgexplore.exact.evaluation import evaluate_policy

        values = evaluate_policy(self.mdp, pi, gamma)
        return values.V, values.Q

    def policy_values(self, pi: np.ndarray, gamma: float, V0: np.ndarray | None = None
                      ) -> np.ndarray:
        """V^pi (1.11), (S,) (``V0`` unused: the solve is direct)."""
        return self.policy_q(pi, gamma)[0]

    def visitation(self, pi: np.ndarray, gamma: float, rho: object) -> np.ndarray:
        """d^pi_rho (1.5), (S,), by one dense solve; ``rho`` a state, a distribution, "start"
        or "uniform"."""
        from pgexplore.exact.visitation import state_visitation

        return state_visitation(self.mdp, pi, gamma, as_distribution(self.mdp, rho))

    def visitations(self, pis: np.ndarray, gamma: float, rhos: np.ndarray) -> np.ndarray:
        """d^{pi_i}_{rho_j} for policies (n, S, A) and starts (k, S): (n, k, S), one batched
        solve of (I - gamma P_pi)^T d = (1 - gamma) rho."""
        rhs = (1 - gamma) * rhos.T  # (S, k)
        P_pi = np.einsum("nsa,sat->nst", pis, self.mdp.P)
        M = np.eye(self.mdp.n_states) - gamma * P_pi
        d = np.linalg.solve(np.swapaxes(M, 1, 2), np.broadcast_to(rhs, (pis.shape[0], *rhs.shape)))
        return np.clip(np.swapaxes(d, 1, 2), 0.0, None)  # (n, S, k) -> (n, k, S)


class Lists(Solver):
    """Any other MDP: iterations and sparse LU on its successor lists (``exact.sparse``)."""

    def optimal(self, gamma: float) -> tuple[np.ndarray, np.ndarray]:
        """(V*, Q*) within TIGHT: value iteration, or policy iteration with sparse LU where
        that needs more than DIRECT_SWEEPS sweeps (up to DIRECT_MAX_STATES states)."""
        lists = self.lists
        direct = (sparse_exact.sweep_cap(gamma, TIGHT) > DIRECT_SWEEPS
                  and lists.n_states <= DIRECT_MAX_STATES) or None
        return sparse_exact.optimal_values(lists, gamma, tol=TIGHT, direct=direct)

    def policy_q(self, pi: np.ndarray, gamma: float) -> tuple[np.ndarray, np.ndarray]:
        V = self.policy_values(pi, gamma)
        return V, sparse_exact.q_values(self.lists, V, gamma, self.kernel)

    def policy_values(self, pi: np.ndarray, gamma: float, V0: np.ndarray | None = None
                      ) -> np.ndarray:
        """V^pi within TIGHT (``V0`` warm-starts the sweeps, e.g. V*)."""
        return sparse_exact.policy_values(self.lists, pi, gamma, tol=TIGHT, V0=V0)

    def visitation(self, pi: np.ndarray, gamma: float, rho: object) -> np.ndarray:
        """d^pi_rho (1.5), (S,), within TIGHT."""
        return sparse_exact.visitation(self.lists, pi, gamma, as_distribution(self.mdp, rho),
                                       tol=TIGHT)

    def visitations(self, pis: np.ndarray, gamma: float, rhos: np.ndarray) -> np.ndarray:
        """As ``Dense.visitations``, one sparse LU per policy."""
        from scipy.sparse.linalg import splu

        S = self.lists.n_states
        rhs = np.ascontiguousarray((1 - gamma) * rhos.T)
        eye = sp.identity(S, format="csc")
        out = np.empty((pis.shape[0], rhos.shape[0], S))
        for i, pi in enumerate(pis):
            M = (eye - gamma * sparse_exact.policy_kernel(self.lists, pi).T).tocsc()
            out[i] = np.asarray(splu(M).solve(rhs)).T
        return np.clip(out, 0.0, None)


_SOLVERS: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()


def solver(mdp: FiniteMDP | SparseMDP) -> Dense | Lists:
    """The solver of ``mdp``, decided once (the only place that asks dense or lists)."""
    if mdp not in _SOLVERS:
        small = isinstance(mdp, FiniteMDP) and mdp.n_states <= DENSE_MAX_STATES
        _SOLVERS[mdp] = Dense(mdp) if small else Lists(mdp)
    return _SOLVERS[mdp]
