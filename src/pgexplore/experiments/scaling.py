"""DeepSea's scaling (``pgexplore benchmark --scaling``): how each method's cost of exploration
grows with the size N, from the benchmark table's per-run measures.

Three measures of a run (``experiments.measures``), each in calls to the real model:

- ``first_solve``: the first call whose episode's policy has err <= 0.1 V*(s0);
- ``solve``: calls to solve, the first call after which every episode is solved;
- ``bsuite``: bsuite's learning time (``measures.bsuite_learning``), on the deterministic
  DeepSea only: bsuite's bad episode is a move left on the diagonal, which the stochastic
  variant's returns do not show (its moves slip and its rewards are noisy), and the runs
  record no actions.

Per (method, family, setting) and size: the median over runs and its 95% percentile-bootstrap
interval (``measures.bootstrap_interval``). The growth is the slope b of the least-squares
line log median = a + b log N over the sizes N >= ``FIT_FROM`` (the issue's 20..100), with a
95% percentile-bootstrap interval: runs resampled within each size (``measures.RESAMPLES``
resamples, seed ``measures.SEED``) and the slope refitted on each resample's medians. A size
whose median is not reached (most runs never get there within the budget) is left out of the
fit and named in ``unreached``; the slope is then that of the sizes below it (a lower bound on
the growth above them). A resample whose median at a fitted size is not reached has slope inf,
so an upper bound only such resamples reach reads inf.

The reference lines: 2^N, bsuite's dithering baseline (a uniformly random agent reaches the
treasure once in 2^N episodes), and N(N + 1), the reachable (cell, action) pairs an optimistic
agent that tries pair by pair must visit (slope 2).
"""

from __future__ import annotations

import numpy as np

from pgexplore.experiments import measures
from pgexplore.experiments.matrix_table import size_of

FAMILIES = ("deepsea", "deepsea-stochastic")
MEASURES = {"first_solve": ("calls_to_first_solve_runs", "calls to first solve"),
            "solve": ("calls_to_solve_runs", "calls to solve"),
            "bsuite": ("bsuite_learning_runs", "bsuite's learning time (< 80% bad episodes)")}
FIT_FROM = 20


def growth(sizes: list[int], runs: list[np.ndarray], fit_from: int = FIT_FROM,
           resamples: int = measures.RESAMPLES, seed: int = measures.SEED) -> dict:
    """The slope of log median(runs) against log N over the sizes >= ``fit_from`` whose median
    is reached: {"slope", "slope_ci95", "fit_sizes", "unreached"} (slope NaN with fewer than
    two such sizes). ``runs[i]``: the measure of each run at ``sizes[i]`` (inf: not reached)."""
    fit = [(n, np.asarray(r, np.float64)) for n, r in zip(sizes, runs, strict=True)
           if n >= fit_from]
    unreached = [n for n, r in fit if not np.isfinite(np.median(r))]
    fit = [(n, r) for n, r in fit if n not in unreached]
    out = {"fit_sizes": [n for n, _ in fit], "unreached": unreached}
    if len(fit) < 2:
        return {**out, "slope": float("nan"), "slope_ci95": [float("nan")] * 2}
    x = np.log([n for n, _ in fit])
    x = x - x.mean()
    point = float(x @ np.log([np.median(r) for _, r in fit]) / (x @ x))
    rng = np.random.default_rng(seed)
    med = np.stack([np.median(r[rng.integers(0, r.size, (resamples, r.size))], axis=1)
                    for _, r in fit], axis=1)                       # (resamples, sizes)
    with np.errstate(invalid="ignore"):
        slopes = np.where(np.isfinite(med).all(axis=1),
                          np.log(np.where(np.isfinite(med), med, 1.0)) @ x / (x @ x), np.inf)
    slopes.sort()
    tail = (1 - measures.CONFIDENCE) / 2
    lo, hi = slopes[int(np.floor(tail * resamples))], slopes[int(np.ceil((1 - tail) * resamples)) - 1]
    return {**out, "slope": point, "slope_ci95": [float(lo), float(hi)]}


def scaling_table(table: list[dict]) -> list[dict]:
    """One entry per (method, family, setting) of the DeepSea families: its sizes, runs and
    walls per size, and per measure (``MEASURES``) the median per size with its 95% interval
    and the growth (``growth``). Table rows without per-run measures (written before they
    were kept) are left out."""
    keyed: dict[tuple, list[dict]] = {}
    for r in table:
        if r["family"] in FAMILIES and "calls_to_solve_runs" in r:
            keyed.setdefault((r["algorithm"], r["family"], r.get("setting", "discounted")),
                             []).append(r)
    out = []
    for (algorithm, family, setting), rows in keyed.items():
        rows = sorted(rows, key=lambda r: size_of(r["mdp"]))
        sizes = [size_of(r["mdp"]) for r in rows]
        entry = {"algorithm": algorithm, "family": family, "setting": setting, "sizes": sizes,
                 "runs": [r["runs"] for r in rows], "budget": [r["budget"] for r in rows],
                 "wall_s": [r["wall_s"] for r in rows], "measures": {}}
        for name, (key, _) in MEASURES.items():
            if key not in rows[0]:
                continue
            runs = [np.asarray(r[key], np.float64) for r in rows]
            entry["measures"][name] = {
                "median": [float(np.median(x)) for x in runs],
                "ci95": [measures.bootstrap_interval(x, np.median) for x in runs],
                **growth(sizes, runs)}
        out.append(entry)
    return out
