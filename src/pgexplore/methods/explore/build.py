"""Algorithm 5's host side: a config into its schedule, static choices and numbers."""

from __future__ import annotations

from dataclasses import replace
from functools import partial
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from pgexplore.engine.protocol import Built, Context
from pgexplore.errors import InvalidArgumentError
from pgexplore.estimators.estimators import EstimatorParams
from pgexplore.methods.explore import pieces
from pgexplore.methods.explore.schedule import (
    INNER_RMS_STEP_SIZE,
    explore_schedule,
    explore_shape,
    inner_rms_step,
)
from pgexplore.methods.explore.state import ExploreStatic
from pgexplore.methods.pg import policy_gradient as pg
from pgexplore.methods.pg import schedule as pg_schedule
from pgexplore.methods.pg.schedule import RMS_STEP_SIZE
from pgexplore.methods.pg.steps import UpdateRule

# Step constant of the inner problems under the ``decay`` rule (their reward 1{K^n} is dense).
INNER_STEP_SIZE = 300.0


class ExploreParams(NamedTuple):
    """Algorithm 5's numbers. explore_beta: beta of beta_n; visit_prob, final_visit_prob: q of
    the inner problems' and the final stage's simulated resets (5.2); estimate_episodes: D;
    warm_start: theta^{n,0} starts from the last inner iterate (projected onto the row's
    floor) instead of 0; stop_empty: a run whose K^n is empty ends its exploration there and
    spends the rest of its exploration calls on the final stage, with final_alpha /
    final_normalize / final_batch (the final stage's first step, its rule and its
    minibatch). reuse_truncation: c-bar of the reuse weights; reuse_alpha: the task policy's
    step length there (the ``rms`` rule); reuse_floor: epsilon_pp, the floor the final stage
    starts from. bonus: the inner reward's scale (PC-PG's c r_max / (1 - gamma); 0 otherwise)."""

    estimator: EstimatorParams
    explore_beta: jax.Array
    visit_prob: jax.Array
    final_visit_prob: jax.Array
    estimate_episodes: jax.Array
    warm_start: jax.Array
    stop_empty: jax.Array
    final_alpha: jax.Array
    final_normalize: jax.Array
    final_batch: jax.Array
    reuse_truncation: jax.Array
    reuse_alpha: jax.Array
    reuse_floor: jax.Array
    bonus: jax.Array


def build(config, run, ctx: Context, *, inner_step_for_budget: bool = True, visit_prob: float | None = None,
          bonus: float = 0.0) -> Built:
    """The schedule of Algorithm 5 (``schedule.explore_schedule``) and its numbers.

    The inner problems (reward 1{s in K^n}) are dense: they get their own step constant,
    under rms longer where the budget gives them fewer updates (``inner_step_for_budget``;
    MaxEnt's and PC-PG's inner rewards keep 0.3: measured, docs/exploration.md). Their lambda
    follows the rule with the original mismatch (0 without coverage) unless lambda is given.
    ``visit_prob``: q of the inner problems' resets (None: the config's)."""
    if ctx.mdp is None:
        raise InvalidArgumentError(f"algorithm {run.algorithm!r} needs an MDP with a dense kernel")
    res = config.resolved()
    rule = pg_schedule.step_rule(res, ctx)
    shape = explore_shape(run.episodes, config.explore_steps, config.explore_fraction,
                          config.estimate_episodes, config.ensemble_size)
    inner_step = config.explore_step_size
    if inner_step is None and res.explore_step_rule == "decay":
        inner_step = INNER_STEP_SIZE
    elif inner_step is None:
        inner_step = (inner_rms_step(shape.inner_episodes / res.explore_minibatch)
                      if inner_step_for_budget else INNER_RMS_STEP_SIZE)
    inner_floor = res.explore_epsilon_pp if res.explore_epsilon_pp is not None else rule.floor
    inner = replace(rule, step_size=inner_step, rule=res.explore_step_rule,
                    batch=res.explore_minibatch, floor=inner_floor,
                    constant_step=False if config.explore_step_size is None else config.constant_step)
    final = partial(pg_schedule.algorithm_1 if config.final_algorithm == "pg"
                    else pg_schedule.algorithm_2, res)
    schedule = explore_schedule(shape, inner, rule, final, res.ensemble_keep, res.final_lambda)
    base = pg.pg_static(res, schedule)
    static = ExploreStatic(
        spec=base.spec, truncates=base.truncates,
        update=UpdateRule(
            accumulates=base.update.accumulates or (res.explore_stop and res.minibatch > 1),
            normalizes=base.update.normalizes, state_rms=res.explore_step_rule == "rms-state"),
        steps=shape.steps, ensemble_size=int(schedule.slot.max()) + 1,
        restarts=pieces.Restarts() if base.restarts else pieces.NoRestarts(),
        counts=(pieces.CumulativeCounts() if res.explore_counts == "cumulative"
                else pieces.FreshCounts()),
        pool=pieces.Pool(config.ensemble_pool) if config.ensemble_pool else pieces.AllMembers(),
        reuse=pieces.Reuse() if res.explore_reuse else pieces.NoReuse())
    # A run that ends its exploration early takes the final stage's first step on the
    # exploration rows left (its rule has no step count of its own there).
    first = int(np.flatnonzero(schedule.final_start)[0])
    final_alpha = schedule.alpha[first + np.flatnonzero(schedule.apply[first:])[0]]
    params = ExploreParams(
        estimator=pg.estimator_params(res),
        explore_beta=jnp.float32(config.explore_threshold if config.explore_threshold is not None
                                 else 1.0 / ctx.n_states),
        visit_prob=jnp.float32(config.visit_prob if visit_prob is None else visit_prob),
        final_visit_prob=jnp.float32(config.final_visit_prob),
        estimate_episodes=jnp.float32(config.estimate_episodes),
        warm_start=jnp.asarray(res.explore_warm_start), stop_empty=jnp.asarray(res.explore_stop),
        final_alpha=jnp.float32(final_alpha), final_normalize=jnp.asarray(res.step_rule == "rms"),
        final_batch=jnp.int32(res.minibatch),
        reuse_truncation=jnp.float32(config.reuse_truncation),
        reuse_alpha=jnp.float32(final_alpha if res.step_rule == "rms" else RMS_STEP_SIZE),
        reuse_floor=jnp.float32(pg_schedule.epsilon_pp(config, ctx.n_actions)),
        bonus=jnp.float32(bonus))
    return Built(schedule.rows(), static, params)
