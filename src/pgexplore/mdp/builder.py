"""One way for the built-in families to write their kernel: entries (s, a, s', p) gathered
once and stored dense or as successor lists by size.

A family adds its transitions to ``Transitions`` and calls ``build``: a ``FiniteMDP`` while
the dense S x A x S float64 kernel fits in ``sparse.SPARSE_FROM_BYTES`` (256 MiB), else a
``SparseMDP`` from the same entries (no dense array is made). Repeated (s, a, s') entries are
summed in the order they were added, in both forms, so the two builds of one spec are the
same MDP (tests/test_sparse.py compares their V* where both fit).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from pgexplore.mdp import sparse
from pgexplore.mdp.finite import FiniteMDP
from pgexplore.mdp.sparse import SparseMDP, sparse_mdp


class Transitions:
    """The entries P(s'|s, a) += p of an MDP with ``n_states`` S and ``n_actions`` A."""

    def __init__(self, n_states: int, n_actions: int) -> None:
        self.n_states, self.n_actions = n_states, n_actions
        self._parts: list[tuple[np.ndarray, ...]] = []

    def add(self, s: object, a: object, s2: object, p: object = 1.0) -> None:
        """P(s2|s, a) += p; each argument a number or an array, broadcast together."""
        self._parts.append(tuple(np.ravel(x) for x in np.broadcast_arrays(s, a, s2, p)))

    def _entries(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(row s A + a, successor, probability), every entry in the order added."""
        s, a, s2, p = (np.concatenate([part[i] for part in self._parts]) for i in range(4))
        keep = p != 0  # an entry of probability 0 is no successor
        s, a, s2, p = s[keep], a[keep], s2[keep], p[keep]
        return s.astype(np.int64) * self.n_actions + a.astype(np.int64), s2.astype(np.int64), \
            p.astype(np.float64)

    def dense(self) -> np.ndarray:
        """The (S, A, S) kernel."""
        row, s2, p = self._entries()
        P = np.zeros((self.n_states * self.n_actions, self.n_states))
        np.add.at(P, (row, s2), p)
        return P.reshape(self.n_states, self.n_actions, self.n_states)

    def lists(self) -> tuple[np.ndarray, np.ndarray]:
        """(succ, prob), each (S, A, K): the distinct successors of each (s, a) in increasing
        order, padded with the last one at probability 0 (``SparseMDP``'s layout)."""
        row, s2, p = self._entries()
        order = np.lexsort((s2, row))  # stable: equal (row, s2) keep the order added
        row, s2, p = row[order], s2[order], p[order]
        first = np.ones(row.size, bool)
        first[1:] = (row[1:] != row[:-1]) | (s2[1:] != s2[:-1])
        start = np.flatnonzero(first)
        row, s2, p = row[start], s2[start], np.add.reduceat(p, start) if p.size else p
        n = self.n_states * self.n_actions
        count = np.bincount(row, minlength=n)
        K = max(int(count.max(initial=0)), 1)
        slot = np.arange(row.size) - np.repeat(np.cumsum(count) - count, count)
        succ = np.zeros((n, K), np.int64)
        prob = np.zeros((n, K))
        succ[row, slot] = s2
        prob[row, slot] = p
        last = succ[np.arange(n), np.maximum(count - 1, 0)]
        succ = np.where(np.arange(K) < count[:, None], succ, last[:, None])
        shape = (self.n_states, self.n_actions, K)
        return succ.reshape(shape), prob.reshape(shape)

    def build(self, r: np.ndarray, start: np.ndarray, gamma: float | None, name: str,
              terminal: Sequence[int] = (), meta: dict | None = None,
              state_names: Sequence[str] | None = None,
              action_names: Sequence[str] | None = None,
              reward_noise: object = None) -> FiniteMDP | SparseMDP:
        """A ``FiniteMDP`` if its dense kernel fits in ``sparse.SPARSE_FROM_BYTES``, else a
        ``SparseMDP`` (which keeps no state or action names)."""
        S, A = self.n_states, self.n_actions
        if S * A * S * 8 <= sparse.SPARSE_FROM_BYTES:
            names = None if state_names is None else list(state_names)
            return FiniteMDP(self.dense(), r, start=start, gamma=gamma, terminal=terminal,
                             state_names=names, action_names=action_names, name=name,
                             meta=meta or {}, reward_noise=reward_noise)
        succ, prob = self.lists()
        return sparse_mdp(succ, prob, r, start, list(terminal), gamma, name, meta,
                          reward_noise=reward_noise)
