"""The benchmark's measures of one run, read from the exact error of every episode, and the
95% intervals of a cell's runs.

A run's curves hold err(pi_k) (1.29) for every episode k (the benchmark's cells run with
``metrics_every = 1``, so no episode is skipped) and the calls to the real model so far.
Nothing here interpolates or reads a grid: each measure is exact for the policies the run's
metrics evaluate (the executed policy; Algorithm 5 with reuse, ``explore``, ``maxent`` and
``pcpg``: the task policy, docs/baselines.md).

Intervals (``scipy.stats``):
- a share of runs: Wilson's score interval (Wilson 1927), ``wilson_interval``;
- a regret curve: the pointwise Student-t interval of the mean over runs, ``regret_band``;
- a median or a mean over runs: the percentile bootstrap over runs (Efron and Tibshirani
  1993, ch. 13; rliable's default interval, Agarwal et al. 2021), ``bootstrap_interval``,
  10,000 resamples from a fixed seed. A run not solved has calls to solve inf; the
  bootstrap reads it as a number above every finite one, so a bound that only such runs
  reach is inf.
"""

from __future__ import annotations

import numpy as np
from scipy import stats

from pgexplore.engine.summary import SOLVED_SHARE

CONFIDENCE = 0.95
RESAMPLES = 10_000
SEED = 0
BSUITE_THRESHOLD = 0.8


def _every_episode(error: np.ndarray) -> np.ndarray:
    error = np.asarray(error, np.float64)
    if error.ndim != 1 or error.size == 0 or not np.isfinite(error).all():
        raise ValueError("the measures need err(pi_k) at every episode (a finite (K,) array; "
                         "run with metrics_every = 1)")
    return error


def calls_to_solve(error: np.ndarray, calls: np.ndarray, v_star: float,
                   share: float = SOLVED_SHARE) -> float:
    """The first call after which err(pi_k) <= share V*(rho) in every later episode to the
    end of the budget: calls[k] for the first k with every episode from k on solved (inf: the
    last episode is not solved). ``error`` and ``calls``: (K,), every episode."""
    bad = np.flatnonzero(_every_episode(error) > share * v_star)
    if bad.size == 0:
        return float(calls[0])
    return float("inf") if bad[-1] == error.size - 1 else float(calls[bad[-1] + 1])


def calls_to_first_solve(error: np.ndarray, calls: np.ndarray, v_star: float,
                         share: float = SOLVED_SHARE) -> float:
    """The first call whose episode's policy has err <= share V*(rho) (inf: none)."""
    good = np.flatnonzero(_every_episode(error) <= share * v_star)
    return float(calls[good[0]]) if good.size else float("inf")


def first_reward(ret: np.ndarray, calls: np.ndarray) -> float:
    """The first call whose episode return is positive (inf: none; NaN returns, the Visit-only
    episodes of Algorithm 5, count as none)."""
    hit = np.flatnonzero(np.nan_to_num(ret, nan=0.0) > 0)
    return float(calls[hit[0]]) if hit.size else float("inf")


def bsuite_learning(ret: np.ndarray, calls: np.ndarray, threshold: float = BSUITE_THRESHOLD,
                    after: int = 1) -> float:
    """bsuite's learning time on DeepSea (Osband et al. 2020, ``deep_sea/analysis.py``
    ``find_solution``): the first call at whose episode k (counted from 1, k >= ``after``)
    the share of bad episodes so far, total_bad_episodes / k, is below ``threshold`` (bsuite's
    0.8; its plots' label says "< 90% bad episodes"); inf: none. A bad episode here is one
    whose return is not positive (NaN, Algorithm 5's Visit-only episodes, counts as bad): on
    the deterministic DeepSea that is exactly bsuite's bad episode, a move left on the
    diagonal, since every other episode ends without the treasure's +1 and pays only move
    costs. ``ret``, ``calls``: (K,), every episode."""
    bad = ~(np.nan_to_num(np.asarray(ret, np.float64), nan=0.0) > 0)
    k = np.arange(1, bad.size + 1)
    hit = np.flatnonzero((np.cumsum(bad) < threshold * k) & (k >= after))
    return float(calls[hit[0]]) if hit.size else float("inf")


def regret(error: np.ndarray) -> np.ndarray:
    """The regret (1.30) after each episode: sum_{k < K} err(pi_k), (K,) float64 (the exact
    V of each episode's policy, not the truncated (5.1) of ``engine.records``)."""
    return np.cumsum(_every_episode(error))


def log_points(episodes: int, points: int = 48) -> np.ndarray:
    """About ``points`` episode counts 1..episodes, evenly spaced in log, the last included:
    where a regret curve is drawn (each value exact there)."""
    return np.unique(np.geomspace(1, episodes, points).round().astype(int))


def mean_band(x: np.ndarray, confidence: float = CONFIDENCE) -> tuple[np.ndarray, ...]:
    """(mean, lo, hi) over runs of x (R, K): the pointwise Student-t interval of the mean
    (NaN bounds for one run)."""
    mean = x.mean(axis=0)
    n = x.shape[0]
    half = (stats.t.ppf(0.5 + confidence / 2, n - 1) * x.std(axis=0, ddof=1) / np.sqrt(n)
            if n > 1 else np.full(mean.shape, np.nan))
    return mean, mean - half, mean + half


def regret_band(regret: np.ndarray, calls: np.ndarray, confidence: float = CONFIDENCE) -> dict:
    """The regret curve of a cell's runs at ``log_points``: calls (the runs' mean
    calls after that many episodes), the mean regret (1.30) over runs and its pointwise
    Student-t interval (``mean_band``). regret, calls: (R, K)."""
    idx = log_points(regret.shape[1]) - 1
    mean, lo, hi = mean_band(regret[:, idx], confidence)
    return {"calls": calls[:, idx].mean(axis=0).tolist(), "mean": mean.tolist(),
            "lo": lo.tolist(), "hi": hi.tolist()}


def wilson_interval(successes: int, n: int, confidence: float = CONFIDENCE) -> list[float]:
    """Wilson's score interval [lo, hi] for a share of ``successes`` of ``n`` (NaN for n = 0)."""
    if n == 0:
        return [float("nan"), float("nan")]
    ci = stats.binomtest(int(successes), int(n)).proportion_ci(confidence, method="wilson")
    return [float(ci.low), float(ci.high)]


def bootstrap_interval(x: np.ndarray, statistic=np.median, confidence: float = CONFIDENCE,
                       resamples: int = RESAMPLES, seed: int = SEED,
                       method: str = "percentile") -> list[float]:
    """The bootstrap interval [lo, hi] over runs of ``statistic`` (``scipy.stats.bootstrap``,
    ``method`` percentile by default; BCa is the other choice). Values inf (a run not solved)
    are resampled as a number above every finite one; a bound above the largest finite value
    is inf. Fewer than two runs: [NaN, NaN]; all runs equal: [x, x]."""
    x = np.asarray(x, np.float64)
    if x.size < 2:
        return [float("nan"), float("nan")]
    finite = x[np.isfinite(x)]
    top = float(finite.max()) if finite.size else 0.0
    if finite.size == 0 or np.all(x == x[0]):
        value = float(statistic(x))
        return [value, value]
    above = 1e9 * (abs(top) + 1.0)
    res = stats.bootstrap((np.where(np.isfinite(x), x, above),), statistic, n_resamples=resamples,
                          confidence_level=confidence, method=method, rng=seed)
    bounds = (float(res.confidence_interval.low), float(res.confidence_interval.high))
    return [b if b <= top else float("inf") for b in bounds]
