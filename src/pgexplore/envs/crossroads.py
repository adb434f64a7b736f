"""Consecutive crossroads traps, Example 3.6 / Figure 3.2 (chapter 6, section 6.2)."""

from __future__ import annotations

import numpy as np

from pgexplore.envs._checks import require_gamma, require_int
from pgexplore.mdp.finite import FiniteMDP
from pgexplore.mdp.sparse import SPARSE_FROM_BYTES, SparseMDP, sparse_mdp


def crossroads(
    depth: int = 10,
    n_actions: int = 4,
    good_action: int = 0,
    layout_seed: int | None = None,
    gamma: float | None = None,
) -> FiniteMDP | SparseMDP:
    """Chain s0, ..., s_H, s_{H+1} (H = ``depth``): H + 2 states, ``n_actions`` = 4 actions.

    In every s_i (i <= H) one action moves forward to s_{i+1}; the others go back to s0, as in
    the chain example of Agarwal et al. (2021, Prop. 3.7's construction) that Example 3.6
    comes from. The only reward is r(s_H, good) = 1, on reaching the terminal s_{H+1}. The good
    action is ``good_action`` at every level (a0, as chapter 6 uses), or, when ``layout_seed`` is
    given, drawn per level from that seed. gamma defaults to H/(H+1) (Proposition 3.7).
    Start: s0 (an s0-reset model). A chain whose dense kernel would exceed 256 MiB (depth above
    about 2,900 with 4 actions) is built as successor lists, a ``SparseMDP``.
    """
    depth = require_int("depth", depth, 1, 100_000)
    n_actions = require_int("n_actions", n_actions, 2, 1024)
    good_action = require_int("good_action", good_action, 0, n_actions - 1)
    g = depth / (depth + 1) if gamma is None else require_gamma("gamma", gamma)
    S = depth + 2
    if layout_seed is None:
        good = np.full(depth + 1, good_action)
    else:
        rng = np.random.default_rng(require_int("layout_seed", layout_seed, 0))
        good = rng.integers(0, n_actions, size=depth + 1)
    meta = {"good_actions": good.tolist()}
    if S * n_actions * S * 8 > SPARSE_FROM_BYTES:
        succ = np.zeros((S, n_actions, 1), np.int64)
        levels = np.arange(depth + 1)
        succ[levels, good, 0] = levels + 1
        succ[S - 1] = S - 1
        r = np.zeros((S, n_actions))
        r[depth, good[depth]] = 1.0
        start = np.eye(1, S)[0]
        return sparse_mdp(succ, np.ones((S, n_actions, 1)), r, start, [S - 1], g, "crossroads", meta)
    P = np.zeros((S, n_actions, S))
    r = np.zeros((S, n_actions))
    for i in range(depth + 1):
        P[i, :, 0] = 1.0
        P[i, good[i], 0] = 0.0
        P[i, good[i], i + 1] = 1.0
    r[depth, good[depth]] = 1.0
    P[S - 1, :, S - 1] = 1.0
    start = np.zeros(S)
    start[0] = 1.0
    names = [f"s{i}" for i in range(S)]
    return FiniteMDP(P, r, start=start, gamma=g, terminal=[S - 1], state_names=names,
                     action_names=[f"a{a}" for a in range(n_actions)], name="crossroads",
                     meta=meta)
