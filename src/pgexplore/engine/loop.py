"""The episode loop every method runs in: a pure JAX scan over schedule rows, vmapped runs.

One row of the schedule is one call to the real sampling model. ``run_chunk`` advances R
independent runs over a chunk of rows (``lax.scan``); the per-episode key is
``fold_in(run_key, episode)``, so a run's numbers do not depend on R, on the chunking or on
where a resumed run restarted. The loop owns what every method shares: the keys and noise,
the exact metrics on the metric grid (``engine.metrics``), the padding rows, the records
and the rule that a batch of one run is computed as two copies. It names no method: it calls
the one in ``static.method`` through the ``Method`` protocol (docs/architecture.md).
"""

from __future__ import annotations

import jax
import jax.numpy as jnp

from pgexplore.engine.levels import level_values
from pgexplore.engine.metrics import dense_values, pairwise_sum, sparse_values, stage_values, truncated_values
from pgexplore.engine.protocol import Params, RunState, Static
from pgexplore.engine.records import EpisodeView, PackedRecords, pack_records
from pgexplore.engine.resets import EpisodeNoise, episode_noises


def select(pred: jax.Array, a, b):
    """a where ``pred`` else b, leaf by leaf; ``pred`` has the leaves' leading (run) shape."""
    def pick(x, y):
        return jnp.where(pred.reshape(pred.shape + (1,) * (x.ndim - pred.ndim)), x, y)

    return jax.tree.map(pick, a, b)


def episode_metrics(static: Static, params: Params, pi: jax.Array, horizon: jax.Array,
                    V0: jax.Array) -> tuple[jax.Array, jax.Array, jax.Array]:
    """(V^{pi_k}(rho), the regret term, the sparse warm start for next time), for pi (R, S, A);
    V0 (R, S) is this time's warm start. The regret term is V*(rho) - the truncated V (5.1)
    (``static.truncated``), else V*(rho) - V^{pi_k}(rho), the error (1.30). In the finite
    setting (metrics ``stages``) pi is (R, H, S, A), the term is V*_0(rho) - V^{pi_k}_0(rho),
    and the third entry keeps V^{pi_k}_0(rho) (R, 1): the last episode's, for the summary."""
    env = params.env
    if static.metrics == "stages":  # the finite setting: pi (R, H, S, A), the error every time
        value = stage_values(env.succ, params.prob, env.r, env.gamma, pi, params.rho)
        return value, params.v_star - value, value[:, None]
    if static.metrics == "levels":  # an acyclic MDP: V^pi exact in one backward pass
        V = level_values(params.levels, env.succ, params.prob, env.r, env.gamma, pi)
        value = pairwise_sum(params.rho * V)
        trunc = (pairwise_sum(params.rho * truncated_values(env.succ, params.prob, env.r,
                                                            env.gamma, pi, horizon))
                 if static.truncated else value)
        return value, params.v_star - trunc, V
    if static.metrics == "sparse":
        value, trunc, V = sparse_values(env.succ, params.prob, env.r, env.gamma, pi, params.rho,
                                        horizon, V0, static.metric_sweeps, static.truncated)
        return value, params.v_star - trunc, V
    value, trunc = dense_values(params.P, env.r, env.gamma, pi, params.rho, horizon,
                                static.max_horizon, static.truncated)
    return value, params.v_star - trunc, V0


def as_two_runs(chunk, static, params, states, run_keys: jax.Array, rows: dict,
                episodes: jax.Array):
    """``chunk`` (a ``run_chunk``) for one run, computed as two copies of it and cut back:
    XLA compiles a batch of one differently, and some reductions then round otherwise."""
    two = lambda x: jnp.concatenate([x, x])  # noqa: E731
    out = chunk(static, params, jax.tree.map(two, states), two(run_keys), rows, episodes)
    return jax.tree.map(lambda x: x[:1], out[0]), jax.tree.map(lambda x: x[..., :1], out[1])


def run_chunk(static: Static, params: Params, states: RunState, run_keys: jax.Array,
              rows: dict, episodes: jax.Array) -> tuple[RunState, PackedRecords]:
    """Advance R runs (leading axis of ``states`` and ``run_keys``) over a chunk of rows.

    ``rows`` holds the chunk's schedule arrays plus ``active`` (padding rows leave the state
    untouched); ``episodes`` are the global episode indices of the rows. Sampling, updates
    and the exact metrics run for all R runs at once (the noise runs-minor,
    ``episode_noises``). Episode n of run i uses the key fold_in(run_key_i, n) whatever the
    chunking, so a resumed run gets the same numbers. Records come packed, run axis last
    (``PackedRecords``).
    """
    method = static.method
    if run_keys.shape[0] == 1 and method.two_copies(static):
        return as_two_runs(run_chunk, static, params, states, run_keys, rows, episodes)

    def metrics(pis, V0, horizon):
        if pis.shape[0] == 1:
            # XLA compiles a batch of one differently, its reductions in another order (a
            # lone run's curves differed in the last bits from its curves among other runs).
            out = episode_metrics(static, params, jnp.concatenate([pis, pis]), horizon,
                                  jnp.concatenate([V0, V0]))
            return jax.tree.map(lambda x: x[:1], out)
        return episode_metrics(static, params, pis, horizon, V0)

    def skip(_, V0, horizon):
        nan = jnp.full(V0.shape[:1], jnp.nan, jnp.float32)
        return nan, nan, V0

    # Where the method knows pi_k before its step, a grid's metric branch runs before the
    # step, on the carried state: a branch on the step's (R, S, A) policies needs them
    # materialized every episode, 2.4 ms an episode at 100,000 states (14.5-17.2 ms without
    # metrics; docs/metrics.md).
    grid = static.metrics != "off" and static.metric_grid
    before = grid and method.policy(static, params, states.own) is not None
    hold = method.hold or (lambda static, keep, new, old: jax.tree.map(
        lambda a, b: jnp.where(keep, a, b), new, old))

    def episode(carry: RunState, x):
        row, n = x
        noise: EpisodeNoise = episode_noises(
            static, jax.vmap(lambda k: jax.random.fold_in(k, n))(run_keys), params.env)
        metric_v = carry.metric_v
        if before:
            value, regret_term, metric_v = jax.lax.cond(
                row["metric"],
                lambda own, V0, h: metrics(method.policy(static, params, own), V0, h),
                skip, carry.own, metric_v, row["horizon"])
        own, out = method.episode(static, params, carry.own, row, noise, n)
        if static.metrics == "off":
            value = regret_term = jnp.full(out.pi.shape[:1], jnp.nan, jnp.float32)
        elif not before:  # the branch on the step's policies
            args = (out.pi, metric_v, row["horizon"])
            value, regret_term, metric_v = (jax.lax.cond(row["metric"], metrics, skip, *args)
                                            if grid else metrics(*args))
        keep = row["active"]
        own = hold(static, keep, own, carry.own)
        new = RunState(own, jnp.where(keep, metric_v, carry.metric_v))
        return new, pack_records(EpisodeView(out, value, regret_term, own, method.table(own)))

    return jax.lax.scan(episode, states, (rows, episodes))


__all__ = ["as_two_runs", "episode_metrics", "run_chunk", "select"]
