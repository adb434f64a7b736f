"""``pgexplore benchmark``: algorithms x exploration MDPs from an s0-reset model, one table.

Every cell is ``run_experiment`` on the same sampler and call accounting (one call = one
reset of the real model), so the numbers compare call for call. A cell's runs are split into
seed groups, each with its own ``layout_seed`` (the MDP's random good actions, where it has
them) and its own results directory (resumable: a killed benchmark re-run with the same
``--out`` continues where it stopped).

Every cell runs with the exact error of every episode's policy (``metrics_every = 1``), and
every measure is read from it (``experiments.measures``), never from a grid. Per (algorithm,
MDP), over all runs of its groups:

- calls to solve: the first call after which err <= 0.1 V*(s0) in every later episode to the
  end of the budget (inf when the last episode is not solved), median and bootstrap 95%
  interval;
- calls to first solve: the first call whose episode's policy has err <= 0.1 V*(s0);
- calls to the first reward: the first call whose episode has a positive return under the
  MDP's reward (the explorers' inner episodes included; their Visit-only episodes have none);
- the share of runs solved (the method's final policy, ``engine.summary``; Wilson 95%
  interval), the mean final error, the regret (1.30) summed over every episode (mean and
  bootstrap 95% interval, and its curve against calls), wall;
- DeepSea rows: bsuite's score, the share of runs solved by min(2^N + 100, 10,000) calls;
- crossroads rows: the information lower bound 1 + H (A - 1)/2 (``lower_bound``);
- provenance: the versions, commit, date and cores that measured the cell.

``setting = "finite"`` (``--setting finite``) is the second matrix: the finite-horizon rows
(``FINITE_ROWS``), episodes of exactly H steps, every method with a finite-horizon form in its
published form (``setting = finite``), err = V*_0(s0) - V^{pi_k}_0(s0) of the executed
H-step plan in the MDP's reward units, and the same measures (one call = one episode).
"""

from __future__ import annotations

import itertools
import json
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from pgexplore.engine.config import RunConfig, build, load_toml
from pgexplore.errors import InvalidArgumentError
from pgexplore.experiments import measures
from pgexplore.experiments.matrix_rows import (
    FINITE_QUICK_ROWS,
    FINITE_ROWS,
    FULL_ROWS,
    QUICK_ROWS,
    Row,
    lower_bound,
    scaling_rows,
)
from pgexplore.experiments.progress import Eta, follow
from pgexplore.experiments.provenance import differing, provenance
from pgexplore.experiments.store import atomic_write_json
from pgexplore.experiments.sweep import BUSY_WAIT_S, run_cell


@dataclass(frozen=True)
class Cell:
    algorithm: str
    row: Row
    group: int
    config: RunConfig

    @property
    def name(self) -> str:
        return f"{self.algorithm}__{self.row.spec.replace(':', '_').replace('=', '-')}__g{self.group}"


# The run keys a benchmark cell fixes: the exact error of every episode, kept in the curves,
# and the regret terms of (1.30) (the truncated V_H of (5.2) is not computed: the benchmark
# does not read it, and at every episode it was most of the metrics' cost).
EXACT = {"metrics": True, "metrics_every": 1, "record_every": 1, "regret": "full"}


def cell_config(row: Row, algorithm: str, runs: int, layout: int, seed: int,
                options: dict | None = None) -> RunConfig:
    """One cell's run: ``runs`` runs of ``algorithm`` on ``row`` (layout ``layout`` where the
    family has layouts) from s0, the row's budget, the error at every episode (``EXACT``);
    ``options`` (``--set``) are the method's own and may not change the measurement: a flat
    key goes to every method that takes it, ``METHOD.key`` to that method's cells only."""
    options = own_options(options or {}, algorithm)
    fixed = sorted(set(options) & {*EXACT, "episodes", "runs", "sampling", "seed", "mdp",
                                   "algorithm", "setting", *(("horizon",) if row.horizon else ())})
    if fixed:
        raise InvalidArgumentError(f"--set {fixed[0]} is fixed by the benchmark (every cell reads "
                                   "the error of every episode from s0 on its row's budget)")
    spec = f"{row.spec}{',' if ':' in row.spec else ':'}layout_seed={layout}" if row.layouts \
        else row.spec
    finite = {"setting": "finite", "horizon": row.horizon} if row.horizon else {}
    return RunConfig(mdp=spec, algorithm=algorithm, sampling="start", runs=runs,
                     episodes=row.budget, seed=seed, checkpoint_every=min(row.budget, 20_000),
                     **EXACT, **finite, **options)


