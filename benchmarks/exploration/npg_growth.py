"""What sets optimistic-npg's cost on DeepSea as N grows (issue "Exploration at scale", item 2):
each candidate changed alone from the defaults, its first solve and calls to solve at N = 20,
30 and 50, and the log-log slope over N with a bootstrap 95% interval. A reduced study: 4 runs
a size (seed 0, the default layout), budget max(2,000, 4 N^2) episodes, the exact error of
every episode (``metrics_every = 1``; ``experiments.measures``).

    python benchmarks/exploration/npg_growth.py OUT.json
    python benchmarks/exploration/npg_growth.py --large OUT.json   # N = 70, 100 at c = 1e-5

``--large``: DeepSea 70 and 100 at ``bonus_scale`` 1e-5, 4 runs x 20,000 episodes, seed 0, the
error read every 5 episodes (first solve and calls to solve read to 5 episodes; the episodes
off the optimum counted on those points, times 5).

Slope: the least-squares slope of log(median over runs) against log N; its interval resamples
the runs within each size (2,000 resamples, seed 0, percentile). A calls-to-solve median that is
inf (most runs not staying solved by the budget's end) leaves that candidate's slope undefined.
"""

from __future__ import annotations

import sys
import time

import numpy as np

from pgexplore.runtime import configure

configure()

from pgexplore.algorithms import RunConfig, run  # noqa: E402
from pgexplore.experiments import measures  # noqa: E402
from pgexplore.experiments.store import atomic_write_json  # noqa: E402

SIZES = (20, 30, 50)
RUNS = 4
# one change at a time from the defaults (the four candidates, each both ways where
# it has two)
CANDIDATES = {
    "defaults": lambda N: {},
    "sweeps 50 (against 20)": lambda N: {"sweeps": 50},
    "sweeps N": lambda N: {"sweeps": N},
    "constant step (step_growth 1)": lambda N: {"step_growth": 1.0},
    "faster growth (step_growth 1.05)": lambda N: {"step_growth": 1.05},
    "discount 1 - 1/(3N) (against N/(N + 1))": lambda N: {"gamma": 1.0 - 1.0 / (3 * N)},
    "bonus 1e-5 (against 1e-4)": lambda N: {"bonus_scale": 1e-5},
    "bonus 1e-3": lambda N: {"bonus_scale": 1e-3},
}


def cell(N: int, options: dict) -> dict:
    episodes = max(2000, 4 * N * N)
    cfg = RunConfig(mdp=f"deepsea:size={N}", algorithm="optimistic-npg", runs=RUNS,
                    episodes=episodes, seed=0, sampling="start", metrics=True, metrics_every=1,
                    record_every=1, regret="full", **options)
    t = time.perf_counter()
    program, _, curves = run(cfg)
    wall = time.perf_counter() - t
    v = float(program.params.v_star)
    err, calls = np.asarray(curves["error"]), np.asarray(curves["calls"])
    return {"N": N, "episodes": episodes, "wall_s": round(wall, 1),
            "first_solve": [measures.calls_to_first_solve(e, c, v) for e, c in zip(err, calls, strict=True)],
            "solve": [measures.calls_to_solve(e, c, v) for e, c in zip(err, calls, strict=True)],
            "regret": [float(r) for r in curves["regret"][:, -1]]}


def slope(cells: list[dict], key: str) -> dict:
    """The log-log slope of the median of ``key`` over N, with its bootstrap interval."""
    x = np.log([c["N"] for c in cells])
    values = [np.asarray(c[key], float) for c in cells]
    if any(not np.isfinite(np.median(v)) for v in values):
        return {"slope": None, "ci95": None}
    fit = lambda meds: float(np.polyfit(x, np.log(meds), 1)[0])  # noqa: E731
    rng = np.random.default_rng(0)
    boots = []
    for _ in range(2000):
        meds = [np.median(rng.choice(v, v.size)) for v in values]
        if all(np.isfinite(meds)):
            boots.append(fit(meds))
    lo, hi = np.percentile(boots, [2.5, 97.5]) if boots else (np.nan, np.nan)
    return {"slope": fit([np.median(v) for v in values]), "ci95": [float(lo), float(hi)]}


def main(path: str) -> None:
    out = {"sizes": SIZES, "runs": RUNS, "candidates": {}}
    for name, options in CANDIDATES.items():
        cells = [cell(N, options(N)) for N in SIZES]
        out["candidates"][name] = {"cells": cells, "first_solve_slope": slope(cells, "first_solve"),
                                   "solve_slope": slope(cells, "solve")}
        row = out["candidates"][name]
        print(name, [(c["N"], np.median(c["first_solve"]), np.median(c["solve"]), c["wall_s"])
                     for c in cells], row["first_solve_slope"], row["solve_slope"], flush=True)
        atomic_write_json(path, out)


def large(path: str, bonus: float = 1e-5) -> None:
    out = {}
    for N in (70, 100):
        cfg = RunConfig(mdp=f"deepsea:size={N}", algorithm="optimistic-npg", runs=RUNS,
                        episodes=20_000, seed=0, sampling="start", metrics=True, metrics_every=5,
                        record_every=5, regret="full", bonus_scale=bonus)
        t = time.perf_counter()
        program, _, curves = run(cfg)
        wall = time.perf_counter() - t
        v = float(program.params.v_star)
        err, calls = np.asarray(curves["error"]), np.asarray(curves["calls"])
        seen = np.isfinite(err[0])
        pairs = list(zip(err[:, seen], calls[:, seen], strict=True))
        out[str(N)] = {"bonus_scale": bonus,
                       "first_solve": [measures.calls_to_first_solve(e, c, v) for e, c in pairs],
                       "solve": [measures.calls_to_solve(e, c, v) for e, c in pairs],
                       "unsolved_episodes_read_every_5": [int(np.sum(e > 0.1 * v)) * 5
                                                          for e, _ in pairs],
                       "wall_s": round(wall, 1)}
        print(N, out[str(N)], flush=True)
        atomic_write_json(path, out)


if __name__ == "__main__":
    if sys.argv[1] == "--large":
        large(sys.argv[2])
    else:
        main(sys.argv[1])
