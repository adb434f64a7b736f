"""One episode's randomness, and the real sampling model's reset, for R runs at once."""

from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp
from jax.scipy.special import ndtri

from pgexplore.policies import sample_from_cdf
from pgexplore.sampling.tables import EnvTables, has_reward_noise, is_deterministic
from pgexplore.sampling.threefry import uniform_columns


class EpisodeNoise(NamedTuple):
    """One episode's randomness: the runs' episode keys (for a simulated reset's Visit), the
    reset's uniforms (start state; for Visit the ensemble step and member, and whether to
    Visit), the rollout's uniforms (actions; next states, None on a deterministic MDP) and
    its standard normals eps_t of the reward noise (None on an MDP without reward noise)."""

    key: jax.Array
    u_reset: jax.Array
    u_action: jax.Array
    u_next: jax.Array | None
    eps: jax.Array | None = None


RESET_UNIFORMS = 4
NOISE_AXES = EpisodeNoise(0, 1, 1, 1, 1)  # one run's numbers: key i, column i of the rest
# A uniform of ``uniform_columns`` is k 2^-23, k < 2^23; moved to the cell's middle it lies in
# (0, 1), so that Phi^-1 of it is finite (|eps| < 5.3).
_HALF_CELL = 2.0 ** -24


def episode_noises(static, keys: jax.Array, env: EnvTables) -> EpisodeNoise:
    """The numbers of one episode of R runs from their keys (R,), in one uniform call (each
    Threefry call site costs compile time, about 0.1 s): the reset's RESET_UNIFORMS, then H
    (``static.max_horizon``) for the actions and, unless the MDP is deterministic, H for the
    next states. Arrays are runs-minor, (n, R), column i the numbers ``uniform(keys[i], n)``
    in that order: Threefry on counters-major blocks runs faster than a vmap of it (4.5 -> 3.0
    ns per number) and the rollout's loop over t reads row t as it is. Algorithm 5's Visit
    draws from the same keys: its ``counter_uniform`` blocks are disjoint from these.
    An MDP with reward noise takes H more, eps_t = Phi^-1(u + 2^-24) (inverse-CDF normals,
    the same bits on every backend)."""
    H, lead = static.max_horizon, RESET_UNIFORMS
    deterministic, noisy = is_deterministic(env), has_reward_noise(env)
    rollout = H if deterministic else 2 * H
    u = uniform_columns(keys, lead + rollout + (H if noisy else 0))
    u_next = None if deterministic else u[lead + H:lead + 2 * H]
    eps = ndtri(u[lead + rollout:] + _HALF_CELL) if noisy else None
    return EpisodeNoise(keys, u[:lead], u[lead:lead + H], u_next, eps)


def real_reset(static, params, noise: EpisodeNoise, episode: jax.Array) -> jax.Array:
    """One call to the real reset for each of R runs, (R,): a draw from mu (``params.mu_cdf``)
    or, under the generative model, state ``episode`` mod S (round robin)."""
    u_mu = noise.u_reset[0]
    if static.sampling == "generative":
        return jnp.broadcast_to((episode % static.n_states).astype(jnp.int32), u_mu.shape)
    return jax.vmap(sample_from_cdf, in_axes=(None, 0))(params.mu_cdf, u_mu)