def own_options(options: dict, algorithm: str) -> dict:
    """The ``--set`` options of ``algorithm``'s cells: the flat keys and its ``METHOD.key``
    ones (``ucbvi.bonus=bernstein``); another method's qualified keys are left out."""
    from pgexplore.engine import registry

    out = {}
    for key, value in options.items():
        method, dot, name = key.rpartition(".")
        if not dot:
            out[key] = value
        elif method not in registry.names():
            raise InvalidArgumentError(f"--set {key}: {method!r} is not a method (one of "
                                       f"{', '.join(registry.names())})")
        elif method == algorithm:
            out[name] = value
    return out


def cells(rows: tuple[Row, ...], algorithms: tuple[str, ...], runs: int, groups: int,
          seed: int = 0, options: dict | None = None) -> list[Cell]:
    """The grid: each (algorithm, row) as ``groups`` cells of runs/groups runs, group g with
    layout_seed g + 1 and seed seed + g (the same layouts and seeds for every algorithm);
    ``options`` (``--set``) go to every cell's config, each method taking its own."""
    if runs < groups:
        raise InvalidArgumentError(f"--runs {runs} must be at least the {groups} seed groups")
    return [Cell(algorithm, row, g, cell_config(row, algorithm, runs // groups + (g < runs % groups),
                                                g + 1, seed + g, options))
            for algorithm, row in itertools.product(algorithms, rows) for g in range(groups)]


def select(rows: tuple[Row, ...], only: list[str] | None) -> tuple[tuple[Row, ...], tuple[str, ...]]:
    """``--only`` names algorithms, MDP families or specs (any mix); none: everything. The
    algorithms are the registry's (``registry.benchmarked``), a method registered at run time
    among them; on the finite rows those with a finite-horizon form."""
    from pgexplore.engine import registry

    algorithms = registry.benchmarked()
    if any(r.horizon for r in rows):
        algorithms = tuple(a for a in algorithms if "finite" in registry.get(a).settings)
    if not only:
        return rows, algorithms
    known = set(algorithms) | {r.family for r in rows} | {r.spec for r in rows}
    unknown = [o for o in only if o not in known]
    if unknown and unknown[0] in registry.names():
        raise InvalidArgumentError(f"--only {unknown[0]!r} has no finite-horizon form (the "
                                   f"finite matrix runs {', '.join(algorithms)})")
    if unknown:
        raise InvalidArgumentError(
            f"--only {unknown[0]!r} is not an algorithm ({', '.join(algorithms)}), an MDP family "
            f"({', '.join(sorted({r.family for r in rows}))}) or a row of this grid")
    algs = tuple(a for a in algorithms if a in only) or algorithms
    picked = tuple(r for r in rows if r.family in only or r.spec in only) or rows
    return picked, algs


def _run_measures(cell: Cell, directory: Path) -> dict:
    """Each run's measures (``experiments.measures``) from a finished cell's directory."""
    from pgexplore.report.reproduce import load_curves

    summary = json.loads((directory / "summary.json").read_text())
    curves = load_curves(directory)
    with np.load(directory / "final.npz") as z:
        n_actions = int(z["theta"].shape[-1])
    v = summary["v_star"]
    runs = list(zip(curves["error"], curves["calls"], curves["ret"], strict=True))
    regret = np.stack([measures.regret(e) for e, _, _ in runs])
    manifest = json.loads((directory / "manifest.json").read_text())
    return {"solve": [measures.calls_to_solve(e, c, v) for e, c, _ in runs],
            "first_solve": [measures.calls_to_first_solve(e, c, v) for e, c, _ in runs],
            "first": [measures.first_reward(r, c) for _, c, r in runs],
            "bsuite": [measures.bsuite_learning(r, c) for _, c, r in runs]
            if cell.row.family == "deepsea" else [],
            "solved": summary["solved"], "final_error": summary["final_error"],
            "regret_curve": regret, "calls": np.stack([c for _, c, _ in runs]), "v_star": v,
            "seconds": manifest.get("seconds", float("nan")), "n_actions": n_actions,
            "provenance": provenance(manifest)}


