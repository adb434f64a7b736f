"""Tabular policies for the sampling engine (thesis 2.2.1, Definitions 1.4-1.5, 5.7), in JAX.

Every tabular policy is, for sampling, a table ``pi[s, a]`` (S x A). The engine samples
actions by inverse CDF from ``policy_cdf(pi)``, computed once per episode.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp


def softmax_policy(theta: jax.Array) -> jax.Array:
    """pi_theta(a|s) = exp(theta_{s,a}) / sum_b exp(theta_{s,b}); stable for huge logits."""
    return jax.nn.softmax(theta, axis=-1)


def log_softmax_policy(theta: jax.Array) -> jax.Array:
    """log pi_theta(a|s), computed without forming pi (finite for logits of +-1e30)."""
    return jax.nn.log_softmax(theta, axis=-1)


def project_to_simplex(x: jax.Array) -> jax.Array:
    """Euclidean projection of each row of ``x`` onto the probability simplex (direct param).

    The sort-based algorithm (Held et al. 1974; Duchi et al. 2008): find the threshold tau with
    sum_a max(x_a - tau, 0) = 1.
    """
    n = x.shape[-1]
    u = jnp.sort(x, axis=-1)[..., ::-1]
    css = jnp.cumsum(u, axis=-1) - 1.0
    k = jnp.arange(1, n + 1, dtype=x.dtype)
    cond = u - css / k > 0
    rho = jnp.sum(cond, axis=-1, keepdims=True)
    tau = jnp.take_along_axis(css, rho - 1, axis=-1) / rho.astype(x.dtype)
    return jnp.maximum(x - tau, 0.0)


def uniform_policy(n_states: int, n_actions: int) -> jax.Array:
    """pi(a|s) = 1/|A| everywhere (the pi^0 of Algorithm 4)."""
    return jnp.full((n_states, n_actions), 1.0 / n_actions)


def deterministic_policy(actions: jax.Array, n_actions: int) -> jax.Array:
    """The table of a deterministic policy s -> a (Definition 1.5)."""
    return jax.nn.one_hot(actions, n_actions)


def policy_cdf(pi: jax.Array) -> jax.Array:
    """Row-wise cumulative sums of ``pi``: the inverse-CDF table the rollout samples from."""
    return jnp.cumsum(pi, axis=-1)


def sample_from_cdf(cdf_row: jax.Array, u: jax.Array) -> jax.Array:
    """Index i with cdf[i-1] <= u * cdf[-1] < cdf[i] (entries of zero mass are never chosen).

    Scaling u by the row total makes float32 rows that sum to 1 - 1e-7 exact in effect.
    Counting the entries <= x is ``searchsorted(side="right")`` on a sorted row, as one fused
    compare-and-sum: no binary-search loop, which matters for the short rows sampled here.
    """
    x = jnp.asarray(u)[..., None] * cdf_row[..., -1:]
    return jnp.sum(cdf_row[..., :-1] <= x, axis=-1, dtype=jnp.int32)
