"""Importance-weighted reuse of another policy's trajectories (the thesis' first further
improvement): unbiased without truncation, and the truncated bias within its bound."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from pgexplore.envs import random_mdp
from pgexplore.estimators.reuse import bias_bound, reuse_gradient, truncated_expectation
from pgexplore.exact.gradients import softmax, value_gradient_softmax
from pgexplore.policies import policy_cdf
from pgexplore.sampling.models import Counters, reset_model, sample_episode
from pgexplore.sampling.tables import env_tables


def _samples(mdp, theta, behaviour, mu, truncation, n, horizon, seed=0):
    env = env_tables(mdp)
    model = reset_model(mu)
    pi = jnp.asarray(softmax(theta), jnp.float32)
    b = jnp.asarray(behaviour, jnp.float32)
    cdf = policy_cdf(b)

    @jax.jit
    def batch(keys):
        def one(k):
            traj, _ = sample_episode(k, env, model, cdf, horizon, Counters.zero())
            rewards = env.r[traj.states, traj.actions]
            return reuse_gradient(traj, pi, b, rewards, env.gamma, jnp.float32(truncation))
        return jax.vmap(one)(keys)

    keys = jax.random.split(jax.random.key(seed), n)
    return np.concatenate([np.asarray(batch(keys[i:i + 5000]), np.float64)
                           for i in range(0, n, 5000)])


@pytest.fixture(scope="module")
def setting():
    mdp = random_mdp(n_states=4, n_actions=2, seed=3, gamma=0.7)
    rng = np.random.default_rng(1)
    theta = rng.normal(size=(4, 2))
    behaviour = rng.dirichlet(np.ones(2) * 2, size=4)
    mu = np.array([0.4, 0.3, 0.2, 0.1])
    horizon = int(np.ceil(np.log(1e-7) / np.log(mdp.gamma)))
    return mdp, theta, behaviour, mu, horizon


def _z(samples, target):
    mean = samples.mean(axis=0)
    se = samples.std(axis=0, ddof=1) / np.sqrt(samples.shape[0])
    return np.abs(mean - target) / np.maximum(se, 1e-12)


def test_untruncated_reuse_is_unbiased_for_the_targets_gradient(setting):
    """z-test as in gradcheck: 8 entries, 40,000 trajectories, |z| < 4 for each (a false
    alarm has probability below 8 x 6.3e-5 at a fixed seed)."""
    mdp, theta, behaviour, mu, horizon = setting
    exact = value_gradient_softmax(mdp, theta, mdp.gamma, mu)
    np.testing.assert_allclose(truncated_expectation(mdp.P, mdp.r, mdp.gamma, softmax(theta),
                                                     behaviour, mu, np.inf), exact, atol=1e-12)
    samples = _samples(mdp, theta, behaviour, mu, np.inf, 40_000, horizon)
    assert _z(samples, exact).max() < 4


def test_truncated_reuse_has_the_stated_expectation_and_bias_bound(setting):
    mdp, theta, behaviour, mu, horizon = setting
    pi = softmax(theta)
    exact = value_gradient_softmax(mdp, theta, mdp.gamma, mu)
    for cbar in (1.0, 0.5):
        want = truncated_expectation(mdp.P, mdp.r, mdp.gamma, pi, behaviour, mu, cbar)
        samples = _samples(mdp, theta, behaviour, mu, cbar, 40_000, horizon, seed=2)
        assert _z(samples, want).max() < 4
        bias = np.abs(want - exact).max()
        assert 0 < bias <= bias_bound(pi, behaviour, cbar, mdp.gamma, np.abs(mdp.r).max())
