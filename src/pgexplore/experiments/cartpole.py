"""Algorithm 1 (REINFORCE with a running baseline) on the discretized CartPole (section 6.5)."""

from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from pgexplore.envs.cartpole import DEFAULT_PARAMS, CartPoleParams, Discretizer, reset, step
from pgexplore.estimators.estimators import (
    CriticState,
    EstimatorParams,
    EstimatorSpec,
    estimate,
    init_critic,
)
from pgexplore.policies import policy_cdf, sample_from_cdf, softmax_policy
from pgexplore.sampling.rollout import Trajectory

DEFAULT_DISCRETIZER = Discretizer()


class CartPoleRun(NamedTuple):
    theta: jax.Array
    critic: CriticState
    v_range: jax.Array


def _episode(key, run: CartPoleRun, disc: Discretizer, params: CartPoleParams, gamma, alpha):
    H = params.max_steps
    k0, k_act = jax.random.split(key)
    cdf = policy_cdf(softmax_policy(run.theta))
    us = jax.random.uniform(k_act, (H,))

    def body(c, u):
        obs, done = c
        s = disc.index(obs, run.v_range, params)
        a = sample_from_cdf(cdf[s], u)
        new, term = step(obs, a, params)
        valid = ~done
        return (jnp.where(done, obs, new), done | term), (s, a, valid, jnp.abs(obs[jnp.array([1, 3])]))

    (last_obs, done), (states, actions, valid, speeds) = jax.lax.scan(body, (reset(k0), False), us)
    last = disc.index(last_obs, run.v_range, params)
    traj = Trajectory(states, actions, valid.astype(jnp.float32), valid, last,
                      valid.sum().astype(jnp.int32), done, ~done)
    spec = EstimatorSpec("reinforce-baseline", baseline="running", regularizer="none")
    terminal = jnp.zeros(disc.n_states, bool)
    grad, critic = estimate(traj, run.theta, run.critic, terminal, jnp.float32(gamma), H, spec,
                            EstimatorParams())
    seen = jnp.max(jnp.where(valid[:, None], speeds, 0.0), axis=0)
    new = CartPoleRun(run.theta + alpha * grad, critic, jnp.maximum(run.v_range, seen))
    return new, traj.length


def train(seed: int, runs: int, episodes: int, gamma: float = 0.99, alpha: float = 50.0,
          disc: Discretizer = DEFAULT_DISCRETIZER, params: CartPoleParams = DEFAULT_PARAMS):
    """R runs of ``episodes`` episodes; returns (balanced timesteps (R, K), final runs)."""
    init = CartPoleRun(jnp.zeros((disc.n_states, 2)), init_critic(disc.n_states),
                       jnp.array([0.5, 0.5]))

    def one(run_key):
        def body(run, n):
            return _episode(jax.random.fold_in(run_key, n), run, disc, params, gamma, alpha)
        return jax.lax.scan(body, init, jnp.arange(episodes))

    keys = jax.vmap(lambda i: jax.random.fold_in(jax.random.key(seed), i))(jnp.arange(runs))
    final, lengths = jax.jit(jax.vmap(one))(keys)
    return np.asarray(lengths), final


def rollout_states(run: CartPoleRun, seed: int, disc: Discretizer = DEFAULT_DISCRETIZER,
                   params: CartPoleParams = DEFAULT_PARAMS) -> np.ndarray:
    """Continuous states of one episode of the learned (greedy) policy, for rendering."""
    key = jax.random.key(seed)
    obs = reset(key)
    greedy = np.asarray(run.theta).argmax(axis=1)
    out = [np.asarray(obs)]
    for _ in range(params.max_steps):
        s = int(disc.index(obs, run.v_range, params))
        obs, done = step(obs, jnp.int32(greedy[s]), params)
        out.append(np.asarray(obs))
        if bool(done):
            break
    return np.array(out)
