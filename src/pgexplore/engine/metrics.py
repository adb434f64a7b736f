"""Exact per-episode metrics of the runs: V^{pi_k}(rho) (1.11) and the truncated V (5.1).

Two ways, chosen per program (``pgexplore.engine.program.metric_plan``):
- ``dense``: one direct solve of (I - gamma P_pi) V = (1 - gamma) r_pi and the matrix power
  (gamma P_pi)^H by squarings (``dense_values``); exact to float32 rounding, S^3 log H work
  per run, and R dense S x S matrices in memory: for small MDPs only.
- ``sparse``: iterations of the Bellman operator on the successor lists (``sparse_values``):
  V_H from 0 in H sweeps (the truncated value is exactly the H-step sum), and V from the
  previous grid point's V (a warm start) until MacQueen's bounds on V^pi are within
  ``SWEEP_TOLERANCE`` of their midpoint, which is returned (|V - V^pi| <= 1e-6). Each sweep
  costs S A K; the memory is R (S A K + S) numbers, never a dense S x S matrix.
- ``levels``: on an acyclic MDP (``engine.levels``), V^pi exactly by one backward pass over
  its levels (S A K work, L steps) in place of the warm-started sweeps; V_H as ``sparse``.
Every sum runs in a fixed order (``pairwise_sum``, unrolled rows), so run i's numbers are the
same bits for any number of runs and under both of XLA's CPU emitters; each run stops its
own sweeps (a run that converged is frozen while others go on).
"""

from __future__ import annotations

import jax
import jax.numpy as jnp

from pgexplore.policies import row_sum

# The warm-started iterations end when MacQueen's bounds put V within this of V^pi (or within
# 4 float32 ulps of |V| times gamma / (1 - gamma), the rounding floor, about 4.8e-7 |V| /
# (1 - gamma), which is also the dense solve's).
SWEEP_TOLERANCE = 1e-6


def pairwise_sum(x: jax.Array, axis: int = -1) -> jax.Array:
    """The sum over ``axis`` as a fixed tree of pairwise additions (halves added elementwise,
    log2(n) times): the same bits under both of XLA's CPU emitters and for any batch, where
    a reduction's order is the compiler's choice."""
    x = jnp.moveaxis(x, axis, -1)
    n = x.shape[-1]
    size = 1 << max(int(n - 1).bit_length(), 0)
    if size > n:
        x = jnp.concatenate([x, jnp.zeros((*x.shape[:-1], size - n), x.dtype)], axis=-1)
    while x.shape[-1] > 1:
        half = x.shape[-1] // 2
        x = x[..., :half] + x[..., half:]
    return x[..., 0]


def solve_dominant(A: jax.Array, b: jax.Array) -> jax.Array:
    """x with A x = b by Gauss-Jordan elimination without pivoting, for A = I - gamma P_pi
    (A (..., n, n), b (..., n): a batch of systems at once).

    Such an A is strictly diagonally dominant (rows of gamma P_pi sum to gamma < 1), so no
    pivot is needed. Written in jnp rather than ``jnp.linalg.solve``: the LAPACK call, run
    inside the episode loop on two host devices at once, left both waiting forever.
    """
    n = A.shape[-1]
    rows = jnp.arange(n)

    # Row k written by a select, not a scatter: same bits, and 5.5 -> 4.9 us per 22 x 22
    # solve under vmap (12.1 -> 4.9 us with XLA CPU's older emitters), less to compile.
    def eliminate(k, Ab):
        is_k = rows == k
        pivot_row = Ab[..., k, :] / Ab[..., k, k][..., None]
        factors = jnp.where(is_k, 0.0, Ab[..., :, k])
        return jnp.where(is_k[:, None], pivot_row[..., None, :],
                         Ab - factors[..., :, None] * pivot_row[..., None, :])

    Ab = jax.lax.fori_loop(0, n, eliminate, jnp.concatenate([A, b[..., None]], axis=-1))
    return Ab[..., n]


