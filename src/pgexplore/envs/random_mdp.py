"""Random finite MDPs with a known seed, for tests and benchmarks."""

from __future__ import annotations

import numpy as np

from pgexplore.envs._checks import require_gamma, require_int
from pgexplore.mdp.finite import FiniteMDP, check_dense_size


def random_mdp(
    n_states: int = 10,
    n_actions: int = 3,
    branching: int | None = None,
    seed: int = 0,
    gamma: float = 0.9,
) -> FiniteMDP:
    """P(.|s, a) ~ Dirichlet(1) over all states, or over ``branching`` random successors.

    Rewards r(s, a) ~ Uniform[0, 1]; start distribution uniform. Deterministic given ``seed``.
    """
    n_states = require_int("n_states", n_states, 1)
    n_actions = require_int("n_actions", n_actions, 1)
    seed = require_int("seed", seed, 0)
    check_dense_size(n_states, n_actions)
    rng = np.random.default_rng(seed)
    if branching is None:
        P = rng.dirichlet(np.ones(n_states), size=(n_states, n_actions))
    else:
        k = require_int("branching", branching, 1, n_states)
        P = np.zeros((n_states, n_actions, n_states))
        for s in range(n_states):
            for a in range(n_actions):
                succ = rng.choice(n_states, size=k, replace=False)
                P[s, a, succ] = rng.dirichlet(np.ones(k))
    r = rng.uniform(size=(n_states, n_actions))
    return FiniteMDP(P, r, start=np.full(n_states, 1.0 / n_states),
                     gamma=require_gamma("gamma", gamma), name="random")
