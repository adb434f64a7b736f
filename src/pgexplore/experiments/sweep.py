"""Sweeps: a TOML grid of ``run`` options, crossed, one results directory per cell.

File format::

    [run]                       # fixed options of every cell (any RunConfig key)
    runs = 10
    episodes = 1000
    [grid]                      # lists of values, crossed
    mdp = ["crossroads:depth=5", "crossroads:depth=10"]
    algorithm = ["phased", "explore"]

Cells run locally (one after the other, resumable) or as Ray tasks on an existing cluster.
A cell is ``run_experiment(config, OUT/<cell>, resume=True)``, so a retried task (a worker
killed mid-cell) resumes from the cell's last checkpoint and writes the same bytes, and
running the same sweep again continues it. Two local sweeps of one OUT share the cells: a
cell another process holds (its directory lock) is passed over and, once that process is
done with it, read back. OUT/sweep.json names the cells; an OUT holding another sweep's cells
is refused.
"""

from __future__ import annotations

import itertools
import json
import os
import re
import time
import tomllib
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from pgexplore.engine.config import RunConfig, build, config_from_mapping
from pgexplore.envs.registry import check_spec
from pgexplore.errors import DirectoryBusyError, InvalidArgumentError
from pgexplore.experiments.runner import run_experiment
from pgexplore.experiments.store import atomic_write_json
from pgexplore.inputs import checked, read_text

BUSY_WAIT_S = 0.5  # how often a cell another process holds is tried again


@dataclass(frozen=True)
class Cell:
    name: str
    values: dict
    config: RunConfig


def _name(values: dict) -> str:
    text = ",".join(f"{k}={v}" for k, v in values.items())
    return re.sub(r"[^A-Za-z0-9._=,:-]", "_", text).replace(":", "_") or "cell"


def load_sweep(path: str | Path) -> list[Cell]:
    """Parse and validate a sweep file into its cells (errors name the key)."""
    path = Path(path)
    text = read_text(path, InvalidArgumentError, "sweep file")
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise InvalidArgumentError(f"{path} is not valid TOML: {exc}") from None
    except RecursionError:
        raise InvalidArgumentError(f"{path} nests too deep to parse") from None
    unknown = sorted(set(data) - {"run", "grid"})
    if unknown:
        raise InvalidArgumentError(f"{path}: unknown table {unknown[0]!r}; use [run] and [grid]")
    fixed = data.get("run", {})
    grid = data.get("grid", {})
    if not isinstance(grid, dict) or not grid:
        raise InvalidArgumentError(f"{path}: [grid] must hold at least one key with a list of values")
    for key, values in grid.items():
        if not isinstance(values, list) or not values:
            raise InvalidArgumentError(f"{path}: grid key {key!r} must be a non-empty list")
        if key in fixed:
            raise InvalidArgumentError(f"{path}: {key!r} is both in [run] and in [grid]")
    base = config_from_mapping(fixed, f"{path} [run]")
    cells = []
    for combo in itertools.product(*grid.values()):
        values = dict(zip(grid.keys(), combo, strict=True))
        cfg = build(base, config_from_mapping(values, f"{path} [grid]"))
        cells.append(Cell(_name(values), values, cfg))
    if "mdp" not in fixed and "mdp" not in grid:
        raise InvalidArgumentError(f"{path}: no mdp: a sweep names its MDP (mdp = \"SPEC\" in "
                                   "[run], or a list of them in [grid])")
    for spec in dict.fromkeys(c.config.mdp for c in cells):  # before any cell runs
        if Path(spec).suffix in (".json", ".npz"):
            checked(spec, InvalidArgumentError, "MDP file")
        else:
            check_spec(spec)
    if len({c.name for c in cells}) != len(cells):
        raise InvalidArgumentError(f"{path}: two grid cells map to the same directory name")
    return cells


def cell_dir(out: Path, cell: Cell) -> Path:
    """OUT/<cell name>, refusing any name that would land outside OUT."""
    root = out.resolve()
    target = (root / cell.name).resolve()
    if not target.is_relative_to(root) or target == root:
        raise InvalidArgumentError(f"cell {cell.name!r} would write outside {out}")
    return target


