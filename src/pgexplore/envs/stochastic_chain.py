"""The stochastic chain of Osband and Van Roy (2017, "Why is posterior sampling better than
optimism for reinforcement learning?"; TabulaRL's ``make_stochasticChain``)."""

from __future__ import annotations

import numpy as np

from pgexplore.envs._checks import require_float, require_gamma, require_int
from pgexplore.mdp.builder import Transitions
from pgexplore.mdp.finite import FiniteMDP
from pgexplore.mdp.sparse import SparseMDP


def stochastic_chain(
    n_states: int = 10,
    p_noise: float | None = None,
    gamma: float | None = None,
    reward_noise: float | None = None,
) -> FiniteMDP | SparseMDP:
    """TabulaRL's stochastic chain of ``n_states`` N states s_0 .. s_{N-1}, start s_0, actions
    0 = left and 1 = right, no terminal state.

    - left: s -> max(s - 1, 0) with probability 1;
    - right: s -> min(s + 1, N - 1) with probability 1 - ``p_noise``, else max(s - 1, 0)
      (``p_noise`` defaults to the source's 1/N);
    - rewards (mean, standard deviation): r(s_0, left) ~ N(0, 1), r(s_{N-1}, right) ~ N(1, 1),
      0 elsewhere; ``reward_noise=SIGMA`` replaces both deviations by SIGMA on every pair.

    The source is episodic with horizon N; here the discount is ``gamma``, by default
    N/(N + 1) (the crossroads and DeepSea choice for a path of N steps: the effective horizon
    1/(1 - gamma) = N + 1), under which right everywhere is optimal. A policy that goes left
    earns 0 in expectation and sees only the noise at s_0.
    """
    N = require_int("n_states", n_states, 3, 100_000)
    p = 1.0 / N if p_noise is None else require_float("p_noise", p_noise, 0.0, 1.0)
    g = N / (N + 1) if gamma is None else require_gamma("gamma", gamma)
    s = np.arange(N)
    kernel = Transitions(N, 2)
    kernel.add(s, 0, np.maximum(s - 1, 0))
    kernel.add(s, 1, np.minimum(s + 1, N - 1), 1.0 - p)
    kernel.add(s, 1, np.maximum(s - 1, 0), p)
    r = np.zeros((N, 2))
    r[N - 1, 1] = 1.0
    if reward_noise is None:
        noise = np.zeros((N, 2))
        noise[0, 0] = noise[N - 1, 1] = 1.0
    else:
        noise = require_float("reward_noise", reward_noise, 0.0)
    start = np.zeros(N)
    start[0] = 1.0
    return kernel.build(r, start, g, "stochastic-chain", state_names=[f"s{i}" for i in range(N)],
                        action_names=["left", "right"], reward_noise=noise,
                        meta={"good_actions": [1] * N})
