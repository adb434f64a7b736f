"""The end-to-end rows: ``pgexplore run`` and ``reproduce --quick`` in fresh processes, and the
scaling rows from 22 to 100,002 states with their plot."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import tempfile
import time

import numpy as np

from pgexplore.speed.common import _row
from pgexplore.speed.plain import _lists, plain_python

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
    from pgexplore.engine.schedule import practical_horizon
    from pgexplore.mdp.io import load_mdp
    from pgexplore.sampling.tables import env_tables

    rows = []
    for spec in specs:
        on, off = _paired_runs(spec)
        if "failed" in on or "failed" in off:
            failed = on.get("failed") or off.get("failed")
            rows.append({"workload": f"scaling {spec}", "note": f"failed: {failed}"})
            continue
        mdp = load_mdp(spec)
        g = mdp.gamma
        env = env_tables(mdp, g)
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


def _command_row(workload: str, *args: str) -> dict:
    """``pgexplore ARGS --out TMP`` in a fresh process with an empty compilation cache: wall
    seconds and the CPU seconds of the process and its children (user + system)."""
    import resource

    out = tempfile.mkdtemp()
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.perf_counter()
    proc = subprocess.run([sys.executable, "-m", "pgexplore", *args, "--out", out],
                          capture_output=True, text=True, env=_cold_env())
    wall = time.perf_counter() - t0
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    return {"workload": workload, "seconds": wall, "cpu_s": cpu, "rc": proc.returncode,
            "note": f"one cold process; {cpu:.0f} CPU seconds" + (
                f"; failed: {proc.stderr[-200:]}" if proc.returncode else "")}


# Input errors a user makes: an unknown MDP, a bad option value, a misspelt flag, a bad key in
# a config file, a missing MDP file (the TOML and JSON files are written per call).
ERRORS = (("unknown MDP", ("run", "nosuch:x=1")),
          ("bad option value", ("run", "crossroads", "--runs", "0")),
          ("misspelt flag", ("run", "crossroads", "--episodez", "3")),
          ("bad config key", ("run", "--config", "{dir}/bad.toml")),
          ("missing MDP file", ("run", "{dir}/none.json")))


def input_errors() -> list[dict]:
    """Each of ``ERRORS`` as ``pgexplore ...`` in a fresh process: wall seconds to its one-line
    error (the issue's target: at most 1.5 s on this machine)."""
    from pathlib import Path

    d = Path(tempfile.mkdtemp())
    (d / "bad.toml").write_text('mdp = "crossroads"\nepisodez = 3\n')
    rows = []
    for label, args in ERRORS:
        argv = [a.format(dir=d) for a in args]
        t0 = time.perf_counter()
        proc = subprocess.run([sys.executable, "-m", "pgexplore", *argv], capture_output=True,
                              text=True, env=_cold_env(), cwd=d)
        wall = time.perf_counter() - t0
        rows.append({"workload": f"input error: {label}", "seconds": wall, "rc": proc.returncode,
                     "note": proc.stderr.strip().splitlines()[-1][:120] if proc.stderr else ""})
    return rows


def reproduce_quick() -> dict:
    """Workload (e): ``pgexplore reproduce --quick`` end to end, in a fresh process."""
    return _command_row("reproduce --quick", "reproduce", "--quick")


def benchmark_quick() -> dict:
    """``pgexplore benchmark --quick`` end to end, in a fresh process (the README's time)."""
    return _command_row("benchmark --quick", "benchmark", "--quick")
