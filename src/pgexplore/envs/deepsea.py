"""DeepSea (Osband et al. 2019, bsuite): an N x N exploration chain with per-cell action flips."""

from __future__ import annotations

import numpy as np

from pgexplore.envs._checks import require_float, require_gamma, require_int
from pgexplore.mdp.builder import Transitions
from pgexplore.mdp.finite import FiniteMDP
from pgexplore.mdp.sparse import SparseMDP


def deepsea(
    size: int = 10,
    layout_seed: int = 0,
    deterministic: bool = True,
    move_cost: float = 0.01,
    gamma: float | None = None,
    reward_noise: float | None = None,
) -> FiniteMDP | SparseMDP:
    """bsuite's DeepSea of ``size`` N: N x N cells (row, column), start (0, 0), and a terminal.

    Each step goes one row down and one column left or right (clipped to the grid); the two
    actions mean left or right per cell through a mapping drawn from ``layout_seed``
    (bsuite's ``mapping_seed``: ``RandomState(seed).binomial(1, 0.5, [N, N])``, action 1 of
    the mapping is "right"). Moving right costs ``move_cost``/N; right in the last column pays
    +1. After N steps (row N) the episode ends in the terminal state, so the only optimal
    path is right N times (undiscounted return 1 - move_cost). ``deterministic=False`` is
    bsuite's ``deep_sea_stochastic``: right moves with probability 1 - 1/N, else the column
    stays, and both actions in the last row's two corner cells (columns 0 and N - 1) carry
    N(0, 1) reward noise (``FiniteMDP.reward_noise``; r stays the mean). ``reward_noise=SIGMA``
    replaces that noise by SIGMA on every pair (0: none). States are all N^2 cells, as in
    bsuite's observation; cells with
    column > row cannot be reached from the start. gamma defaults to N/(N + 1), the
    crossroads choice for a path of N steps. State index: row * N + column; N^2 is terminal.
    A grid whose dense kernel would exceed 256 MiB (N above 63) is built as successor lists, a
    ``SparseMDP`` (``mdp.builder``).
    """
    N = require_int("size", size, 2, 1000)
    layout_seed = require_int("layout_seed", layout_seed, 0)
    move_cost = require_float("move_cost", move_cost)
    g = N / (N + 1) if gamma is None else require_gamma("gamma", gamma)
    mapping = np.random.RandomState(layout_seed).binomial(1, 0.5, [N, N])
    S, end = N * N + 1, N * N
    row, col = np.divmod(np.arange(N * N), N)
    right = mapping.reshape(-1)

    def cell(c: np.ndarray) -> np.ndarray:
        return np.where(row + 1 == N, end, (row + 1) * N + np.clip(c, 0, N - 1))

    p_right = 1.0 if deterministic else 1.0 - 1.0 / N
    ahead, below, behind = cell(col + 1), cell(col), cell(col - 1)
    names = [f"r{i // N}c{i % N}" for i in range(N * N)] + ["end"]
    kernel = Transitions(S, 2)
    kernel.add(row * N + col, right, ahead, p_right)
    kernel.add(row * N + col, right, below, 1.0 - p_right)
    kernel.add(row * N + col, 1 - right, behind)
    kernel.add(end, [0, 1], end)
    r = np.zeros((S, 2))
    r[row * N + col, right] = -move_cost / N + (col == N - 1)
    start = np.eye(1, S)[0]
    good = mapping.astype(int)
    if reward_noise is not None:
        noise = require_float("reward_noise", reward_noise, 0.0)
    elif deterministic:
        noise = None
    else:  # bsuite: N(0, 1) added in the last row's corner cells, whatever the action
        noise = np.zeros((S, 2))
        noise[[(N - 1) * N, N * N - 1]] = 1.0
    return kernel.build(r, start, g, "deepsea", terminal=[end], state_names=names,
                        action_names=["a0", "a1"], reward_noise=noise,
                        meta={"good_actions": good.reshape(-1).tolist(), "size": N})
