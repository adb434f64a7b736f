"""The engine rows: REINFORCE at R = 1 ... 1000, the 10,000-state random MDP, Algorithm 5, and
the cold compile of each program."""

from __future__ import annotations

import json
import subprocess
import sys
import time

import numpy as np

from pgexplore.speed.common import RANDOM_GAMMA, RANDOM_LARGE, _peak_mb, _row, _spread_note, _timed_engine
from pgexplore.speed.end_to_end import _cold_env
from pgexplore.speed.plain import _lists, reference_reinforce


def engine_reinforce(runs: int, episodes: int, horizon: int = 200, depth: int = 20) -> dict:
    """Workloads (a)/(b): Algorithm 1 with REINFORCE, exact metrics off."""
    from pgexplore.algorithms import RunConfig, prepare

    cfg = RunConfig(mdp=f"crossroads:depth={depth}", algorithm="pg", sampling="uniform",
                    runs=runs, episodes=episodes, horizon=horizon, checkpoint_every=episodes,
                    metrics=False)
    program = prepare(cfg)
    compile_s, wall, median, steps = _timed_engine(program, runs, episodes)
    return _row(f"reinforce R={runs}", runs, episodes, steps, wall, compile_s=compile_s,
                peak_mb=_peak_mb(), note=_spread_note(steps, median))


def random_large(runs: int = 10, episodes: int = 1000, horizon: int = 200,
                 ref_episodes: int = 20) -> dict:
    """Workload (d) in this process: engine on sparse tables, then the reference's slice."""
    from pgexplore.algorithms import RunConfig
    from pgexplore.engine.program import prepare_tables
    from pgexplore.envs.random_mdp import random_successors
    from pgexplore.sampling.tables import sparse_env_tables

    succ, prob, r = random_successors(**RANDOM_LARGE)
    S = succ.shape[0]
    env = sparse_env_tables(succ, prob, r, np.zeros(S, bool), np.full(S, 1.0 / S), RANDOM_GAMMA)
    spec = ",".join(f"{k}={v}" for k, v in RANDOM_LARGE.items())
    cfg = RunConfig(mdp=f"random:{spec}", algorithm="pg", sampling="uniform", runs=runs,
                    episodes=episodes, horizon=horizon, checkpoint_every=episodes)
    compile_s, wall, median, steps = _timed_engine(prepare_tables(cfg, env, RANDOM_GAMMA), runs,
                                                   episodes)
    row = _row(f"random {S}x{r.shape[1]} R={runs}", runs, episodes, steps, wall,
               compile_s=compile_s, peak_mb=_peak_mb(), note=_spread_note(steps, median))
    ref = reference_reinforce(*_lists(env, RANDOM_GAMMA), 1, ref_episodes, horizon,
                              "reference random R=1")
    row["ratio_to_reference"] = row["steps_per_s"] / ref["steps_per_s"]
    return {"engine": row, "reference": ref}


def random_large_subprocess() -> list[dict]:
    """Workload (d) in a fresh process, so that its peak memory is its own."""
    code = "import json, pgexplore.speed as b; print(json.dumps(b.random_large()))"
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    if proc.returncode:
        return [{"workload": "random 10000x10 R=10", "note": f"failed: {proc.stderr[-300:]}"}]
    out = json.loads(proc.stdout.strip().splitlines()[-1])
    return [out["engine"], out["reference"]]


def engine_explore(runs: int = 10, quick: bool = False) -> dict:
    """Workload (c): Algorithm 5 on crossroads depth 20 as ``reproduce`` runs it (metrics on)."""
    from pgexplore.algorithms import run
    from pgexplore.experiments.chapter6 import explore20

    cfg = explore20.resolved(quick).replace(runs=runs)
    t0 = time.perf_counter()
    _, states, _ = run(cfg)
    wall = time.perf_counter() - t0
    steps = float(np.asarray(states.own.counters.steps).sum())
    return _row(f"explore depth 20 R={runs}", runs, cfg.episodes, steps, wall,
                compile_s=float("nan"), peak_mb=_peak_mb())


_COMPILE_PROBE = """
import json, sys, time
from pgexplore.runtime import configure, enable_compilation_cache
configure()
enable_compilation_cache()
from pgexplore.algorithms import RunConfig, prepare
from pgexplore.engine.driver import advance, initial_states, run_keys
cfg = RunConfig(mdp="crossroads:depth=20", algorithm=sys.argv[1], sampling="uniform", runs=100,
                episodes=1000, checkpoint_every=1000)
if sys.argv[1] == "explore":
    cfg = cfg.replace(episodes=4000, checkpoint_every=1000)
program = prepare(cfg)
states, keys = initial_states(program, 100), run_keys(0, range(100))
t0 = time.perf_counter()
advance(program, states, keys, 0, 1000)
first = time.perf_counter() - t0
t0 = time.perf_counter()
advance(program, states, keys, 0, 1000)
print(json.dumps(first - (time.perf_counter() - t0)))
"""


def compile_times() -> list[dict]:
    """Compile seconds of one 1000-episode chunk per algorithm (R = 100, metrics on), in fresh
    processes: cold (empty on-disk cache), then again with the cache the first one filled."""
    rows = []
    for algorithm in ("pg", "phased", "explore"):
        env = _cold_env()
        out = []
        for _ in range(2):
            proc = subprocess.run([sys.executable, "-c", _COMPILE_PROBE, algorithm], env=env,
                                  capture_output=True, text=True)
            out.append(float(proc.stdout.strip().splitlines()[-1]) if proc.returncode == 0
                       else float("nan"))
        rows.append({"workload": f"compile {algorithm}", "compile_s": out[0],
                     "note": f"cached: {out[1]:.2f} s"})
    return rows
