"""Rows for every command at scale: ``run`` and ``solve`` on DeepSea from 101 to 40,001 states
in fresh processes (wall and peak memory), and the per-episode cost of the model-based
planners at 2,501 and 10,001 states.

The ``run`` rows are the targets of the issue "Every command at scale": DeepSea 50 against
DeepSea 10 at 4 runs x 20 episodes without metrics (the fixed cost: building, solving,
compiling), DeepSea 100 at 4 x 5,000 with metrics every 25 episodes, DeepSea 200 at 4 x 2,000
with the default metric plan. Each is one cold process (an empty compilation cache), timed
whole.
"""

from __future__ import annotations

import subprocess
import sys
import tempfile
import time

import numpy as np

from pgexplore.speed.common import _row, _timed_engine
from pgexplore.speed.end_to_end import _MEASURED_CLI, PAIRS, _cold_env

# (spec, runs, episodes, options) of the ``run`` rows.
RUNS = (("deepsea:size=10", 4, 20, ("--no-metrics",)),
        ("deepsea:size=50", 4, 20, ("--no-metrics",)),
        ("deepsea:size=100", 4, 5000, ("--metrics-every", "25")),
        ("deepsea:size=200", 4, 2000, ()))
# The planners' rows: runs and timed episodes per call (one chunk).
PLANNERS = ("ucbvi", "optimistic-npg", "psrl", "rlsvi")
PLANNER_SIZES = (50, 100)
PLANNER_RUNS, PLANNER_EPISODES = 10, 50


def _measured(*args: str) -> tuple[float, float, str]:
    """(wall seconds, peak MB, stderr tail) of ``pgexplore ARGS`` in a fresh cold process."""
    t0 = time.perf_counter()
    proc = subprocess.run([sys.executable, "-c", _MEASURED_CLI, *args], capture_output=True,
                          text=True, env=_cold_env())
    wall = time.perf_counter() - t0
    peak = [float(line.split()[1]) for line in proc.stderr.splitlines() if line.startswith("PEAK_MB")]
    return wall, (peak[-1] if peak else float("nan")), "" if proc.returncode == 0 else proc.stderr[-300:]


def _run(spec: str, runs: int, episodes: int, options: tuple[str, ...]) -> tuple[float, float, str]:
    return _measured("run", spec, "--algorithm", "optimistic-npg", "--runs", str(runs),
                     "--episodes", str(episodes), "--out", tempfile.mkdtemp(), "--json", *options)


def run_rows(specs=RUNS, pairs: int = PAIRS) -> list[dict]:
    """``pgexplore run SPEC --algorithm optimistic-npg`` for each row of ``specs`` (the first
    two, short and compared, alternately ``pairs`` times: their medians, as one cold run of
    5 s moved by a second between calls here), and ``pgexplore solve deepsea:size=100
    --no-coefficients``."""
    measured = {spec: [] for spec, *_ in specs}
    for _ in range(pairs):
        for spec, *rest in specs[:2]:
            measured[spec].append(_run(spec, *rest))
    for spec, *rest in specs[2:]:
        measured[spec].append(_run(spec, *rest))
    rows = []
    for spec, runs, episodes, options in specs:
        walls, peaks, failed = zip(*measured[spec], strict=True)
        failed = next((f for f in failed if f), "")
        note = (f"failed: {failed}" if failed else "one cold process" if len(walls) == 1
                else f"median of {len(walls)} cold processes, alternating with the other short row")
        rows.append(_row(f"at scale: run {spec} optimistic-npg {' '.join(options)}".strip(),
                         runs, episodes, float("nan"), float(np.median(walls)),
                         peak_mb=float(np.median(peaks)), note=note))
    wall, peak, failed = _measured("solve", "deepsea:size=100", "--no-coefficients")
    rows.append(_row("at scale: solve deepsea:size=100 --no-coefficients", 1, 1, float("nan"),
                     wall, peak_mb=peak, note=f"failed: {failed}" if failed else "one cold process"))
    return rows


def planner_rows(methods=PLANNERS, sizes=PLANNER_SIZES, runs: int = PLANNER_RUNS,
                 episodes: int = PLANNER_EPISODES, **options) -> list[dict]:
    """Seconds per episode of each model-based method on DeepSea of each size (2,501 and
    10,001 states), ``runs`` runs in one batch, no metrics: the best of the timed calls after
    the compiling one (``common._timed_engine``). ``options`` are method options."""
    from pgexplore.algorithms import RunConfig, prepare

    rows = []
    for size in sizes:
        for method in methods:
            config = RunConfig(mdp=f"deepsea:size={size}", algorithm=method, runs=runs,
                               episodes=episodes, metrics=False, **options)
            program = prepare(config)
            compile_s, wall, median, steps = _timed_engine(program, runs, episodes)
            extra = ", ".join(f"{k}={v}" for k, v in options.items())
            rows.append(_row(f"planner {method} deepsea:size={size}" + (f" {extra}" if extra else ""),
                             runs, episodes, steps, wall, compile_s=compile_s,
                             states=program.mdp.n_states,
                             ms_per_episode=1000 * wall / episodes,
                             note=f"{1000 * wall / episodes:.1f} ms per episode of {runs} runs; "
                                  f"median call {median:.2f} s"))
    return rows