def run_cell(config: RunConfig, directory: str, wait_s: float | None = None) -> dict:
    """``run_experiment(config, directory, resume=True)``, recording the worker's pid (so a
    test can kill it). ``wait_s``: while another process holds the cell (a Ray task of a
    killed driver still running it), wait and try again every wait_s seconds; None: raise
    DirectoryBusyError."""
    Path(directory).mkdir(parents=True, exist_ok=True)
    (Path(directory) / ".worker_pid").write_text(str(os.getpid()))
    while True:
        try:
            return run_experiment(config, directory, resume=True)
        except DirectoryBusyError:
            if wait_s is None:
                raise
            time.sleep(wait_s)


def run_sweep(path: str | Path, out: str | Path, backend: str = "local",
              address: str | None = None, log=print, resume: bool = False,
              wait_s: float = BUSY_WAIT_S) -> list[dict]:
    """Run every cell of the sweep into ``out``; returns the cells' summaries. ``resume``:
    OUT must already hold this sweep (an error otherwise); without it a fresh or the same
    sweep's OUT is run (a re-run continues either way)."""
    if backend not in ("local", "ray"):
        raise InvalidArgumentError(f"--backend {backend!r} must be local or ray")
    cells = load_sweep(path)
    out = Path(out)
    listing = {"cells": [{"name": c.name, "values": c.values} for c in cells]}
    meta = out / "sweep.json"
    if meta.exists():
        try:
            held = json.loads(meta.read_text())
        except (OSError, ValueError) as exc:
            raise InvalidArgumentError(f"cannot read {meta}: {exc}") from None
        if held != listing:
            raise InvalidArgumentError(f"{out} holds another sweep's cells (its sweep.json): "
                                       "use another --out")
    elif resume:
        raise InvalidArgumentError(f"--resume: {out} holds no sweep (no sweep.json)")
    out.mkdir(parents=True, exist_ok=True)
    dirs = [cell_dir(out, c) for c in cells]
    atomic_write_json(meta, listing)
    if backend == "ray":
        return on_ray(run_cell, [(c.config, str(d), wait_s) for c, d in zip(cells, dirs, strict=True)],
                      address)
    results: dict[int, dict] = {}
    busy = []
    for i, (c, d) in enumerate(zip(cells, dirs, strict=True)):
        log(f"cell {c.name}")
        try:
            results[i] = run_cell(c.config, str(d))
        except DirectoryBusyError:
            log(f"cell {c.name} is being run by another process; passed over")
            busy.append(i)
    for i in busy:  # the other process's cells: wait for each to be released, then read it
        results[i] = run_cell(cells[i].config, str(dirs[i]), wait_s)
    return [results[i] for i in range(len(cells))]


def on_ray(fn, calls: list[tuple], address: str | None = None) -> list:
    """``fn(*args)`` for each args of ``calls`` as Ray tasks on an existing cluster (retried up
    to 3 times: a cell resumes from its checkpoint), in order."""
    os.environ.setdefault("RAY_USAGE_STATS_ENABLED", "0")
    import ray

    ray.init(address=address or "auto", log_to_driver=False)
    try:
        task = ray.remote(max_retries=3)(fn)
        return ray.get([task.remote(*args) for args in calls])
    finally:
        ray.shutdown()


def summarize_sweep(out: str | Path) -> list[dict]:
    """One row per cell: its grid values, the share of runs solved (final error at most 0.1
    V*), and the mean and spread of final error, regret and calls."""
    out = Path(out)
    meta = out / "sweep.json"
    if not meta.exists():
        raise InvalidArgumentError(f"{out} holds no sweep (no sweep.json)")
    rows = []
    for cell in json.loads(meta.read_text())["cells"]:
        summary = out / cell["name"] / "summary.json"
        row = {"cell": cell["name"], **cell["values"]}
        if not summary.exists():
            rows.append({**row, "status": "not finished"})
            continue
        s = json.loads(summary.read_text())
        row["solved"] = float(np.mean(s["solved"]))
        for key in ("final_error", "regret", "sampling_calls"):
            v = np.asarray(s[key], dtype=float)
            row[f"{key}_mean"], row[f"{key}_std"] = float(v.mean()), float(v.std())
        row["status"] = "finished"
        rows.append(row)
    return rows
