"""Bidirectional diabolical combination lock, Example 3.15 / Figure 3.4 (section 6.4)."""

from __future__ import annotations

import numpy as np

from pgexplore.envs._checks import require_float, require_gamma, require_int
from pgexplore.errors import InvalidArgumentError
from pgexplore.mdp.builder import Transitions
from pgexplore.mdp.finite import FiniteMDP
from pgexplore.mdp.sparse import SparseMDP


def combination_lock(
    horizon: int = 5,
    rewards: tuple[float, ...] = (1.0, 0.5),
    n_actions: int = 4,
    trap: str = "start",
    layout_seed: int = 0,
    gamma: float | None = None,
) -> FiniteMDP | SparseMDP:
    """One lock per entry of ``rewards`` (two by default), each of ``horizon`` levels.

    In s0 action a enters lock a mod n_locks (the first action decides the lock, as in the
    bidirectional lock of Agarwal et al., 2020, PC-PG). At each level one action, drawn from
    ``layout_seed``, opens the next level; the others are traps: back to s0 (``trap=start``, as
    the thesis describes) or into an absorbing dead state (``trap=dead``, as in PC-PG).
    Opening the last level of lock i earns ``rewards[i]`` and ends in that lock's terminal goal.
    gamma defaults to (H+1)/(H+2), the crossroads choice for a path of H + 1 steps.
    """
    horizon = require_int("horizon", horizon, 1, 100_000)
    n_actions = require_int("n_actions", n_actions, 2, 1024)
    if len(rewards) < 2:
        raise InvalidArgumentError(f"parameter rewards must name at least 2 locks, got {rewards}")
    if len(rewards) > n_actions:
        raise InvalidArgumentError(
            f"parameter rewards names {len(rewards)} locks but s0 has only n_actions = {n_actions}"
        )
    rewards = tuple(require_float(f"rewards[{i}]", x) for i, x in enumerate(rewards))
    if trap not in ("start", "dead"):
        raise InvalidArgumentError(f"parameter trap = {trap!r} must be 'start' or 'dead'")
    layout_seed = require_int("layout_seed", layout_seed, 0)
    g = (horizon + 1) / (horizon + 2) if gamma is None else require_gamma("gamma", gamma)
    n_locks = len(rewards)
    good = np.random.default_rng(layout_seed).integers(0, n_actions, size=(n_locks, horizon))
    names = ["s0"]
    level = {}
    for i in range(n_locks):
        for h in range(horizon):
            level[i, h] = len(names)
            names.append(f"lock{i}_{h + 1}")
    goal = {}
    for i in range(n_locks):
        goal[i] = len(names)
        names.append(f"goal{i}")
    dead = None
    if trap == "dead":
        dead = len(names)
        names.append("dead")
    S = len(names)
    back = 0 if dead is None else dead
    kernel = Transitions(S, n_actions)
    r = np.zeros((S, n_actions))
    actions = np.arange(n_actions)
    kernel.add(0, actions, [level[a % n_locks, 0] for a in actions])
    for (i, h), s in level.items():
        a = good[i, h]
        nxt = level[i, h + 1] if h + 1 < horizon else goal[i]
        kernel.add(s, actions, np.where(actions == a, nxt, back))
        if h + 1 == horizon:
            r[s, a] = rewards[i]
    terminal = [*goal.values()] + ([] if dead is None else [dead])
    for s in terminal:
        kernel.add(s, actions, s)
    return kernel.build(r, np.eye(1, S)[0], g, "combination-lock", terminal=terminal,
                        state_names=names, action_names=[f"a{a}" for a in range(n_actions)],
                        meta={"good_actions": good.tolist()})
