"""Random finite MDPs with a known seed, for tests and benchmarks."""

from __future__ import annotations

import numpy as np

from pgexplore.envs._checks import require_gamma, require_int
from pgexplore.mdp.builder import Transitions
from pgexplore.mdp.checks import check_dense_size
from pgexplore.mdp.finite import FiniteMDP
from pgexplore.mdp.sparse import SparseMDP, sparse_mdp


def random_mdp(
    n_states: int = 10,
    n_actions: int = 3,
    branching: int | None = None,
    seed: int = 0,
    gamma: float = 0.9,
) -> FiniteMDP | SparseMDP:
    """P(.|s, a) ~ Dirichlet(1) over all states, or over ``branching`` random successors.

    Rewards r(s, a) ~ Uniform[0, 1]; start distribution uniform. Deterministic given ``seed``.
    With ``branching``, an MDP whose dense kernel would exceed 256 MiB is built as successor
    lists, a ``SparseMDP`` (``mdp.builder``); without, the kernel is dense by nature.
    """
    n_states = require_int("n_states", n_states, 1)
    n_actions = require_int("n_actions", n_actions, 1)
    seed = require_int("seed", seed, 0)
    gamma = require_gamma("gamma", gamma)
    start = np.full(n_states, 1.0 / n_states)
    if branching is not None:
        succ, prob, r = random_successors(n_states, n_actions, branching, seed)
        kernel = Transitions(n_states, n_actions)
        kernel.add(np.arange(n_states)[:, None, None], np.arange(n_actions)[None, :, None],
                   succ, prob)
        return kernel.build(r, start, gamma, "random")
    check_dense_size(n_states, n_actions)
    rng = np.random.default_rng(seed)
    P = rng.dirichlet(np.ones(n_states), size=(n_states, n_actions))
    r = rng.uniform(size=(n_states, n_actions))
    return FiniteMDP(P, r, start=start, gamma=gamma, name="random")


def random_successors(
    n_states: int, n_actions: int, branching: int, seed: int = 0
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The sparse random MDP of ``random_mdp(..., branching=k)`` without a dense kernel.

    Returns succ (S, A, k) distinct successors in increasing order, prob (S, A, k) ~
    Dirichlet(1), and r (S, A) ~ Uniform[0, 1]. Memory is O(S A k), so S = 10,000 states with
    10 actions take a few MB (``pgexplore.sampling.sparse_env_tables`` samples from them).
    """
    n_states = require_int("n_states", n_states, 1)
    n_actions = require_int("n_actions", n_actions, 1)
    k = require_int("branching", branching, 1, n_states)
    rng = np.random.default_rng(require_int("seed", seed, 0))
    succ = np.sort(rng.integers(0, n_states, size=(n_states, n_actions, k)), axis=-1)
    # Redraw the (s, a) rows with a repeated successor until all are distinct.
    while (dup := (np.diff(succ, axis=-1) == 0).any(axis=-1)).any():
        redraw = rng.integers(0, n_states, size=(int(dup.sum()), k))
        succ[dup] = np.sort(redraw, axis=-1)
    prob = rng.dirichlet(np.ones(k), size=(n_states, n_actions))
    r = rng.uniform(size=(n_states, n_actions))
    return succ.astype(np.int32), prob, r


def random_sparse(
    n_states: int = 2000,
    n_actions: int = 4,
    successors: int = 5,
    seed: int = 0,
    gamma: float = 0.9,
) -> SparseMDP:
    """A random MDP stored as successor lists: each (s, a) has ``successors`` distinct random
    successors with Dirichlet(1) probabilities, r(s, a) ~ Uniform[0, 1] (``random_successors``);
    start: state 0 (an s0-reset model). Up to 10 million states (100,000 x 4 x 5 take 25 MB; a
    dense kernel would take 320 GB)."""
    n_states = require_int("n_states", n_states, 1, 10_000_000)
    succ, prob, r = random_successors(n_states, n_actions, successors, seed)
    return sparse_mdp(succ, prob, r, np.eye(1, n_states)[0], (), require_gamma("gamma", gamma),
                      "random-sparse")
