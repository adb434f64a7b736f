"""The cover pi~ of Algorithm 5 and the reset it simulates: ensemble(s0, pi~) (5.2), a Visit
of a member drawn uniformly (Definition 5.7, the ensemble of ensembles), and the pool's choice
of the member to replace."""

from __future__ import annotations

import jax
import jax.numpy as jnp

from pgexplore.engine.resets import real_reset
from pgexplore.methods.pg.schedule import KIND_ESTIMATE, KIND_INNER
from pgexplore.policies import policy_cdf
from pgexplore.sampling.models import visit_runs


def uniform_index(u: jax.Array, n: jax.Array | int) -> jax.Array:
    """floor(u n) in {0, ..., n - 1}: each index within 2^-23 of probability 1/n (a float32
    uniform has 2^23 levels)."""
    return jnp.minimum((u * n).astype(jnp.int32), n - 1)


def member_cdf(u_step: jax.Array, u_slot: jax.Array, ensemble: jax.Array,
               n_valid: jax.Array, newest: jax.Array, newest_slot: jax.Array,
               exclude: jax.Array) -> jax.Array:
    """The CDF of an ensemble member of pi~^n: a slot uniformly among the first n_valid but
    ``exclude`` (a pool's slot being rewritten; -1: none), or ``newest_slot`` when
    ``newest``, then an iterate uniformly (the ensemble of ensembles, Definition 5.7 and Alg 5
    line 15).

    The CDF is taken of the chosen (S, A) table only, not of the whole (N + 1, E, S, A)
    ensemble (row by row, so the same bits)."""
    skip = exclude >= 0
    pick = uniform_index(u_step, n_valid - skip.astype(n_valid.dtype))
    pick = pick + (skip & (pick >= exclude)).astype(pick.dtype)
    step = jnp.where(newest, newest_slot, pick)
    member = ensemble[step, uniform_index(u_slot, ensemble.shape[1])]
    return policy_cdf(member)


def victim(member_counts: jax.Array, counts: jax.Array, members: jax.Array) -> jax.Array:
    """The pool slot to replace: the member with the least share of the Visits, sum_s
    n_j(s) / n(s) (n_j its D Visits' counts, n all members'): the one whose states the others
    visit anyway (the thesis' Conclusions: fitness = visitation of poorly visited states)."""
    share = (member_counts / jnp.maximum(counts, 1.0)).sum(axis=1)
    valid = jnp.arange(member_counts.shape[0]) < members
    return jnp.argmin(jnp.where(valid, share, jnp.inf)).astype(jnp.int32)


def start_states(static, params, noise, row, ensemble, episode, states):
    """One call to the simulated reset for each of R runs: (s0, Visit steps charged), each
    (R,). Visit a member of pi~: always on estimate rows (q = 1; the newest member with
    cumulative counts), else with q of the row; a run in its final stage Visits with the
    final stage's q on every row."""
    own, p = static.own, params.own
    _, u_step, u_slot, u_mix = noise.u_reset
    s = real_reset(static, params, noise, episode)
    estimating = (row["kind"] == KIND_ESTIMATE) & ~states.final
    newest = own.counts.visits_newest(estimating)
    cdf = jax.vmap(member_cdf)(u_step, u_slot, ensemble, states.members, newest, states.newest,
                               states.exclude)
    s_v, steps = visit_runs(noise.key, params.env, cdf, s)
    visit_prob = jnp.where(estimating, 1.0,
                           jnp.where((row["kind"] == KIND_INNER) & ~states.final, p.visit_prob,
                                     p.final_visit_prob))
    use = u_mix < visit_prob
    return jnp.where(use, s_v, s), jnp.where(use, steps, 0)


