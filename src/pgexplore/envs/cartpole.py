"""CartPole (thesis Example 1.3, section 6.5) in JAX, with Gymnasium's dynamics.

The equations, constants and Euler integrator are those of Gymnasium's CartPole-v1 (Barto,
Sutton & Anderson 1983); the thresholds default to the thesis' 15 degrees and 2.4 units,
and episodes stop at 200 steps. ``Discretizer`` maps observations to a tabular state with
a partition that adapts to the velocities seen (the thesis: "we need a dynamic
implementation since velocities of cart and pole are, in principle, unbounded").
"""

from __future__ import annotations

import math
from typing import NamedTuple

import jax
import jax.numpy as jnp


class CartPoleParams(NamedTuple):
    gravity: float = 9.8
    masscart: float = 1.0
    masspole: float = 0.1
    length: float = 0.5          # half the pole's length
    force_mag: float = 10.0
    tau: float = 0.02
    theta_threshold: float = 15 * 2 * math.pi / 360   # thesis 6.5 (Gymnasium uses 12 degrees)
    x_threshold: float = 2.4
    max_steps: int = 200


def reset(key: jax.Array) -> jax.Array:
    """Initial state (x, x_dot, theta, theta_dot) ~ Uniform(-0.05, 0.05)^4, as Gymnasium."""
    return jax.random.uniform(key, (4,), minval=-0.05, maxval=0.05)


DEFAULT_PARAMS = CartPoleParams()


def step(state: jax.Array, action: jax.Array, params: CartPoleParams = DEFAULT_PARAMS
         ) -> tuple[jax.Array, jax.Array]:
    """One Euler step of Gymnasium's CartPole; returns (next state, terminated)."""
    x, x_dot, theta, theta_dot = state
    total_mass = params.masspole + params.masscart
    polemass_length = params.masspole * params.length
    force = jnp.where(action == 1, params.force_mag, -params.force_mag)
    cos, sin = jnp.cos(theta), jnp.sin(theta)
    temp = (force + polemass_length * theta_dot**2 * sin) / total_mass
    thetaacc = (params.gravity * sin - cos * temp) / (
        params.length * (4.0 / 3.0 - params.masspole * cos**2 / total_mass))
    xacc = temp - polemass_length * thetaacc * cos / total_mass
    new = jnp.stack([x + params.tau * x_dot, x_dot + params.tau * xacc,
                     theta + params.tau * theta_dot, theta_dot + params.tau * thetaacc])
    done = (jnp.abs(new[0]) > params.x_threshold) | (jnp.abs(new[2]) > params.theta_threshold)
    return new, done


class Discretizer(NamedTuple):
    """Uniform bins per dimension; the velocity ranges grow to the largest |v| seen."""

    bins: tuple[int, int, int, int] = (3, 3, 6, 6)

    @property
    def n_states(self) -> int:
        return math.prod(self.bins)

    def index(self, obs: jax.Array, v_range: jax.Array, params: CartPoleParams) -> jax.Array:
        """State index of ``obs``; ``v_range`` = (max |x_dot|, max |theta_dot|) seen so far."""
        lows = jnp.array([-params.x_threshold, -v_range[0], -params.theta_threshold, -v_range[1]])
        highs = -lows
        bins = jnp.array(self.bins)
        frac = (obs - lows) / (highs - lows)
        idx = jnp.clip(jnp.floor(frac * bins).astype(jnp.int32), 0, bins - 1)
        out = idx[0]
        for d in range(1, 4):
            out = out * self.bins[d] + idx[d]
        return out
