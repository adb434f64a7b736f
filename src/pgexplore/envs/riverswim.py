"""RiverSwim (Strehl and Littman 2008, Figure 3): a chain against a current."""

from __future__ import annotations

import numpy as np

from pgexplore.envs._checks import require_float, require_gamma, require_int
from pgexplore.errors import InvalidArgumentError
from pgexplore.mdp.builder import Transitions
from pgexplore.mdp.finite import FiniteMDP
from pgexplore.mdp.sparse import SparseMDP


def riverswim(
    n_states: int = 6,
    p_up: float = 0.3,
    p_down: float = 0.1,
    small_reward: float = 5.0,
    large_reward: float = 10_000.0,
    gamma: float = 0.95,
    start: str = "source",
) -> FiniteMDP | SparseMDP:
    """RiverSwim with ``n_states`` states s_0 (river bank) ... s_{n-1} (upstream), actions
    0 = left (with the current) and 1 = right (against it), no terminal state.

    The source's numbers (Strehl and Littman 2008, J. Comput. Syst. Sci. 74, Figure 3, as
    their arcs (probability, reward) read):

    - left: s -> max(s - 1, 0) with probability 1; left in s_0 pays ``small_reward`` (5);
    - right in s_0: s_1 with ``p_up`` (0.3), stay 1 - p_up (0.7);
    - right in s_1 .. s_{n-2}: up with p_up (0.3), stay 1 - p_up - p_down (0.6), down with
      ``p_down`` (0.1);
    - right in s_{n-1}: stay with p_up (0.3), paid ``large_reward`` (10,000), else down (0.7).

    Rewards here are expected rewards r(s, a): right in s_{n-1} pays p_up * large_reward
    (3,000). ``start = "source"`` starts in s_1 or s_2 with probability 1/2 each (the source);
    ``"bank"`` in s_0 (the PSRL literature's variant). gamma 0.95 is the source's. The
    numbers of Osband, Russo and Van Roy (2013) are p_up 0.35, p_down 0.05, rewards 5/1000 or
    normalized 0.005/1: pass them as parameters.
    """
    n = require_int("n_states", n_states, 3, 100_000)
    p_up = require_float("p_up", p_up, 0.0, 1.0)
    p_down = require_float("p_down", p_down, 0.0, 1.0 - p_up)
    small_reward = require_float("small_reward", small_reward)
    large_reward = require_float("large_reward", large_reward)
    g = require_gamma("gamma", gamma)
    kernel = Transitions(n, 2)
    s = np.arange(n)
    kernel.add(s, 0, np.maximum(s - 1, 0))
    kernel.add(0, 1, 1, p_up)
    kernel.add(0, 1, 0, 1.0 - p_up)
    middle = s[1:-1]
    kernel.add(middle, 1, middle + 1, p_up)
    kernel.add(middle, 1, middle, 1.0 - p_up - p_down)
    kernel.add(middle, 1, middle - 1, p_down)
    kernel.add(n - 1, 1, n - 1, p_up)
    kernel.add(n - 1, 1, n - 2, 1.0 - p_up)
    r = np.zeros((n, 2))
    r[0, 0] = small_reward
    r[n - 1, 1] += p_up * large_reward
    mu = np.zeros(n)
    if start == "source":
        mu[[1, 2]] = 0.5
    elif start == "bank":
        mu[0] = 1.0
    else:
        raise InvalidArgumentError(f"parameter start = {start!r}: expected 'source' or 'bank'")
    return kernel.build(r, mu, g, "riverswim", state_names=[f"s{i}" for i in range(n)],
                        action_names=["left", "right"], meta={"good_actions": [1] * n})
