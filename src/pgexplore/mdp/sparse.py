"""A finite MDP stored as successor lists, for MDPs whose dense S x A x S kernel is too large.

``SparseMDP`` holds, for each (s, a), its K successors and their probabilities: memory
O(S A K) instead of O(S^2 A), so 100,000 states with 4 actions and 5 successors take about
25 MB where the dense kernel would need 320 GB. The exact quantities a run needs (V*, the
values of its policies, visitations) come from ``pgexplore.exact.sparse``; the sampler reads
the same lists (``pgexplore.sampling.tables.sparse_env_tables``).
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np

from pgexplore.errors import InvalidArgumentError, InvalidMDPError
from pgexplore.mdp.checks import (
    check_distribution,
    check_gamma,
    check_magnitude,
    check_reward_noise,
    row_sum_tolerance,
)

# A transitions file is loaded as a SparseMDP when its dense kernel would take more than this.
SPARSE_FROM_BYTES = 256 * 2**20


@dataclass(frozen=True, eq=False)
class SparseMDP:
    """M = (S, A, P, r) as successor lists (thesis Def 1.2, 1.35).

    succ: (S, A, K) int32 successors of (s, a), increasing, padded by repeating the last one
    (with probability 0).  prob: (S, A, K) float64 their probabilities, each row summing to 1.
    r: (S, A) rewards.  start: (S,) start distribution.  terminal: (S,) bool; terminal states
    are made absorbing with zero reward, as in ``FiniteMDP``.  gamma: default discount or None.
    reward_noise: (S, A) Gaussian reward noise sigma(s, a) or None, as in ``FiniteMDP``.
    Build it with ``sparse_mdp(...)``, which validates and normalizes.
    """

    succ: np.ndarray
    prob: np.ndarray
    r: np.ndarray
    start: np.ndarray
    terminal: np.ndarray
    gamma: float | None = None
    name: str = "sparse"
    meta: dict = field(default_factory=dict)
    reward_noise: np.ndarray | None = None
    n_states: int = field(init=False)  # S and A, from succ's shape
    n_actions: int = field(init=False)

    def __post_init__(self) -> None:
        object.__setattr__(self, "n_states", int(self.succ.shape[0]))
        object.__setattr__(self, "n_actions", int(self.succ.shape[1]))

    def resolve_gamma(self, gamma: float | None) -> float:
        g = self.gamma if gamma is None else gamma
        if g is None:
            raise InvalidMDPError(f"MDP {self.name!r} has no default gamma: give one")
        return check_gamma(g)

    def replace(self, **changes: object) -> SparseMDP:
        if "reward_noise" in changes:
            changes["reward_noise"] = check_reward_noise(changes["reward_noise"], self.n_states,
                                                         self.n_actions, self.terminal)
        return replace(self, **changes)

    def state_index(self, state: int | str) -> int:
        """Index of a state given by index (successor lists carry no state names)."""
        if isinstance(state, str):
            raise InvalidArgumentError(f"MDP {self.name!r} has no state names: give a state index, "
                                       f"not {state!r}")
        if isinstance(state, (bool, np.bool_)) or not isinstance(state, (int, np.integer)):
            raise InvalidArgumentError(f"state must be an index, got {state!r}")
        if not 0 <= int(state) < self.n_states:
            raise InvalidArgumentError(f"state {state} is out of range [0, {self.n_states})")
        return int(state)


def sparse_mdp(succ: object, prob: object, r: object, start: object = None,
               terminal: object = (), gamma: float | None = None, name: str = "sparse",
               meta: dict | None = None, reward_noise: object = None) -> SparseMDP:
    """Validate successor lists into a ``SparseMDP``; errors name the offending (s, a)."""
    succ = np.asarray(succ)
    prob = np.asarray(prob, dtype=np.float64)
    if succ.ndim != 3 or not np.issubdtype(succ.dtype, np.integer):
        raise InvalidMDPError(f"succ must be an (S, A, K) integer array, got {succ.dtype} {succ.shape}")
    S, A, K = succ.shape
    if prob.shape != succ.shape:
        raise InvalidMDPError(f"prob has shape {prob.shape}, succ has {succ.shape}")
    r = np.asarray(r, dtype=np.float64)
    if r.shape != (S, A):
        raise InvalidMDPError(f"r has shape {r.shape}, expected {(S, A)}")
    if not (np.isfinite(prob).all() and np.isfinite(r).all()):
        raise InvalidMDPError("prob and r must be finite")
    check_magnitude(r, "r")
    if succ.min(initial=0) < 0 or succ.max(initial=0) >= S:
        s, a, _ = np.argwhere((succ < 0) | (succ >= S))[0]
        raise InvalidMDPError(f"succ[{s}, {a}] names a state outside 0..{S - 1}")
    if (prob < 0).any():
        s, a, _ = np.argwhere(prob < 0)[0]
        raise InvalidMDPError(f"prob[{s}, {a}] has a negative entry")
    sums = prob.sum(axis=-1)
    bad = np.abs(sums - 1.0) > row_sum_tolerance(K)
    if bad.any():
        s, a = np.argwhere(bad)[0]
        raise InvalidMDPError(f"prob[{s}, {a}] sums to {sums[s, a]:.12g}, expected 1")
    start = np.full(S, 1.0 / S) if start is None else check_distribution(start, S, "start")
    mask = np.zeros(S, bool)
    idx = np.asarray(terminal, dtype=np.int64).reshape(-1)
    if idx.size and (idx.min() < 0 or idx.max() >= S):
        raise InvalidMDPError(f"terminal state {int(idx[(idx < 0) | (idx >= S)][0])} is outside 0..{S - 1}")
    mask[idx] = True
    prob = prob / sums[..., None]
    # Terminal states absorb with zero reward (Remark after Definition 1.35).
    succ = np.where(mask[:, None, None], np.arange(S)[:, None, None], succ)
    prob = np.where(mask[:, None, None], np.eye(K)[0], prob)
    r = np.where(mask[:, None], 0.0, r)
    order = np.argsort(succ, axis=-1, kind="stable")
    succ = np.take_along_axis(succ, order, axis=-1).astype(np.int32)
    prob = np.take_along_axis(prob, order, axis=-1)
    g = None if gamma is None else check_gamma(gamma)
    noise = check_reward_noise(reward_noise, S, A, mask)
    for a in (succ, prob, r, start, mask):
        a.setflags(write=False)
    return SparseMDP(succ, prob, r, start, mask, g, name, dict(meta or {}), noise)


def sparse_from_dense(mdp) -> SparseMDP:
    """The successor lists of a ``FiniteMDP`` (the exact side's solvers at scale, tests)."""
    succ, prob = successor_lists(mdp.P)
    return sparse_mdp(succ, prob, mdp.r, mdp.start, np.flatnonzero(mdp.terminal), mdp.gamma,
                      mdp.name, reward_noise=mdp.reward_noise)


def successor_lists(P: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Dense (S, A, S) kernel -> (succ (S, A, K) int32, prob (S, A, K)) with K = max branching.

    Successors keep their increasing state order, so the inverse-CDF draw picks the same
    state as a draw from the dense row with the same uniform.
    """
    P = np.asarray(P, dtype=np.float64)
    nz = P > 0
    K = max(int(nz.sum(axis=-1).max()), 1)
    # Stable sort puts the positive entries first, in state order.
    order = np.argsort(~nz, axis=-1, kind="stable")[..., :K]
    prob = np.take_along_axis(P, order, axis=-1)
    count = nz.sum(axis=-1, keepdims=True)
    k = np.arange(K)
    last = np.take_along_axis(order, np.maximum(count - 1, 0), axis=-1)
    succ = np.where(k < count, order, last)
    return succ.astype(np.int32), np.where(k < count, prob, 0.0)