def aggregate(cell_list: list[Cell], out: Path) -> list[dict]:
    """One table row per (algorithm, MDP) from the finished cells' directories."""
    table = []
    keyed: dict[tuple[str, str], list[Cell]] = {}
    for c in cell_list:
        keyed.setdefault((c.algorithm, c.row.spec), []).append(c)
    for (algorithm, spec), group in keyed.items():
        row = group[0].row
        parts = [_run_measures(c, out / "cells" / c.name) for c in group]

        def cat(key: str, parts: list[dict] = parts) -> np.ndarray:
            return np.concatenate([np.asarray(p[key], float) for p in parts])

        solve, solved = cat("solve"), cat("solved")
        regret = np.concatenate([p["regret_curve"] for p in parts])
        total = regret[:, -1]
        v_star = parts[0]["v_star"]
        prov = parts[0]["provenance"]
        mixed = sorted({k for p in parts[1:] for k in differing(prov, p["provenance"])})
        entry = {"algorithm": algorithm, "family": row.family, "mdp": spec, "budget": row.budget,
                 "setting": "finite" if row.horizon else "discounted",
                 **({"horizon": row.horizon} if row.horizon else {}),
                 "runs": int(solve.size), "solved_share": float(np.mean(solved)),
                 "solved_share_ci95": measures.wilson_interval(int(solved.sum()), solved.size),
                 "median_calls_to_solve": float(np.median(solve)),
                 "median_calls_to_solve_ci95": measures.bootstrap_interval(solve, np.median),
                 "median_calls_to_first_solve": float(np.median(cat("first_solve"))),
                 "median_calls_to_first_reward": float(np.median(cat("first"))),
                 "calls_to_solve_runs": solve.tolist(),
                 "calls_to_first_solve_runs": cat("first_solve").tolist(),
                 **({"bsuite_learning_runs": cat("bsuite").tolist()}
                    if row.family == "deepsea" else {}),
                 "final_error_mean": float(np.mean(cat("final_error"))),
                 "final_error_over_v_star": float(np.mean(cat("final_error")) / v_star),
                 "regret_mean": float(np.mean(total)),
                 "regret_mean_ci95": measures.bootstrap_interval(total, np.mean),
                 "regret_runs": total.tolist(), "v_star": float(v_star),
                 "regret_share": float(np.mean(total) / (v_star * row.budget)),
                 "regret_curve": measures.regret_band(regret, np.concatenate([p["calls"] for p in parts])),
                 "wall_s": float(sum(p["seconds"] for p in parts)),
                 "lower_bound": (lower_bound(row.depth, parts[0]["n_actions"])
                                 if row.depth else float("nan")),
                 "bsuite_deepsea_score": (float(np.mean(solve <= min(2 ** row.sea_size + 100, 10_000)))
                                          if row.sea_size else float("nan")),
                 "measured": "every episode",
                 "provenance": prov if not mixed else {**prov, "mixed": mixed}}
        table.append(entry)
    return table


def _refuse_old_grid(grid: list[Cell], out: Path, remeasure: bool, log) -> None:
    """A cell directory written before the benchmark read every episode (its config's metric
    grid is not every episode, or its regret the truncated one) is refused, or with
    ``remeasure`` removed to be run again."""
    import shutil

    old = []
    for c in grid:
        path = out / "cells" / c.name / "config.toml"
        if path.exists():
            held = build(load_toml(path))
            if (held.metrics_every, held.regret) != (EXACT["metrics_every"], EXACT["regret"]):
                old.append(c)
    if old and not remeasure:
        raise InvalidArgumentError(
            f"{out} holds {len(old)} cells measured on the old metric grid (e.g. {old[0].name}): "
            "--remeasure runs them again with the error at every episode")
    for c in old:
        log(f"re-measuring {c.name} (it was measured on the old metric grid)")
        shutil.rmtree(out / "cells" / c.name)


