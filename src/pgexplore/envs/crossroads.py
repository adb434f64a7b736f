"""Consecutive crossroads traps, Example 3.6 / Figure 3.2 (chapter 6, section 6.2)."""

from __future__ import annotations

import numpy as np

from pgexplore.envs._checks import require_gamma, require_int
from pgexplore.mdp.builder import Transitions
from pgexplore.mdp.finite import FiniteMDP
from pgexplore.mdp.sparse import SparseMDP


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
    about 2,900 with 4 actions) is built as successor lists, a ``SparseMDP`` (``mdp.builder``).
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
    levels, actions = np.meshgrid(np.arange(depth + 1), np.arange(n_actions), indexing="ij")
    forward = actions == good[:, None]
    states, action_names = [f"s{i}" for i in range(S)], [f"a{a}" for a in range(n_actions)]
    kernel = Transitions(S, n_actions)
    kernel.add(levels, actions, np.where(forward, levels + 1, 0))
    kernel.add(S - 1, np.arange(n_actions), S - 1)
    r = np.zeros((S, n_actions))
    r[depth, good[depth]] = 1.0
    return kernel.build(r, np.eye(1, S)[0], g, "crossroads", terminal=[S - 1],
                        state_names=states, action_names=action_names,
                        meta={"good_actions": good.tolist()})
