"""Multipath, Example 3.10 / Figure 3.3 (chapter 6, section 6.3)."""

from __future__ import annotations

import numpy as np

from pgexplore.envs._checks import require_float, require_gamma, require_int
from pgexplore.errors import InvalidArgumentError
from pgexplore.mdp.builder import Transitions
from pgexplore.mdp.finite import FiniteMDP
from pgexplore.mdp.sparse import SparseMDP


def multipath(
    lengths: tuple[int, ...] = (1, 3, 5),
    rewards: tuple[float, ...] = (0.4, 0.7, 1.0),
    gamma: float = 0.9,
) -> FiniteMDP | SparseMDP:
    """Paths chosen by the first action in s0, each a deterministic chain ending in a reward.

    Path i has ``lengths[i]`` states; every action moves forward along it (the thesis draws no
    action nodes: only the first choice matters), and leaving its last state earns
    ``rewards[i]`` and enters the shared terminal state. There are as many actions as paths.
    With the defaults, path 0 pays 0.4 after one step (suboptimal, early reward) and path 2 pays
    1.0 after five (optimal, late reward): normalized values at gamma 0.9 are 0.036, 0.051 and
    0.059 from s0. Start: s0.
    """
    if len(lengths) != len(rewards):
        raise InvalidArgumentError(
            f"parameters lengths ({len(lengths)} paths) and rewards ({len(rewards)}) must match"
        )
    if len(lengths) < 2:
        raise InvalidArgumentError(f"parameter lengths must name at least 2 paths, got {lengths}")
    lengths = tuple(require_int(f"lengths[{i}]", n, 1, 100_000) for i, n in enumerate(lengths))
    rewards = tuple(require_float(f"rewards[{i}]", x) for i, x in enumerate(rewards))
    n_paths = len(lengths)
    S = 1 + sum(lengths) + 1
    end = S - 1
    kernel = Transitions(S, n_paths)
    r = np.zeros((S, n_paths))
    actions = np.arange(n_paths)
    names = ["s0"]
    first = 1
    for i, n in enumerate(lengths):
        kernel.add(0, i, first)
        path = first + np.arange(n)
        names.extend(f"p{i}_{j}" for j in range(n))
        kernel.add(path[:, None], actions, np.where(path == path[-1], end, path + 1)[:, None])
        r[path[-1], :] = rewards[i]
        first += n
    names.append("end")
    kernel.add(end, actions, end)
    return kernel.build(r, np.eye(1, S)[0], require_gamma("gamma", gamma), "multipath",
                        terminal=[end], state_names=names,
                        action_names=[f"path{i}" for i in range(n_paths)])
