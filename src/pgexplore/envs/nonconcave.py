"""The 5-state MDP of Theorem 3.1 / Figure 3.1 whose value is not concave in theta."""

from __future__ import annotations

import numpy as np

from pgexplore.envs._checks import require_float, require_gamma
from pgexplore.mdp.finite import FiniteMDP


def nonconcave(reward: float = 1.0, gamma: float = 0.9) -> FiniteMDP:
    """Theorem 3.1's counterexample (the construction of Agarwal et al., 2021, Lemma 3.1).

    States s1..s5, actions a1 ("up") and a2 ("right"), deterministic. In s1, a1 goes to the
    terminal s3 and a2 to s2; in s2, a1 goes to the terminal s4 earning ``reward`` = r and a2
    to the terminal s5. So V(s1) = pi(a2|s1) pi(a1|s2) gamma r in the unnormalized convention
    used by the proof, and (1 - gamma) times that here (1.11). Start: s1.
    """
    reward = require_float("reward", reward)
    S1, S2, S3, S4, S5 = range(5)
    UP, RIGHT = 0, 1
    P = np.zeros((5, 2, 5))
    r = np.zeros((5, 2))
    P[S1, UP, S3] = P[S1, RIGHT, S2] = 1.0
    P[S2, UP, S4] = P[S2, RIGHT, S5] = 1.0
    r[S2, UP] = reward
    for s in (S3, S4, S5):
        P[s, :, s] = 1.0
    return FiniteMDP(P, r, start=[1, 0, 0, 0, 0], gamma=require_gamma("gamma", gamma),
                     terminal=[S3, S4, S5], state_names=["s1", "s2", "s3", "s4", "s5"],
                     action_names=["a1", "a2"], name="nonconcave")
