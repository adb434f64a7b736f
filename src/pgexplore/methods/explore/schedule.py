"""Algorithm 5's schedule: the budget split into N exploration steps of D Visit (estimate)
episodes and K_n inner episodes, then the final stage (``methods.pg.schedule.pg_schedule`` or
``phased_schedule``), and the inner problems' default rms step."""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from pgexplore.errors import InvalidArgumentError
from pgexplore.methods.pg.schedule import (
    KIND_ESTIMATE,
    KIND_INNER,
    PgSchedule,
    StepRule,
    concat_rows,
    pg_schedule,
    stage_rows,
)

# The step length of the ``rms`` rule on Algorithm 5's inner problems (measured on crossroads
# depth 10-50, the lock and DeepSea: docs/exploration.md).
INNER_RMS_STEP_SIZE = 0.3
# The inner step 0.3 was chosen at crossroads 20 and the lock 8's 20,000 calls: N = 10 steps of
# 1,000 calls, D = 50 of them Visits, the other 950 in updates of M = 4: 237.5 updates.
INNER_RMS_REF_UPDATES = 237.5


def inner_rms_step(updates: float) -> float:
    """Algorithm 5's default rms step for an inner problem of ``updates`` updates:
    INNER_RMS_STEP_SIZE sqrt(max(1, INNER_RMS_REF_UPDATES / updates)), the fixed-horizon
    scaling of a stochastic-gradient step (1/sqrt(T) for T steps), upward only: a smaller
    budget per inner problem moves theta as far with fewer, longer steps (0.76 at crossroads
    10's 4,000 calls, 37.5 updates); from 237.5 updates on it stays 0.3 (shorter steps there
    lost a crossroads 50 run, docs/exploration.md)."""
    return INNER_RMS_STEP_SIZE * math.sqrt(max(INNER_RMS_REF_UPDATES / updates, 1.0))


def final_annealed_lambda(lam: float, episodes: int) -> np.ndarray:
    """lambda_k = lam (1 - k / K), k = 0..K-1 (K = ``episodes``): the log barrier (4.1) keeps
    every pi(a|s) away from 0 while the final stage's first updates see little reward (a
    small consistent cost, DeepSea's, no longer drives a row to 0 before the rare reward is
    seen), and is gone by the end, so the last iterate carries almost none of its bias
    (Corollary 4.6: err <= 2 lambda / (1 - gamma) ||d*/mu||_inf). Algorithm 2 shrinks lambda
    with epsilon phase by phase; this shrinks it episode by episode."""
    return (lam * (1.0 - np.arange(episodes) / episodes)).astype(np.float32)


@dataclass(frozen=True)
class ExploreShape:
    """Episode counts of Algorithm 5: N steps of D estimate + K_n inner episodes, then K."""

    steps: int
    estimate_episodes: int
    inner_episodes: int
    final_episodes: int
    ensemble_size: int

    def kept_iterates(self, keep: str) -> np.ndarray:
        """Which of the K_n inner iterates form pi^{n+1} (Alg 5 line 15), E of them:
        ``spaced`` evenly over all K_n, always with the last (the thesis' ensemble of every
        iterate, thinned; E = 1 keeps the last iterate, the "epsilon-optimal solution" of
        Alg 4 line 8, not the first), ``last`` the final E (the iterates nearest to solving
        the inner problem; the early ones dilute the cover)."""
        K, E = self.inner_episodes, self.ensemble_size
        if keep == "last":
            return np.arange(K - E, K)
        return np.unique(np.linspace(K - 1, 0, E).round().astype(int))



def explore_shape(episodes: int, steps: int, explore_fraction: float, estimate_episodes: int,
                  ensemble_size: int) -> ExploreShape:
    """Split a budget: ``explore_fraction`` of it to the N exploration steps, the rest to the
    final optimization (the thesis spends about 2000 of 4000 calls exploring, section 6.2.2).
    A budget too small for N steps of D estimate episodes and one inner episode each is an
    error that names the smallest budget that works and the options to change."""
    explore = round(episodes * explore_fraction)
    inner = explore // steps - estimate_episodes
    final = episodes - steps * (estimate_episodes + max(inner, 1))
    if inner < 1 or final < 1:
        need = smallest_explore_budget(steps, explore_fraction, estimate_episodes)
        fit = explore // steps - 1
        other = (f" or --estimate-episodes {fit}" if fit >= 1 else "") + (
            f" or --explore-steps {explore // (estimate_episodes + 1)}"
            if explore // (estimate_episodes + 1) >= 1 else "")
        raise InvalidArgumentError(
            f"budget {episodes} is too small for {steps} exploration steps of {estimate_episodes} "
            f"estimate episodes and at least one inner episode each (explore_fraction "
            f"{explore_fraction:g}): use --episodes {need}{other}")
    return ExploreShape(steps, estimate_episodes, inner, final, min(ensemble_size, inner))


def smallest_explore_budget(steps: int, explore_fraction: float, estimate_episodes: int) -> int:
    """The fewest episodes ``explore_shape`` accepts for these N, fraction and D."""
    episodes = max(int(steps * (estimate_episodes + 1) / explore_fraction) - 2, 2)
    while True:
        explore = round(episodes * explore_fraction)
        if (explore // steps - estimate_episodes >= 1
                and episodes - steps * (explore // steps) >= 1):
            return episodes
        episodes += 1


def explore_schedule(shape: ExploreShape, inner_rule: StepRule, final_rule: StepRule,
                     final: Callable | None = None, keep: str = "spaced",
                     final_lambda: float | None = None) -> PgSchedule:
    """Algorithm 5: for each step n, D Visit episodes, then K_n inner Algorithm 1 episodes whose
    iterates, thinned to ``ensemble_size`` (``ExploreShape.kept_iterates``), form pi^{n+1};
    then the final stage, ``final(episodes, rule) -> PgSchedule`` (default ``pg_schedule``,
    Algorithm 1; Algorithm 2 is ``phased_schedule`` with its T_0). ``final_lambda``: the final
    stage's log-barrier lambda (4.1) annealed linearly to 0, lambda_k = final_lambda (1 - k/K)
    for its episodes k = 0..K-1 (``final_annealed_lambda``); None: ``final_rule``'s lambda, as
    in Algorithms 1 and 2."""
    parts = []
    K = shape.inner_episodes
    kept = shape.kept_iterates(keep)
    for n in range(shape.steps):
        est = stage_rows(shape.estimate_episodes, KIND_ESTIMATE, 0.0, 1, n)
        k = np.arange(K)
        lam = inner_rule.lam(K ** (-1.0 / 6.0))
        inner = stage_rows(K, KIND_INNER, lam, inner_rule.horizons(k), n, inner_rule)
        inner["restart"][0] = True
        inner["step_start"][0] = True
        inner["step_end"][-1] = True
        inner["slot"][kept] = np.arange(kept.size)
        parts += [est, inner]
    final_rows = (final or pg_schedule)(shape.final_episodes, final_rule).as_arrays()
    if final_lambda is not None:
        final_rows["lambda_"] = final_annealed_lambda(final_lambda, shape.final_episodes)
    final_rows["final_start"][0] = True
    final_rows["phase"] = final_rows["phase"] + shape.steps
    parts.append(final_rows)
    return concat_rows(parts)