def dense_values(P: jax.Array, reward: jax.Array, gamma: jax.Array, pi: jax.Array, rho: jax.Array,
                 horizon: jax.Array, max_horizon: int, truncated: bool = True
                 ) -> tuple[jax.Array, jax.Array]:
    """(V^pi(rho) (1.11), truncated V (5.1) with H = horizon), float32; with ``truncated``
    false the second is V^pi(rho) again and the matrix power is not computed.

    P: (S, A, S) kernel; pi: (..., S, A), a batch of policies at once (a vmap of the loops
    below was traced twice: 30 ms of Algorithm 5's tracing). V = (I - gamma P_pi)^{-1}
    (1 - gamma) r_pi, and the truncated value is V - (gamma P_pi)^H V, whose matrix power
    takes log2(max_horizon) squarings (the bits of H pick which factors apply). No loop over
    t, so R runs stay a few batched ops.
    Run i's numbers are the same bits for any batch of two or more runs (with YNNPACK's
    reductions off, ``pgexplore.runtime.program_options``; ``run_chunk`` gives a lone run two copies; tested).
    """
    S = pi.shape[-2]
    # Products as multiply-and-reduce: batched GEMM kernels block differently per batch size
    # (measured: run 0's curves changed with R), and run i's curves must not depend on R.
    M = gamma * (pi[..., :, :, None] * P).sum(axis=-2)
    r_pi = row_sum(pi * reward)[..., 0]
    V = solve_dominant(jnp.eye(S, dtype=M.dtype) - M, (1.0 - gamma) * r_pi)
    if not truncated:
        value = (rho * V).sum(axis=-1)
        return value, value

    # A loop over the bits rather than written out: one squaring to compile instead of
    # log2(H) (measured 0.15 s less compile, about 6% more run time with the metrics on).
    def apply_bit(k, tail, M):
        return jnp.where((horizon >> k) & 1, (M * tail[..., None, :]).sum(axis=-1), tail)

    def bit_and_square(k, carry):
        tail, M = carry
        return apply_bit(k, tail, M), (M[..., :, :, None] * M[..., None, :, :]).sum(axis=-2)

    # The top bit's power is applied after the loop: squaring it once more was wasted work
    # (a sixth of the metrics' time at H = 63).
    top = max(int(max_horizon).bit_length(), 1) - 1
    tail, M = jax.lax.fori_loop(0, top, bit_and_square, (V, M))
    tail = apply_bit(top, tail, M)
    return (rho * V).sum(axis=-1), (rho * (V - tail)).sum(axis=-1)


def _sweep(pi: jax.Array, succ: jax.Array, prob: jax.Array, base: jax.Array, gamma: jax.Array,
           V: jax.Array) -> jax.Array:
    """One Bellman sweep T V = (1 - gamma) r_pi + gamma P_pi V for runs (R, S): the successor
    values gathered (R, S, A, K), weighted by the shared P (S, A, K), then by pi (R, S, A)."""
    nxt = jnp.take(V, succ, axis=-1)
    return base + gamma * row_sum(pi * pairwise_sum(prob * nxt))[..., 0]


def truncated_values(succ: jax.Array, prob: jax.Array, reward: jax.Array, gamma: jax.Array,
                     pi: jax.Array, horizon: jax.Array) -> jax.Array:
    """V_H (R, S) of policies pi (R, S, A), the truncated value (5.1): H = ``horizon`` sweeps
    from 0 on the successor lists (exactly the H-step sum)."""
    base = (1.0 - gamma) * row_sum(pi * reward)[..., 0]
    return jax.lax.fori_loop(0, horizon, lambda _, V: _sweep(pi, succ, prob, base, gamma, V),
                             jnp.zeros_like(base))