def run_benchmark(out: str | Path, quick: bool = False, only: list[str] | None = None,
                  runs: int | None = None, groups: int = 2, backend: str = "local",
                  jobs: int = 1, address: str | None = None, log=print,
                  options: dict | None = None, remeasure: bool = False,
                  setting: str = "discounted", scaling: bool = False) -> list[dict]:
    """Run the grid into ``out`` (resumable), then write benchmark.json / .parquet, the plots,
    benchmark.html and progress.json (the time estimates against the end,
    ``experiments.progress``); returns the table. Cells of ``out`` measured on the old metric grid
    are refused, or with ``remeasure`` run again. ``setting``: discounted (the thesis'
    matrix) or finite (the finite-horizon rows, ``FINITE_ROWS``). ``scaling``: DeepSea's
    scaling grid instead (``matrix_rows.scaling_rows``, ``experiments.scaling``), in either
    setting."""
    if backend not in ("local", "ray"):
        raise InvalidArgumentError(f"--backend {backend!r} must be local or ray")
    if setting not in ("discounted", "finite"):
        raise InvalidArgumentError(f"--setting {setting!r} must be discounted or finite")
    grids = {("discounted", False): FULL_ROWS, ("discounted", True): QUICK_ROWS,
             ("finite", False): FINITE_ROWS, ("finite", True): FINITE_QUICK_ROWS}
    rows, algorithms = select(scaling_rows(quick, setting == "finite") if scaling
                              else grids[setting, quick], only)
    runs = runs if runs is not None else (4 if quick else 20)
    grid = cells(rows, algorithms, runs, min(groups, runs), options=options)
    out = Path(out)
    _refuse_old_grid(grid, out, remeasure, log)
    (out / "cells").mkdir(parents=True, exist_ok=True)
    t0 = time.time()
    # Cells run in a fixed shuffled order (seed 0; each cell's numbers do not depend on it):
    # the cells done early are then a sample of the grid, and the time left is estimated from
    # every method's cells from the first tenth on, not from the first method's alone.
    order = np.random.default_rng(0).permutation(len(grid))
    grid_run = [grid[i] for i in order]
    todo = [(c.config, str(out / "cells" / c.name)) for c in grid_run]
    eta = Eta([c.config.runs * c.config.episodes for c in grid_run], [c.algorithm for c in grid_run])
    follow(log, eta)
    if backend == "ray":
        from pgexplore.experiments.sweep import on_ray

        log(eta.line(0, f"{len(todo)} cells on Ray"))
        on_ray(run_cell, [(*t, BUSY_WAIT_S) for t in todo], address)
    elif jobs > 1:
        import multiprocessing as mp
        from concurrent.futures import ProcessPoolExecutor

        with ProcessPoolExecutor(max_workers=jobs, mp_context=mp.get_context("spawn")) as pool:
            log(eta.line(0, f"{len(todo)} cells in {jobs} processes"))
            for k, (c, _) in enumerate(zip(grid_run, pool.map(run_cell, *zip(*todo, strict=True)),
                                           strict=True)):
                log(eta.line(k + 1, f"ran {c.name}") if k + 1 < len(grid) else f"ran {c.name}")
    else:
        for k, (c, t) in enumerate(zip(grid_run, todo, strict=True)):
            log(eta.line(k, f"cell {c.name} ({c.config.runs} runs x {c.config.episodes} calls)"))
            run_cell(*t)
    eta.finish()
    atomic_write_json(out / "progress.json", eta.record())
    table = aggregate(grid, out)
    settings = {"setting": setting, "quick": quick, "scaling": scaling, "runs": runs,
                "groups": min(groups, runs), "backend": backend,
                "sampling": "start", "algorithms": list(algorithms),
                "rows": [{"spec": r.spec, "budget": r.budget,
                          **({"horizon": r.horizon} if r.horizon else {})} for r in rows],
                "options": dict(options or {}),
                "seconds": time.time() - t0}
    write_outputs(out, table, settings)
    return table


# The table's figures that are Infinity when no run reaches them (benchmark.json, strict JSON,
# writes them as null, as it writes NaN: ``read_table`` tells the two apart by the key).
UNREACHED_KEYS = ("median_calls_to_solve", "median_calls_to_solve_ci95",
                  "median_calls_to_first_solve", "median_calls_to_first_reward",
                  "calls_to_solve_runs", "calls_to_first_solve_runs", "bsuite_learning_runs")


def _revive(key: str, value):
    if isinstance(value, list):
        return [_revive(key, v) for v in value]
    if value is None:
        return float("inf") if key in UNREACHED_KEYS else float("nan")
    return value


def read_table(path: str | Path) -> tuple[dict, list[dict]]:
    """(settings, table) of a benchmark.json: strict JSON's nulls back to Infinity (a figure
    no run reached, ``UNREACHED_KEYS``) or NaN (one that does not apply); files written
    before null, with bare Infinity and NaN, read as they are."""
    data = json.loads(Path(path).read_text())
    table = [{k: (v if k == "provenance" else
                  {c: _revive(c, x) for c, x in v.items()} if k == "regret_curve" else
                  _revive(k, v)) for k, v in row.items()} for row in data["table"]]
    return data.get("settings", {}), table


def _v_star(r: dict) -> float:
    """V*(s0) of a cell measured before the table held it, from its regret and regret share."""
    return r["regret_mean"] / (r["regret_share"] * r["budget"]) if r.get("regret_share") else float("nan")


def write_outputs(out: Path, table: list[dict], settings: dict) -> None:
    """benchmark.json, benchmark.parquet, aggregates.json (``experiments.aggregates``; null with
    fewer than two methods on two common rows), scaling.json for the scaling grid
    (``experiments.scaling``), the plots and benchmark.html."""
    import pyarrow as pa

    from pgexplore.experiments.aggregates import aggregate
    from pgexplore.experiments.store import write_parquet
    from pgexplore.report.matrix_page import write_benchmark_page

    atomic_write_json(out / "benchmark.json", {"settings": settings, "table": table})
    write_parquet(out / "benchmark.parquet", pa.Table.from_pylist(table))
    cells = [r if "v_star" in r else {**r, "v_star": _v_star(r)} for r in table]
    agg = aggregate(cells)
    atomic_write_json(out / "aggregates.json", agg)
    scaling = None
    if settings.get("scaling"):
        from pgexplore.experiments.scaling import scaling_table

        scaling = scaling_table(table)
        atomic_write_json(out / "scaling.json", scaling)
    write_benchmark_page(out, table, settings, agg, scaling)


