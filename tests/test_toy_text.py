"""Gymnasium toy_text import agrees with the Gymnasium environments themselves.

Two statistical checks with fixed seeds: (1) next-state frequencies of env.step from chosen
states against P (chi-squared, level 1e-4 per test), (2) Monte Carlo discounted returns of
the uniform policy against the exact V(start) (|z| < 4.5, i.e. about 1e-5 two-sided).
"""

import numpy as np
import pytest
from scipy import stats

from pgexplore.envs import cliffwalking, frozenlake, taxi
from pgexplore.exact import policy_value


def _env(name):
    from gymnasium.envs.toy_text.cliffwalking import CliffWalkingEnv
    from gymnasium.envs.toy_text.frozen_lake import FrozenLakeEnv
    from gymnasium.envs.toy_text.taxi import TaxiEnv

    return {"frozenlake": lambda: FrozenLakeEnv(map_name="4x4", is_slippery=True),
            "cliffwalking": CliffWalkingEnv, "taxi": TaxiEnv}[name]()


MDPS = {"frozenlake": lambda: frozenlake(map="4x4", slippery=True, gamma=0.9),
        "cliffwalking": lambda: cliffwalking(gamma=0.9), "taxi": lambda: taxi(gamma=0.9)}


def test_frozenlake_slippery_transitions_match_env_step():
    m = MDPS["frozenlake"]()
    env = _env("frozenlake")
    env.reset(seed=0)
    n = 3000
    for s, a in [(0, 1), (5 - 1, 2), (9, 3), (14, 2)]:
        counts = np.zeros(m.n_states)
        for _ in range(n):
            env.unwrapped.s = s
            s2, *_ = env.step(a)
            counts[s2] += 1
        support = m.P[s, a] > 0
        assert counts[~support].sum() == 0
        if support.sum() > 1:
            res = stats.chisquare(counts[support], n * m.P[s, a, support])
            assert res.pvalue > 1e-4


@pytest.mark.parametrize("name", ["frozenlake", "cliffwalking", "taxi"])
def test_uniform_policy_value_matches_gymnasium_rollouts(name):
    m = MDPS[name]()
    g = m.gamma
    env = _env(name)
    rng = np.random.default_rng(0)
    episodes, horizon = 600, 250  # g^250 < 1e-11
    returns = np.empty(episodes)
    env.reset(seed=123)
    for e in range(episodes):
        env.reset()
        total, disc = 0.0, 1.0
        for _ in range(horizon):
            _, reward, terminated, _, _ = env.step(int(rng.integers(m.n_actions)))
            total += disc * reward
            disc *= g
            if terminated:
                break
        returns[e] = (1 - g) * total
    exact = policy_value(m, np.full((m.n_states, m.n_actions), 1 / m.n_actions), g, "start")
    z = (returns.mean() - exact) / (returns.std(ddof=1) / np.sqrt(episodes))
    assert abs(z) < 4.5, (returns.mean(), exact)