def sparse_values(succ: jax.Array, prob: jax.Array, reward: jax.Array, gamma: jax.Array,
                  pi: jax.Array, rho: jax.Array, horizon: jax.Array, V0: jax.Array,
                  max_sweeps: int, truncated: bool = True) -> tuple[jax.Array, jax.Array, jax.Array]:
    """(V^pi(rho), truncated V_H(rho), V^pi) for policies pi (R, S, A), by sweeps over the
    successor lists succ / prob (S, A, K); V0 (R, S) is the warm start (zeros: none), and
    ``max_sweeps`` caps the loop (enough from any start: gamma^max_sweeps < 1e-7). With
    ``truncated`` false V_H is not computed (the second entry is V^pi(rho) again) and every
    run starts from V0.

    The loop stops on MacQueen's bounds (Puterman 1994, Thm 6.6.6, for the evaluation
    operator T): with d = T V - V and c = gamma / (1 - gamma), T V + c min d <= V^pi <= T V
    + c max d in every state, so their midpoint is within c (max d - min d) / 2 of V^pi. That
    span shrinks with the chain's mixing, not with gamma alone: on a random MDP of 400 states
    (gamma 0.9) 1-4 sweeps after the start against 61-91 for a stop on max |d| <= 1e-6 (1 -
    gamma), which is what this loop did until 2026-12-17. Each run starts from V0 or V_H,
    whichever's first sweep has the smaller span: V_H's error (gamma P_pi)^H V is nearly
    constant where the chain mixes within H steps, and the bounds remove a constant error in
    one sweep."""
    R = pi.shape[0]
    base = (1.0 - gamma) * row_sum(pi * reward)[..., 0]
    sweep = lambda V: _sweep(pi, succ, prob, base, gamma, V)  # noqa: E731
    c = gamma / (1.0 - gamma)

    def bounds(V):
        new = sweep(V)
        d = new - V
        lo, hi = jnp.min(d, axis=-1), jnp.max(d, axis=-1)
        return new + (c * 0.5 * (lo + hi))[..., None], c * 0.5 * (hi - lo), new

    if truncated:
        V_H = truncated_values(succ, prob, reward, gamma, pi, horizon)
        spans = bounds(jnp.stack([V0, V_H]))[1]  # one sweep of both starts (one body to compile)
        start = jnp.where((spans[0] < spans[1])[:, None], V0, V_H)
    else:
        start = V0

    def body(carry):
        V, done, it = carry
        mid, half_span, new = bounds(V)
        tol = jnp.maximum(SWEEP_TOLERANCE,
                          c * 4 * jnp.finfo(V.dtype).eps * jnp.max(jnp.abs(new), axis=-1))
        V = jnp.where(done[:, None], V, mid)
        return V, done | (half_span <= tol) | (it + 1 >= max_sweeps), it + 1

    V, _, _ = jax.lax.while_loop(lambda c: ~jnp.all(c[1]), body,
                                 (start, jnp.zeros(R, bool), jnp.int32(0)))
    value = pairwise_sum(rho * V)
    return value, (pairwise_sum(rho * V_H) if truncated else value), V


def stage_values(succ: jax.Array, prob: jax.Array, reward: jax.Array, gamma: jax.Array,
                 pi: jax.Array, rho: jax.Array) -> jax.Array:
    """V^pi_0(rho), the finite setting's H-step value (unnormalized, discounted by gamma,
    default 1) of non-stationary policies pi (R, H, S, A), pi[:, t] the rule of step t, by
    backward induction on the successor lists (``exact.horizon.policy_stages``' recursion):
    V_H = 0, Q_t = r + gamma P V_{t+1}, V_t = sum_a pi_t Q_t; H sweeps of S A K each."""

    def back(V, pi_t):
        Q = reward + gamma * pairwise_sum(prob * jnp.take(V, succ, axis=-1))
        return row_sum(pi_t * Q)[..., 0], None

    V0 = jnp.zeros(pi.shape[:1] + pi.shape[2:3], reward.dtype)
    V, _ = jax.lax.scan(back, V0, jnp.moveaxis(pi, 1, 0), reverse=True)
    return pairwise_sum(rho * V)
