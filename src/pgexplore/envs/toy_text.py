"""Exact import of Gymnasium's toy_text environments that expose ``env.unwrapped.P``.

Gymnasium lists, for each state and action, outcomes ``(p, s', reward, terminated)``. The
conversion keeps Gymnasium's state indices, sums probabilities of repeated outcomes, sets
r(s, a) = sum p * reward, makes every state reached by a terminated transition absorbing
(terminal, zero reward), and uses the environment's ``initial_state_distrib`` as start.
"""

from __future__ import annotations

import numpy as np

from pgexplore.envs._checks import require_gamma
from pgexplore.errors import InvalidArgumentError
from pgexplore.mdp.finite import FiniteMDP


def from_toy_text(env: object, gamma: float | None = None, name: str = "gymnasium") -> FiniteMDP:
    """Convert a toy_text environment (anything with ``.P``, Discrete spaces) to a FiniteMDP."""
    u = getattr(env, "unwrapped", env)
    table = getattr(u, "P", None)
    if not isinstance(table, dict):
        raise InvalidArgumentError(
            f"{type(u).__name__} has no transition table P: only toy_text-style environments "
            "(FrozenLake, CliffWalking, Taxi, ...) can be converted exactly"
        )
    S = int(u.observation_space.n)
    A = int(u.action_space.n)
    P = np.zeros((S, A, S))
    r = np.zeros((S, A))
    terminal = np.zeros(S, dtype=bool)
    for s in range(S):
        for a in range(A):
            outcomes = table[s][a]
            for p, s2, reward, terminated in outcomes:
                P[s, a, int(s2)] += float(p)
                r[s, a] += float(p) * float(reward)
                if terminated and p > 0:
                    terminal[int(s2)] = True
    start = np.asarray(getattr(u, "initial_state_distrib", None), dtype=np.float64)
    if start.shape != (S,):
        start = np.zeros(S)
        start[0] = 1.0
    return FiniteMDP(P, r, start=start, gamma=gamma, terminal=terminal, name=name)


def frozenlake(map: str = "4x4", slippery: bool = True, gamma: float = 0.99) -> FiniteMDP:
    """Gymnasium's FrozenLake (map ``4x4`` or ``8x8``), converted exactly; gamma 0.99."""
    from gymnasium.envs.toy_text.frozen_lake import FrozenLakeEnv

    if map not in ("4x4", "8x8"):
        raise InvalidArgumentError(f"parameter map = {map!r} must be '4x4' or '8x8'")
    env = FrozenLakeEnv(map_name=map, is_slippery=bool(slippery))
    mdp = from_toy_text(env, require_gamma("gamma", gamma), name="frozenlake")
    desc = env.desc.astype(str)
    names = [f"{desc.flat[i]}{i}" for i in range(mdp.n_states)]
    return mdp.replace(state_names=names, action_names=["left", "down", "right", "up"])


def cliffwalking(gamma: float = 0.99) -> FiniteMDP:
    """Gymnasium's CliffWalking (4 x 12, falling costs -100 and returns to start); gamma 0.99."""
    from gymnasium.envs.toy_text.cliffwalking import CliffWalkingEnv

    mdp = from_toy_text(CliffWalkingEnv(), require_gamma("gamma", gamma), name="cliffwalking")
    return mdp.replace(action_names=["up", "right", "down", "left"])


def taxi(gamma: float = 0.99) -> FiniteMDP:
    """Gymnasium's Taxi (500 states, 6 actions), converted exactly; gamma 0.99.

    A successful drop-off's next state becomes terminal; states whose passenger already sits at
    the destination are then reachable only through it, so the restriction is harmless.
    """
    from gymnasium.envs.toy_text.taxi import TaxiEnv

    mdp = from_toy_text(TaxiEnv(), require_gamma("gamma", gamma), name="taxi")
    return mdp.replace(action_names=["south", "north", "east", "west", "pickup", "dropoff"])
