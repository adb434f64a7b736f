"""Benchmarks: the JAX engine side by side with the plain-NumPy reference and a careful
plain-Python loop, in one run.

Workloads (issue "Performance"): (a) REINFORCE (4.10) on crossroads depth 20, R = 100, H = 200,
2000 episodes; (b) the same at R = 1, 10, 1000; (c) Algorithm 5 on crossroads depth 20, 10 runs,
the settings ``reproduce`` uses; (d) a random MDP with 10,000 states, 10 actions and 5
successors per pair, R = 10, in its own process (so its peak memory is its own); (e)
``pgexplore reproduce --quick`` end to end; and ``pgexplore run`` end to end on 100 runs x
20,000 episodes of crossroads depth 20 with uniform resets (process start, compilation,
exact per-episode metrics and result files included).

Engine rows (a), (b), (d) time ``pgexplore.algorithms`` with exact per-episode metrics off
(sampling + estimate + update): a first call compiles, a second identical call (same initial
states, built before both) is timed, and compile seconds are the difference. The reference is
``pgexplore.reference`` (scalar loops, each episode's policy table computed once, inverse-CDF
sampling over successor lists) doing the same per-episode work on the same MDP, timed on a
slice of it; ratios compare steps/s.

``plain_python`` is the loop a careful user writes without NumPy: lists of floats,
``random.random``, each visited state's softmax row computed when needed (6-13 times faster
than NumPy on scalars), the same reset, horizon and terminal states; its ratio column is
``ratio_to_plain``. The scaling rows (``scaling``) run ``pgexplore run SPEC --runs 10
--episodes 2000`` (Algorithm 1 from s0, default options) in fresh processes, from 22 to
100,002 states, with and without the exact metrics, next to the plain loop on each MDP.
"""

from __future__ import annotations

import json
import math
import os
import random
import resource
import subprocess
import sys
import tempfile
import time

import numpy as np

from pgexplore import reference

RANDOM_LARGE = {"n_states": 10_000, "n_actions": 10, "branching": 5, "seed": 0}
RANDOM_GAMMA = 0.9


def _peak_mb() -> float:
    """Peak resident memory of this process in MB: Linux's VmHWM, which (unlike ru_maxrss)
    starts afresh at exec, so a child process reports its own peak, not its parent's."""
    try:
        with open("/proc/self/status") as f:
            for line in f:
                if line.startswith("VmHWM:"):
                    return int(line.split()[1]) / 1024.0
    except OSError:
        pass
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0


def _row(workload: str, runs: int, episodes: int, steps: float, wall: float, **extra) -> dict:
    return {"workload": workload, "runs": runs, "episodes": episodes, "env_steps": float(steps),
            "seconds": wall, "steps_per_s": steps / wall, "episodes_per_s": runs * episodes / wall,
            **extra}


TIMED_CALLS = 3


