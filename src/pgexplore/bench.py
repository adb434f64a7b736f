"""Benchmarks: the JAX engine side by side with the plain-NumPy reference, in one run.

Workloads (issue "Performance"): (a) REINFORCE (4.10) on crossroads depth 20, R = 100, H = 200,
2000 episodes; (b) the same at R = 1, 10, 1000; (c) Algorithm 5 on crossroads depth 20, 10 runs,
the settings ``reproduce`` uses; (d) a random MDP with 10,000 states and 10 actions, R = 10;
(e) ``pgexplore reproduce --quick`` end to end. The engine rows time ``pgexplore.algorithms``
with exact per-episode metrics off (pure sampling + estimate + update); compile seconds are the
first call's extra time. The reference is ``pgexplore.reference`` (scalar loops, each episode's
policy table computed once, inverse-CDF sampling) timed on a slice of the same work.
"""

from __future__ import annotations

import dataclasses
import resource
import time

import numpy as np

from pgexplore import reference


def _peak_mb() -> float:
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0


def engine_reinforce(runs: int, episodes: int, horizon: int = 200, depth: int = 20) -> dict:
    """Workloads (a)/(b): Algorithm 1 with REINFORCE, exact metrics off."""
    from pgexplore.algorithms import RunConfig, prepare
    from pgexplore.algorithms.driver import advance, initial_states, run_keys

    cfg = RunConfig(mdp=f"crossroads:depth={depth}", algorithm="pg", sampling="uniform",
                    runs=runs, episodes=episodes, horizon=horizon, checkpoint_every=episodes)
    program = prepare(cfg)
    program = dataclasses.replace(program, static=dataclasses.replace(program.static, track=False))
    keys = run_keys(0, range(runs))
    t0 = time.perf_counter()
    states, _ = advance(program, initial_states(program, runs), keys, 0, min(episodes, 10))
    states.theta.block_until_ready()
    first = time.perf_counter() - t0
    t0 = time.perf_counter()
    states, _ = advance(program, initial_states(program, runs), keys, 0, episodes)
    states.theta.block_until_ready()
    wall = time.perf_counter() - t0
    steps = float(np.asarray(states.counters.steps).sum())
    return {"workload": f"reinforce R={runs}", "runs": runs, "episodes": episodes,
            "env_steps": steps, "seconds": wall, "steps_per_s": steps / wall,
            "episodes_per_s": runs * episodes / wall, "compile_s": max(first - wall * 10 / episodes, 0.0),
            "peak_mb": _peak_mb()}


def reference_reinforce(runs: int, episodes: int, horizon: int = 200, depth: int = 20,
                        alpha: float = 50.0, seed: int = 0) -> dict:
    """The NumPy reference doing the same per-episode work (a slice of it, timed)."""
    from pgexplore.mdp.io import load_mdp
    from pgexplore.sampling.tables import exact_cdf

    m = load_mdp(f"crossroads:depth={depth}")
    P_cdf = exact_cdf(m.P).astype(np.float32)
    r = m.r.astype(np.float32)
    term = m.terminal
    g = float(m.gamma)
    rng = np.random.default_rng(seed)
    S, A = m.n_states, m.n_actions
    steps = 0
    t0 = time.perf_counter()
    for _ in range(runs):
        theta = np.zeros((S, A))
        for k in range(episodes):
            z = theta - theta.max(axis=1, keepdims=True)
            pi = np.exp(z) / np.exp(z).sum(axis=1, keepdims=True)
            pi_cdf = np.cumsum(pi, axis=1).astype(np.float32)
            s0 = int(rng.integers(S - 1))
            u = rng.random((2, horizon), dtype=np.float32)
            states, actions, rewards, n, _, _ = reference.rollout(P_cdf, r, term, pi_cdf, s0, u[0], u[1])
            steps += n
            alpha_k = alpha / (np.sqrt(k + 3) * np.log2(k + 3))
            theta += alpha_k * reference.reinforce_gradient(states, actions, rewards, pi, g, 1.0,
                                                            horizon, 0.0)
    wall = time.perf_counter() - t0
    return {"workload": f"reference R={runs}", "runs": runs, "episodes": episodes,
            "env_steps": float(steps), "seconds": wall, "steps_per_s": steps / wall,
            "episodes_per_s": runs * episodes / wall, "compile_s": 0.0, "peak_mb": _peak_mb()}


def engine_explore(runs: int = 10, quick: bool = False) -> dict:
    """Workload (c): Algorithm 5 on crossroads depth 20 as ``reproduce`` runs it (metrics on)."""
    from pgexplore.algorithms import run
    from pgexplore.experiments.chapter6 import explore20

    cfg = explore20.resolved(quick).replace(runs=runs)
    t0 = time.perf_counter()
    _, states, _ = run(cfg)
    wall = time.perf_counter() - t0
    steps = float(np.asarray(states.counters.steps).sum())
    return {"workload": f"explore depth 20 R={runs}", "runs": runs, "episodes": cfg.episodes,
            "env_steps": steps, "seconds": wall, "steps_per_s": steps / wall,
            "episodes_per_s": runs * cfg.episodes / wall, "compile_s": float("nan"),
            "peak_mb": _peak_mb()}


def random_large() -> dict:
    """Workload (d): 10,000 states x 10 actions needs a dense P of 7.5 GiB in float64: refused."""
    from pgexplore.errors import PgexploreError
    from pgexplore.mdp.io import load_mdp

    try:
        load_mdp("random:n_states=10000,n_actions=10,branching=5")
        note = "built"
    except PgexploreError as exc:
        note = f"not supported: {exc}"
    return {"workload": "random 10000x10 R=10", "note": note}


def reproduce_quick() -> dict:
    """Workload (e): ``pgexplore reproduce --quick`` end to end, in a fresh process."""
    import subprocess
    import sys
    import tempfile

    out = tempfile.mkdtemp()
    t0 = time.perf_counter()
    proc = subprocess.run([sys.executable, "-m", "pgexplore", "reproduce", "--quick", "--out", out],
                          capture_output=True, text=True)
    wall = time.perf_counter() - t0
    return {"workload": "reproduce --quick", "seconds": wall, "rc": proc.returncode}


def run_all(quick: bool = False) -> list[dict]:
    """All workloads; ``quick`` shrinks the engine rows and skips (e)."""
    eps = 200 if quick else 2000
    rows = []
    for R in ((1, 10, 100) if quick else (1, 10, 100, 1000)):
        rows.append(engine_reinforce(R, eps))
    ref = reference_reinforce(2, 20 if quick else 50)
    rows.append(ref)
    for row in rows[:-1]:
        row["ratio_to_reference"] = row["steps_per_s"] / ref["steps_per_s"]
    rows.append(engine_explore(10, quick))
    rows.append(random_large())
    if not quick:
        rows.append(reproduce_quick())
    return rows
