"""A FiniteMDP as JAX arrays for sampling: inverse-CDF transition tables and rewards."""

from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from pgexplore.mdp.finite import FiniteMDP


class EnvTables(NamedTuple):
    """Arrays the sampler reads. A pytree: pass it to jitted functions as an argument.

    P_cdf: (S, A, S) cumulative transition probabilities, exactly 1 from each row's last
        positive entry on (so inverse-CDF sampling never picks a zero-probability state).
    r: (S, A) rewards.  terminal: (S,) bool, the original terminal states (episodes end there).
    start_cdf: (S,) cumulative start distribution.  gamma: scalar discount.
    """

    P_cdf: jax.Array
    r: jax.Array
    terminal: jax.Array
    start_cdf: jax.Array
    gamma: jax.Array


def exact_cdf(p: np.ndarray) -> np.ndarray:
    """Cumulative sums over the last axis in float64, set to exactly 1 past the last mass."""
    p = np.asarray(p, dtype=np.float64)
    cdf = np.cumsum(p, axis=-1)
    last = p.shape[-1] - 1 - np.argmax((p > 0)[..., ::-1], axis=-1)
    idx = np.arange(p.shape[-1])
    return np.where(idx >= last[..., None], 1.0, np.minimum(cdf, 1.0))


def env_tables(mdp: FiniteMDP, gamma: float | None = None, dtype: object = jnp.float32) -> EnvTables:
    """Build the sampler's tables of ``mdp`` (float32 by default; float64 needs jax x64)."""
    g = mdp.resolve_gamma(gamma)
    return EnvTables(
        P_cdf=jnp.asarray(exact_cdf(mdp.P), dtype=dtype),
        r=jnp.asarray(mdp.r, dtype=dtype),
        terminal=jnp.asarray(mdp.terminal),
        start_cdf=jnp.asarray(exact_cdf(mdp.start), dtype=dtype),
        gamma=jnp.asarray(g, dtype=dtype),
    )
