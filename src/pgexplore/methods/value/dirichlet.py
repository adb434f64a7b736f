"""Dirichlet draws for the posterior samplers (``psrl``; ``optimistic-npg``'s posterior critic).

A draw takes concentrations ``conc`` (..., J), >= 0 (a 0 entry is no component: weight 0; at
least one entry of each row > 0), and gives weights (..., J) on the simplex, float32. Two
samplers, the same distribution (``draw``):

- ``johnk``: Johnk's (1964) rejection method, generalized to J components.
  X_j = U_j^(1/c_j) ~ Beta(c_j, 1) independently; conditioned on sum_j X_j <= 1, the ratio
  X / sum X is Dirichlet(c) (the joint density prod x_j^(c_j - 1) factorizes as t^(C-1)
  prod w_j^(c_j - 1) in t = sum X, w = X/t). One uniform per component and no Gamma draw; a
  row is accepted with probability prod_j Gamma(1 + c_j) / Gamma(1 + sum c): near 1 where at
  most one component is large (a deterministic MDP's pairs: the successor's count and the
  small prior mass elsewhere, 0.87 at n = 10^6 against mass 0.01), near 0 where two are
  (a pair whose two successors were each seen often). The rows rejected by their one try
  are gathered ``FALLBACK_SHARE`` of the rows at a time (``jnp.nonzero``) and drawn by
  ``gamma``, until none is left, so the result is exact whatever the concentrations; the
  cost is one try per row plus the gathered rows' Gamma draws. In log space: log X_j =
  log(U_j)/c_j, and the test sum_{j != top} X_j / X_top <= expm1(-log X_top) keeps its
  relative precision when the top component is near 1.
- ``gamma`` (optimistic-npg's posterior critic draws with it; PSRL's default until its
  benchmark cells were re-measured with ``johnk``, 2026-12-25): normalized Gamma(c_j) draws
  (``log_gamma``: Marsaglia and Tsang's method with ``GAMMA_PROPOSALS`` proposals at once),
  in log space so that small concentrations do not underflow.

Measured (benchmarks/RESULTS.md, "PSRL's draw"): on DeepSea 50's posterior (10 runs x 5,002
pairs x 2 components) ``johnk`` takes 1/15 of ``gamma``'s time; they are not the same bits.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp

from pgexplore.methods.value.config import PSRL_DRAWS as DRAWS

# Marsaglia and Tsang's proposals per Gamma draw, drawn at once (the first accepted is taken):
# each is accepted with probability >= 0.95 (shape >= 1), so all are rejected with probability
# below 0.05^8 = 4e-11, and the last proposal is then taken.
GAMMA_PROPOSALS = 8
# The share of a batch's rows that one fallback step gathers (at least 16 rows): Johnk's try
# rejects about 1% of DeepSea's rows, so one step usually takes them all.
FALLBACK_SHARE = 1 / 16
TINY = 1e-38  # the smallest uniform drawn: log U >= -87.5


def log_gamma(key, alpha: jax.Array) -> jax.Array:
    """log G with G ~ Gamma(alpha, 1), alpha > 0 elementwise: Marsaglia and Tsang's (2000)
    method for shape alpha + 1 with GAMMA_PROPOSALS proposals drawn at once, and G(alpha) =
    G(alpha + 1) U^(1/alpha) for the shape itself, in log space (a small alpha's draw
    underflows float32 otherwise)."""
    k_x, k_u, k_b = jax.random.split(key, 3)
    shape = (GAMMA_PROPOSALS, *alpha.shape)
    d = alpha + 1.0 - 1.0 / 3.0
    c = 1.0 / jnp.sqrt(9.0 * d)
    x = jax.random.normal(k_x, shape, alpha.dtype)
    v = (1.0 + c * x) ** 3
    log_u = jnp.log(jax.random.uniform(k_u, shape, alpha.dtype, minval=TINY))
    log_v = jnp.log(jnp.maximum(v, TINY))
    ok = (v > 0) & (log_u < 0.5 * x * x + d - d * v + d * log_v)
    first = jnp.where(ok.any(axis=0), jnp.argmax(ok, axis=0), GAMMA_PROPOSALS - 1)
    log_g1 = jnp.log(d) + jnp.take_along_axis(log_v, first[None], axis=0)[0]
    boost = jnp.log(jax.random.uniform(k_b, alpha.shape, alpha.dtype, minval=TINY)) / alpha
    return log_g1 + boost


def gamma_weights(key, conc: jax.Array) -> jax.Array:
    """Dirichlet(conc) weights (..., J) as normalized Gamma draws (``draw = gamma``)."""
    log_g = log_gamma(key, jnp.maximum(conc, 1e-30))
    return jax.nn.softmax(jnp.where(conc > 0, log_g, -jnp.inf), axis=-1)


def johnk_try(key, conc: jax.Array) -> tuple[jax.Array, jax.Array]:
    """One Johnk try per row: the weights (..., J) and whether the row was accepted (...)."""
    u = jax.random.uniform(key, conc.shape, conc.dtype, minval=TINY)
    log_x = jnp.where(conc > 0, jnp.log(u) / jnp.where(conc > 0, conc, 1.0), -jnp.inf)
    top = jnp.max(log_x, axis=-1)
    is_top = jnp.arange(conc.shape[-1]) == jnp.argmax(log_x, axis=-1)[..., None]
    e = jnp.exp(log_x - top[..., None])  # X_j / X_top: about 1 at the top (XLA may round)
    rest = jnp.sum(jnp.where(is_top, 0.0, e), axis=-1)
    return e / jnp.sum(e, axis=-1, keepdims=True), rest <= jnp.expm1(-top)


def johnk_weights(key, conc: jax.Array) -> jax.Array:
    """Dirichlet(conc) weights (..., J) by one Johnk try per row and the ``gamma`` draw for the
    rows it rejected (``draw = johnk``; the module docstring)."""
    shape = conc.shape
    flat = conc.reshape(-1, shape[-1])
    rows = flat.shape[0]
    gather = min(rows, max(16, int(rows * FALLBACK_SHARE)))
    k_try, k_rest = jax.random.split(key)
    weights, done = johnk_try(k_try, flat)

    def redraw(carry):
        weights, done, key = carry
        key, k = jax.random.split(key)
        idx = jnp.nonzero(~done, size=gather, fill_value=rows)[0]  # rows: past the end
        w = gamma_weights(k, flat[jnp.minimum(idx, rows - 1)])
        return (weights.at[idx].set(w, mode="drop"), done.at[idx].set(True, mode="drop"), key)

    weights, _, _ = jax.lax.while_loop(lambda c: jnp.any(~c[1]), redraw,
                                       (weights, done, k_rest))
    return weights.reshape(shape)


def dirichlet(key, conc: jax.Array, draw: str) -> jax.Array:
    """Dirichlet(conc) weights (..., J) by the sampler ``draw`` (``DRAWS``)."""
    if draw == "johnk":
        return johnk_weights(key, conc)
    if draw == "gamma":
        return gamma_weights(key, conc)
    raise ValueError(f"draw = {draw!r}: expected one of {DRAWS}")
