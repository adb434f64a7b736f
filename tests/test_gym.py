"""Gymnasium both ways: env checker, determinism, flags, rendering; envs as sampling models."""

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import pgexplore.gym
from pgexplore.envs import crossroads
from pgexplore.exact import policy_value
from pgexplore.gym import FiniteMDPEnv
from pgexplore.gym.host import BoxDiscretizer, train_gym


@pytest.mark.parametrize("name", pgexplore.gym.REGISTERED)
def test_registered_envs_pass_the_env_checker(name):
    env = gym.make(f"pgexplore/{name}-v0", render_mode="rgb_array")
    check_env(env.unwrapped)
    frame = env.reset(seed=0) and env.render()
    assert frame.dtype == np.uint8 and frame.ndim == 3


def test_reset_seed_is_deterministic_and_flags_are_apart():
    env = gym.make("pgexplore/crossroads-v0", depth=2)  # TimeLimit of 200 steps
    traces = []
    for _ in range(2):
        obs, _ = env.reset(seed=42)
        trace = [obs]
        for _ in range(30):
            obs, _, terminated, truncated, _ = env.step(int(env.action_space.sample() * 0))
            trace.append(obs)
            if terminated or truncated:
                break
        traces.append(trace)
    assert traces[0] == traces[1]
    # Always a0 on depth 2: goal after 3 steps, terminated and not truncated.
    env.reset(seed=0)
    flags = [env.step(0)[2:4] for _ in range(3)]
    assert flags[-1] == (True, False) and flags[0] == (False, False)
    short = gym.make("pgexplore/crossroads-v0", depth=5, max_episode_steps=2)
    short.reset(seed=0)
    short.step(1)
    assert short.step(1)[2:4] == (False, True)


def test_env_returns_match_the_exact_value():
    # Monte Carlo of the uniform policy through the Gymnasium API agrees with (1.11), |z| < 4.5.
    m = crossroads(depth=2)
    env = FiniteMDPEnv(m)
    g = m.gamma
    rng = np.random.default_rng(0)
    rets = []
    env.reset(seed=3)
    for _ in range(3000):
        env.reset()
        total, disc = 0.0, 1.0
        for _ in range(200):
            _, r, term, _, _ = env.step(int(rng.integers(4)))
            total += disc * r
            disc *= g
            if term:
                break
        rets.append((1 - g) * total)
    exact = policy_value(m, np.full((4, 4), 0.25))
    z = (np.mean(rets) - exact) / (np.std(rets) / np.sqrt(len(rets)))
    assert abs(z) < 4.5


def test_render_text_and_bad_actions():
    env = FiniteMDPEnv(crossroads(depth=2), render_mode="ansi")
    env.reset(seed=0)
    env.step(0)
    assert env.render() == "state 1 (s1) after a0\n"
    with pytest.raises(ValueError, match="action 7"):
        env.step(7)


def test_gymnasium_envs_as_sampling_models_learn():
    res = train_gym(gym.make("FrozenLake-v1", is_slippery=False), 800, horizon=100, gamma=0.95,
                    step_size=20.0, seed=0)
    assert res.returns[-100:].mean() > res.returns[:100].mean() + 0.2
    d = BoxDiscretizer((-2.4, -3, -0.21, -3), (2.4, 3, 0.21, 3), (3, 3, 6, 6))
    res = train_gym(gym.make("CartPole-v1"), 60, horizon=500, step_size=2.0, discretizer=d)
    assert res.lengths.shape == (60,) and res.steps_per_second > 0
    with pytest.raises(ValueError, match="not Discrete: pass a BoxDiscretizer"):
        train_gym(gym.make("CartPole-v1"), 1)


@pytest.mark.parametrize(("env_id", "spec"), [("FrozenLake-v1", "frozenlake"),
                                              ("FrozenLake8x8-v1", "frozenlake:map=8x8"),
                                              ("CliffWalking-v1", "cliffwalking"),
                                              ("Taxi-v3", "taxi"),
                                              ("frozenlake-v1:slippery=false", "frozenlake:slippery=false")])
def test_a_gymnasium_toy_text_id_is_a_spec(env_id, spec):
    from pgexplore.mdp.io import load_mdp

    a, b = load_mdp(env_id), load_mdp(spec)
    np.testing.assert_array_equal(a.P, b.P)
    np.testing.assert_array_equal(a.r, b.r)
    np.testing.assert_array_equal(a.start, b.start)


def test_the_readme_names_every_registered_gymnasium_id():
    from pathlib import Path

    from pgexplore.gym.finite_env import REGISTERED

    readme = (Path(__file__).parents[1] / "README.md").read_text()
    line = next(x for x in readme.splitlines() if "pgexplore/NAME-v0" in x)
    assert all(name in line for name in REGISTERED), line
