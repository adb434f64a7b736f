"""The 5 x 5 gridworld of Example 1.17 (Sutton & Barto, Example 3.5)."""

from __future__ import annotations

import numpy as np

from pgexplore.envs._checks import require_float, require_gamma
from pgexplore.mdp.finite import FiniteMDP

ACTIONS = ("north", "south", "east", "west")
_MOVES = ((-1, 0), (1, 0), (0, 1), (0, -1))


def gridworld(
    reward_a: float = 10.0, reward_b: float = 5.0, off_grid: float = -1.0, gamma: float = 0.9
) -> FiniteMDP:
    """Gridworld of Example 1.17: 25 cells named ``r{row}c{col}``, actions north/south/east/west.

    Moves are deterministic; a move off the grid stays put with reward ``off_grid`` (-1). From
    A = r0c1 every action gives ``reward_a`` (+10) and jumps to A' = r4c1; from B = r0c3 every
    action gives ``reward_b`` (+5) and jumps to B' = r2c3 (the layout of Sutton & Barto,
    Figure 3.2). Continuing task: no terminal state, uniform start, gamma 0.9.
    """
    reward_a = require_float("reward_a", reward_a)
    reward_b = require_float("reward_b", reward_b)
    off_grid = require_float("off_grid", off_grid)
    n = 5
    S = n * n
    P = np.zeros((S, 4, S))
    r = np.zeros((S, 4))
    specials = {(0, 1): ((4, 1), reward_a), (0, 3): ((2, 3), reward_b)}
    for row in range(n):
        for col in range(n):
            s = row * n + col
            for a, (dr, dc) in enumerate(_MOVES):
                if (row, col) in specials:
                    (tr, tc), rew = specials[(row, col)]
                elif 0 <= row + dr < n and 0 <= col + dc < n:
                    (tr, tc), rew = (row + dr, col + dc), 0.0
                else:
                    (tr, tc), rew = (row, col), off_grid
                P[s, a, tr * n + tc] = 1.0
                r[s, a] = rew
    names = [f"r{row}c{col}" for row in range(n) for col in range(n)]
    return FiniteMDP(P, r, start=np.full(S, 1.0 / S), gamma=require_gamma("gamma", gamma),
                     state_names=names, action_names=ACTIONS, name="gridworld")