def _timed_engine(program, runs: int, episodes: int) -> tuple[float, float, float, float]:
    """(compile seconds, run seconds, median run seconds, env steps) of ``episodes`` episodes
    in one chunk: the best of TIMED_CALLS identical calls after the compiling one (a single
    call varied by up to 8% between invocations at R = 100)."""
    import jax

    from pgexplore.algorithms.driver import advance, initial_states, run_keys

    keys = run_keys(0, range(runs))
    # Built once, outside both calls (the engine does not consume its input states), so that
    # the first call's extra time is the chunk's compilation, as in ``compile_times``.
    start = initial_states(program, runs)
    jax.block_until_ready(start)

    def once() -> tuple[float, object]:
        t0 = time.perf_counter()
        states, _ = advance(program, start, keys, 0, episodes)
        states.theta.block_until_ready()
        return time.perf_counter() - t0, states

    first, _ = once()       # compiles the chunk (same shapes as the timed calls)
    calls = [once() for _ in range(TIMED_CALLS)]
    walls = sorted(c[0] for c in calls)
    steps = float(np.asarray(calls[0][1].counters.steps).sum())
    return max(first - walls[0], 0.0), walls[0], walls[len(walls) // 2], steps


def _spread_note(steps: float, median: float) -> str:
    return f"best of {TIMED_CALLS} calls; median {steps / median:.3g} steps/s"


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


def reference_reinforce(succ, cdf, r, terminal, gamma: float, runs: int, episodes: int,
                        horizon: int, workload: str, alpha: float = 50.0, seed: int = 0) -> dict:
    """The NumPy reference: Algorithm 1 with REINFORCE, uniform resets, practical steps.

    succ, cdf: (S, A, K) successor lists and their float32 CDFs; r (S, A); terminal (S,).
    """
    rng = np.random.default_rng(seed)
    S, A = r.shape
    steps = 0
    t0 = time.perf_counter()
    for _ in range(runs):
        theta = np.zeros((S, A))
        for k in range(episodes):
            z = np.exp(theta - theta.max(axis=1, keepdims=True))
            pi = z / z.sum(axis=1, keepdims=True)
            pi_cdf = np.cumsum(pi, axis=1).astype(np.float32)
            s0 = int(rng.integers(S))
            u = rng.random((2, horizon), dtype=np.float32)
            states, actions, rewards, n, _, _ = reference.rollout(cdf, r, terminal, pi_cdf, s0,
                                                                  u[0], u[1], succ=succ)
            steps += n
            alpha_k = alpha / (np.sqrt(k + 3) * np.log2(k + 3))
            theta += alpha_k * reference.reinforce_gradient(states, actions, rewards, pi, gamma,
                                                            1.0, horizon, 0.0)
    wall = time.perf_counter() - t0
    return _row(workload, runs, episodes, steps, wall, compile_s=0.0, peak_mb=_peak_mb())


def plain_python(succ, cdf, r, terminal, gamma: float, episodes: int, horizon: int,
                 start: int | None, workload: str, alpha: float = 50.0, seed: int = 0,
                 max_seconds: float = 3.0) -> dict:
    """Algorithm 1 with REINFORCE (4.10) in plain Python: reset to ``start`` (None: uniform),
    at most ``horizon`` steps, stop at a terminal state, alpha^k = alpha / (sqrt(k+3) log2(k+3)).
    Timed over at most ``episodes`` episodes or ``max_seconds``, whichever ends first."""
    S, A = len(r), len(r[0])
    succ = [[list(dict.fromkeys(row)) for row in srow] for srow in np.asarray(succ).tolist()]
    cum = [[row[:len(succ[s][a])] for a, row in enumerate(crow)]
           for s, crow in enumerate(np.asarray(cdf, np.float64).tolist())]
    rew = np.asarray(r, np.float64).tolist()
    term = np.asarray(terminal, bool).tolist()
    rand = random.Random(seed).random
    theta = [[0.0] * A for _ in range(S)]
    steps, done = 0, 0
    t0 = time.perf_counter()
    for k in range(episodes):
        s = int(rand() * S) if start is None else start
        path = []
        for _ in range(horizon):
            if term[s]:
                break
            row = theta[s]
            m = max(row)
            e = [math.exp(x - m) for x in row]
            z = sum(e)
            p = [x / z for x in e]
            u, a, acc = rand(), 0, p[0]
            while u >= acc and a < A - 1:
                a += 1
                acc += p[a]
            path.append((s, a, p))
            nxt = succ[s][a]
            if len(nxt) == 1:
                s_next = nxt[0]
            else:
                u, c, i = rand(), cum[s][a], 0
                while u >= c[i] and i < len(nxt) - 1:
                    i += 1
                s_next = nxt[i]
            rw = rew[s][a]
            path[-1] = (s, a, p, rw)
            s = s_next
        steps += len(path)
        step = alpha / (math.sqrt(k + 3.0) * math.log2(k + 3.0))
        G = 0.0
        for t in range(len(path) - 1, -1, -1):
            s_t, a_t, p, rw = path[t]
            G = rw + gamma * G
            w = step * gamma**t * (1.0 - gamma) * G
            if w:
                row = theta[s_t]
                for b in range(A):
                    row[b] -= w * p[b]
                row[a_t] += w
        done += 1
        if time.perf_counter() - t0 > max_seconds:
            break
    wall = time.perf_counter() - t0
    return _row(workload, 1, done, steps, wall, compile_s=0.0, peak_mb=_peak_mb())


def _lists(env, gamma: float):
    """(succ, cdf, r, terminal, gamma) of the engine's tables, as NumPy for the reference."""
    return (np.asarray(env.succ), np.asarray(env.succ_cdf), np.asarray(env.r),
            np.asarray(env.terminal), float(gamma))


def crossroads_lists(depth: int = 20):
    """(succ, cdf, r, terminal, gamma) of crossroads traps for the reference."""
    from pgexplore.mdp.io import load_mdp
    from pgexplore.sampling.tables import env_tables

    m = load_mdp(f"crossroads:depth={depth}")
    return _lists(env_tables(m), m.gamma)


def random_large(runs: int = 10, episodes: int = 1000, horizon: int = 200,
                 ref_episodes: int = 20) -> dict:
    """Workload (d) in this process: engine on sparse tables, then the reference's slice."""
    from pgexplore.algorithms import RunConfig
    from pgexplore.algorithms.driver import prepare_tables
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
    code = "import json, pgexplore.bench as b; print(json.dumps(b.random_large()))"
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
    steps = float(np.asarray(states.counters.steps).sum())
    return _row(f"explore depth 20 R={runs}", runs, cfg.episodes, steps, wall,
                compile_s=float("nan"), peak_mb=_peak_mb())


# The scaling rows: Algorithm 1 from s0, 10 runs x 2000 episodes, default options.
SCALING = ("crossroads:depth=20", "crossroads:depth=100", "crossroads:depth=1000",
           "crossroads:depth=10000", "taxi", "deepsea:size=20", "random-sparse:n_states=2000",
           "random-sparse:n_states=20000", "random-sparse:n_states=100000")

_MEASURED_CLI = """
import atexit, sys
def peak():
    with open('/proc/self/status') as f:
        for line in f:
            if line.startswith('VmHWM:'):
                print('PEAK_MB', int(line.split()[1]) / 1024.0, file=sys.stderr)
atexit.register(peak)
sys.argv = ['pgexplore', *sys.argv[1:]]
from pgexplore.cli import console_main
console_main()
"""


def _cli_run(spec: str, *options: str, runs: int = 10, episodes: int = 2000) -> dict:
    """``pgexplore run SPEC`` in a fresh process (empty compilation cache): wall seconds, the
    loop's seconds (manifest), decision epochs, peak memory (the child's own VmHWM)."""
    out = tempfile.mkdtemp()
    cmd = [sys.executable, "-c", _MEASURED_CLI, "run", spec, "--runs", str(runs), "--episodes",
           str(episodes), "--out", out, *options]
    t0 = time.perf_counter()
    proc = subprocess.run(cmd, capture_output=True, text=True, env=_cold_env())
    wall = time.perf_counter() - t0
    if proc.returncode:
        return {"failed": proc.stderr[-300:]}
    peak = [float(line.split()[1]) for line in proc.stderr.splitlines() if line.startswith("PEAK_MB")]
    with open(f"{out}/summary.json") as f:
        summary = json.load(f)
    with open(f"{out}/manifest.json") as f:
        loop = json.load(f)["seconds"]
    return {"wall": wall, "loop": loop, "steps": float(sum(summary["decision_epochs"])),
            "peak_mb": peak[-1] if peak else float("nan"), "metrics": summary["metrics"]}


# Rows whose run takes less than this get PAIRS alternating pairs (with, without metrics) and
# the medians: on this 2-core machine one cold 10 x 2,000 taxi run took 6.4-8.5 s, and one
# pair's share moved from -0.08 to 0.31 (DeepSea 20), the noise as large as the share.
SHORT_RUN_S, PAIRS = 30.0, 3


def _paired_runs(spec: str) -> tuple[dict, dict]:
    """(with metrics, ``--no-metrics``) CLI runs of ``spec``, alternating; a short row gets
    PAIRS pairs and each side its median wall and loop seconds."""
    def median(runs: list[dict]) -> dict:
        return {**runs[0], **{k: float(np.median([r[k] for r in runs]))
                              for k in ("wall", "loop", "peak_mb")}, "pairs": len(runs)}

    ons, offs = [], []
    for _ in range(PAIRS):
        ons.append(_cli_run(spec))
        offs.append(_cli_run(spec, "--no-metrics"))
        failed = [r for r in (ons[-1], offs[-1]) if "failed" in r]
        if failed:
            return failed[0], failed[0]
        if ons[0]["wall"] >= SHORT_RUN_S:
            break
    return median(ons), median(offs)


def scaling(specs: tuple[str, ...] = SCALING) -> list[dict]:
    """One row per MDP: end-to-end wall, steps/s, peak memory, the metrics' share of the
    loop's time and of the wall (with against ``--no-metrics``; medians of alternating pairs
    on short rows, ``_paired_runs``), and the ratio to the plain-Python loop."""
    from pgexplore.algorithms.schedules import practical_horizon
    from pgexplore.mdp.io import load_mdp
    from pgexplore.mdp.sparse import SparseMDP
    from pgexplore.sampling.tables import env_tables, sparse_env_tables

    rows = []
    for spec in specs:
        on, off = _paired_runs(spec)
        if "failed" in on or "failed" in off:
            failed = on.get("failed") or off.get("failed")
            rows.append({"workload": f"scaling {spec}", "note": f"failed: {failed}"})
            continue
        mdp = load_mdp(spec)
        g = mdp.gamma
        env = (sparse_env_tables(mdp.succ, mdp.prob, mdp.r, mdp.terminal, mdp.start, g)
               if isinstance(mdp, SparseMDP) else env_tables(mdp, g))
        start = int(np.argmax(np.asarray(mdp.start)))
        plain = plain_python(*_lists(env, g), episodes=2000, horizon=practical_horizon(g),
                             start=start, workload="plain")
        share = max(on["loop"] - off["loop"], 0.0) / on["loop"]
        row = _row(f"scaling {spec}", 10, 2000, on["steps"], on["wall"], compile_s=float("nan"),
                   peak_mb=on["peak_mb"], states=mdp.n_states, metrics_share=share,
                   metrics_share_wall=max(on["wall"] - off["wall"], 0.0) / on["wall"],
                   ratio_to_plain=(on["steps"] / on["wall"]) / plain["steps_per_s"],
                   note=(f"metrics {on['metrics']['mode']} every {on['metrics']['every']}; "
                         f"--no-metrics {off['wall']:.1f} s; median of {on['pairs']} pairs; "
                         f"plain {plain['steps_per_s']:.3g} steps/s"))
        rows.append(row)
    return rows


def scaling_plot(rows: list[dict], path: str) -> str:
    """Log-log plot of end-to-end seconds and peak memory against the number of states."""
    from pgexplore.plots.figures import COLORS, plt

    pts = sorted((r["states"], r["seconds"], r["peak_mb"], r["workload"]) for r in rows if "states" in r)
    fig, axes = plt.subplots(1, 2, figsize=(10, 3.4))
    for ax, i, label in ((axes[0], 1, "seconds, end to end"), (axes[1], 2, "peak memory (MB)")):
        for family, marker in (("crossroads", "o"), ("random-sparse", "s"), ("taxi", "^"), ("deepsea", "v")):
            sel = [p for p in pts if family in p[3]]
            if sel:
                ax.plot([p[0] for p in sel], [p[i] for p in sel], marker=marker, label=family,
                        color=COLORS[len(ax.lines) % 7])
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.set_xlabel("states S")
        ax.set_ylabel(label)
    axes[0].legend(loc="upper left")
    fig.suptitle("pgexplore run, Algorithm 1 from s0, 10 runs x 2000 episodes, default options")
    fig.tight_layout()
    fig.savefig(path, bbox_inches="tight")
    plt.close(fig)
    return path


def _cold_env() -> dict:
    """Environment for a child process with an empty on-disk compilation cache."""
    return {**os.environ, "PGEXPLORE_CACHE_DIR": tempfile.mkdtemp()}


def run_end_to_end(runs: int = 100, episodes: int = 20_000) -> dict:
    """``pgexplore run`` on crossroads depth 20, uniform resets, default schedules (H = 63),
    timed as a fresh process: start-up, compilation, metrics and files included."""
    out = tempfile.mkdtemp()
    cmd = [sys.executable, "-m", "pgexplore", "run", "crossroads:depth=20", "--sampling", "uniform",
           "--runs", str(runs), "--episodes", str(episodes), "--out", out]
    t0 = time.perf_counter()
    proc = subprocess.run(cmd, capture_output=True, text=True, env=_cold_env())
    wall = time.perf_counter() - t0
    if proc.returncode:
        return {"workload": "pgexplore run", "note": f"failed: {proc.stderr[-300:]}"}
    with open(f"{out}/summary.json") as f:
        steps = float(sum(json.load(f)["decision_epochs"]))
    return _row(f"pgexplore run R={runs} x {episodes}", runs, episodes, steps, wall,
                compile_s=float("nan"), peak_mb=float("nan"))


_COMPILE_PROBE = """
import json, sys, time
from pgexplore.runtime import configure, enable_compilation_cache
configure()
enable_compilation_cache()
from pgexplore.algorithms import RunConfig, prepare
from pgexplore.algorithms.driver import advance, initial_states, run_keys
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


def reproduce_quick() -> dict:
    """Workload (e): ``pgexplore reproduce --quick`` end to end, in a fresh process."""
    out = tempfile.mkdtemp()
    t0 = time.perf_counter()
    proc = subprocess.run([sys.executable, "-m", "pgexplore", "reproduce", "--quick", "--out", out],
                          capture_output=True, text=True, env=_cold_env())
    wall = time.perf_counter() - t0
    return {"workload": "reproduce --quick", "seconds": wall, "rc": proc.returncode}


def run_all(quick: bool = False) -> list[dict]:
    """All workloads; ``quick`` shrinks the engine rows and skips (d), (e) and ``run``.

    Every compile here is cold: the on-disk cache that the command line turns on is off in
    this process, and child processes get an empty one (``compile_times`` shows both).
    """
    import jax

    jax.config.update("jax_enable_compilation_cache", False)
    eps = 200 if quick else 2000
    rows = [engine_reinforce(R, eps) for R in ((1, 10, 100) if quick else (1, 10, 100, 1000))]
    lists = crossroads_lists()
    ref = reference_reinforce(*lists, runs=2, episodes=20 if quick else 50, horizon=200,
                              workload="reference R=2")
    for row in rows:
        row["ratio_to_reference"] = row["steps_per_s"] / ref["steps_per_s"]
    rows.append(ref)
    rows.append(engine_explore(10, quick))
    if quick:
        return rows
    rows.extend(compile_times())
    rows.extend(random_large_subprocess())
    e2e = run_end_to_end()
    # The reference and the plain loop at the run's horizon (practical preset:
    # ceil(3 / (1 - gamma)) = 63) with its uniform resets.
    ref63 = reference_reinforce(*lists, runs=2, episodes=100, horizon=63, workload="reference H=63")
    plain63 = plain_python(*lists, episodes=20_000, horizon=63, start=None,
                           workload="plain Python H=63")
    if "steps_per_s" in e2e:
        e2e["ratio_to_reference"] = e2e["steps_per_s"] / ref63["steps_per_s"]
        e2e["ratio_to_plain"] = e2e["steps_per_s"] / plain63["steps_per_s"]
    rows.extend([e2e, ref63, plain63, reproduce_quick()])
    rows.extend(scaling())
    return rows
