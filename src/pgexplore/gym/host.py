"""Any Gymnasium environment with Discrete actions as a sampling model (the slow path).

A host-side Python loop steps the environment (one ``reset`` = one call to the sampling
model); observations become tabular states through a discretizer; gradients come from the
same JAX estimators as the fast engine (section 4.3), one jitted call per episode. Use it
for environments pgexplore cannot turn into arrays; for finite MDPs and CartPole the JAX
engine is one to three orders of magnitude faster (see docs/gymnasium.md for measured speed).
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import jax
import jax.numpy as jnp
import numpy as np
from gymnasium import spaces

from pgexplore.errors import InvalidArgumentError
from pgexplore.estimators.estimators import EstimatorParams, EstimatorSpec, estimate, init_critic
from pgexplore.sampling.rollout import Trajectory


@dataclass(frozen=True)
class BoxDiscretizer:
    """Uniform bins per dimension of a Box observation, clipped to [low, high]."""

    low: tuple[float, ...]
    high: tuple[float, ...]
    bins: tuple[int, ...]

    def __post_init__(self) -> None:
        if not (len(self.low) == len(self.high) == len(self.bins)):
            raise InvalidArgumentError("low, high and bins must have one entry per dimension")
        for i, (lo, hi, b) in enumerate(zip(self.low, self.high, self.bins, strict=True)):
            if not (np.isfinite(lo) and np.isfinite(hi) and hi > lo):
                raise InvalidArgumentError(f"dimension {i}: need finite low < high, got {lo}, {hi}")
            if b < 1:
                raise InvalidArgumentError(f"dimension {i}: bins = {b} must be >= 1")

    @property
    def n_states(self) -> int:
        return int(np.prod(self.bins))

    def __call__(self, obs: np.ndarray) -> int:
        lo, hi, b = np.asarray(self.low), np.asarray(self.high), np.asarray(self.bins)
        idx = np.clip(np.floor((np.asarray(obs) - lo) / (hi - lo) * b).astype(int), 0, b - 1)
        return int(np.ravel_multi_index(tuple(idx), tuple(self.bins)))


def _states_of(env, discretizer):
    space = env.observation_space
    if isinstance(space, spaces.Discrete):
        return int(space.n), (lambda o: int(o))
    if discretizer is None:
        raise InvalidArgumentError(
            f"observation space {space} is not Discrete: pass a BoxDiscretizer")
    return discretizer.n_states, discretizer


@dataclass
class GymRunResult:
    returns: np.ndarray      # undiscounted return per episode
    lengths: np.ndarray      # steps per episode
    theta: np.ndarray        # final logits (S, A)
    steps_per_second: float  # environment steps per wall-clock second, estimator included


def train_gym(env, episodes: int, horizon: int = 200, gamma: float = 0.99, step_size: float = 1.0,
              discretizer: BoxDiscretizer | None = None, seed: int = 0,
              spec: EstimatorSpec | None = None) -> GymRunResult:
    """Algorithm 1 on a Gymnasium environment through its own reset/step (host-side loop)."""
    if not isinstance(env.action_space, spaces.Discrete):
        raise InvalidArgumentError(f"action space {env.action_space} is not Discrete")
    S, to_state = _states_of(env, discretizer)
    A = int(env.action_space.n)
    spec = spec or EstimatorSpec("reinforce-baseline", baseline="running", regularizer="none")
    theta = jnp.zeros((S, A), jnp.float32)
    critic = init_critic(S)
    terminal = jnp.zeros(S, bool)
    g = jnp.float32(gamma)
    est = jax.jit(lambda traj, th, cr: estimate(traj, th, cr, terminal, g, horizon, spec,
                                                EstimatorParams()))
    rng = np.random.default_rng(seed)
    returns, lengths = np.zeros(episodes), np.zeros(episodes, dtype=int)
    total_steps, t0 = 0, time.perf_counter()
    obs, _ = env.reset(seed=seed)
    for k in range(episodes):
        if k:
            obs, _ = env.reset()
        pi = np.asarray(jax.nn.softmax(theta, axis=1), dtype=np.float64)
        states = np.zeros(horizon, np.int32)
        actions = np.zeros(horizon, np.int32)
        rewards = np.zeros(horizon, np.float32)
        s, n, terminated = to_state(obs), 0, False
        while n < horizon:
            a = int(rng.choice(A, p=pi[s] / pi[s].sum()))
            obs, reward, terminated, truncated, _ = env.step(a)
            states[n], actions[n], rewards[n] = s, a, reward
            n += 1
            s = to_state(obs)
            if terminated or truncated:
                break
        valid = np.arange(horizon) < n
        for arr in (states, actions):
            arr[n:] = arr[n - 1] if n else 0
        traj = Trajectory(jnp.asarray(states), jnp.asarray(actions), jnp.asarray(rewards),
                          jnp.asarray(valid), jnp.int32(s), jnp.int32(n), jnp.asarray(terminated),
                          jnp.asarray(not terminated))
        grad, critic = est(traj, theta, critic)
        theta = theta + step_size * grad
        returns[k], lengths[k] = rewards[:n].sum(), n
        total_steps += n
    return GymRunResult(returns, lengths, np.asarray(theta),
                        total_steps / max(time.perf_counter() - t0, 1e-9))
