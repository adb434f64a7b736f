"""``pgexplore benchmark``: algorithms x exploration MDPs from an s0-reset model, one table.

Every cell is ``run_experiment`` on the same sampler and call accounting (one call = one
reset of the real model), so the numbers compare call for call. A cell's runs are split into
seed groups, each with its own ``layout_seed`` (the MDP's random good actions, where it has
them) and its own results directory (resumable: a killed benchmark re-run with the same
``--out`` continues where it stopped).

Per (algorithm, MDP), over all runs of its groups:

- calls to the first reward: the first call whose episode has a positive return under the
  MDP's reward (the explorers' inner episodes included; their Visit-only episodes have none);
- calls to solve: the first call after which err <= 0.1 V*(s0) holds on the metric grid until
  the end of the budget (inf when a run is not solved at the end; the median is reported, its
  resolution the grid's spacing, at most about budget/500);
- the share of runs solved within the budget, the mean final error and regret (5.12), wall;
- DeepSea rows: bsuite's score, the share of runs solved by min(2^N + 100, 10,000) calls;
- crossroads rows: the information lower bound 1 + H (A - 1)/2 (``lower_bound``).
"""

from __future__ import annotations

import itertools
import json
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from pgexplore.algorithms.config import RunConfig
from pgexplore.algorithms.summary import SOLVED_SHARE
from pgexplore.errors import InvalidArgumentError
from pgexplore.experiments.store import atomic_write_json
from pgexplore.experiments.sweep import BUSY_WAIT_S, run_cell

ALGORITHMS = ("pg-bonus", "explore", "maxent", "pcpg", "pg", "random", "qlearning", "ucb-q", "ucbvi",
              "optimistic-npg")


@dataclass(frozen=True)
class Row:
    """One MDP of the grid: its family, spec (without layout_seed), budget in calls, and the
    chain depth H of the lower bound (crossroads only)."""

    family: str
    spec: str
    budget: int
    depth: int | None = None
    sea_size: int | None = None
    layouts: bool = True   # has a layout_seed


FULL_ROWS = (
    *(Row("crossroads", f"crossroads:depth={d}", b, depth=d)
      for d, b in ((5, 2000), (10, 4000), (20, 20_000), (50, 100_000))),
    *(Row("combination-lock", f"combination-lock:horizon={h}", b)
      for h, b in ((6, 10_000), (11, 20_000), (16, 40_000), (20, 60_000))),
    *(Row("deepsea", f"deepsea:size={n}", 10_000, sea_size=n) for n in (10, 20, 30, 50)),
    *(Row("riverswim", f"riverswim:n_states={n}", 4000 * n // 6, layouts=False) for n in (6, 12)),
)
QUICK_ROWS = (
    Row("crossroads", "crossroads:depth=5", 2000, depth=5),
    Row("crossroads", "crossroads:depth=10", 4000, depth=10),
    Row("combination-lock", "combination-lock:horizon=6", 6000),
    Row("deepsea", "deepsea:size=10", 6000, sea_size=10),
    Row("riverswim", "riverswim", 4000, layouts=False),
)


def lower_bound(depth: int, n_actions: int) -> float:
    """Expected episodes to first reach the end of a chain of ``depth`` levels whose good
    action is uniform among ``n_actions`` and whose wrong actions end the episode: each level
    costs (A - 1)/2 failed episodes on average, however the untried actions are ordered, plus
    the successful one: 1 + H (A - 1)/2."""
    return 1.0 + depth * (n_actions - 1) / 2.0


def calls_to_solve(error: np.ndarray, calls: np.ndarray, v_star: float) -> float:
    """The first call after which err <= SOLVED_SHARE V* holds on the grid to the end (inf: the
    last grid point is not solved). ``error`` is NaN off the grid."""
    grid = np.flatnonzero(~np.isnan(error))
    bad = grid[error[grid] > SOLVED_SHARE * v_star]
    if bad.size and bad[-1] == grid[-1]:
        return float("inf")
    first = grid[np.searchsorted(grid, bad[-1]) + 1] if bad.size else grid[0]
    return float(calls[first])


def first_reward(ret: np.ndarray, calls: np.ndarray) -> float:
    """The first call whose episode return is positive (inf: none)."""
    hit = np.flatnonzero(np.nan_to_num(ret, nan=0.0) > 0)
    return float(calls[hit[0]]) if hit.size else float("inf")


@dataclass(frozen=True)
class Cell:
    algorithm: str
    row: Row
    group: int
    config: RunConfig

    @property
    def name(self) -> str:
        return f"{self.algorithm}__{self.row.spec.replace(':', '_').replace('=', '-')}__g{self.group}"


def cells(rows: tuple[Row, ...], algorithms: tuple[str, ...], runs: int, groups: int,
          seed: int = 0, options: dict | None = None) -> list[Cell]:
    """The grid: each (algorithm, row) as ``groups`` cells of runs/groups runs, group g with
    layout_seed g + 1 and seed seed + g (the same layouts and seeds for every algorithm);
    ``options`` (``--set``) go to every cell's config, each method taking its own."""
    if runs < groups:
        raise InvalidArgumentError(f"--runs {runs} must be at least the {groups} seed groups")
    out = []
    for algorithm, row in itertools.product(algorithms, rows):
        for g in range(groups):
            n = runs // groups + (g < runs % groups)
            spec = f"{row.spec}{',' if ':' in row.spec else ':'}layout_seed={g + 1}" if row.layouts \
                else row.spec
            cfg = RunConfig(mdp=spec, algorithm=algorithm, sampling="start", runs=n,
                            episodes=row.budget, seed=seed + g,
                            checkpoint_every=min(row.budget, 20_000), **(options or {}))
            out.append(Cell(algorithm, row, g, cfg))
    return out


def select(rows: tuple[Row, ...], only: list[str] | None) -> tuple[tuple[Row, ...], tuple[str, ...]]:
    """``--only`` names algorithms, MDP families or specs (any mix); none: everything."""
    if not only:
        return rows, ALGORITHMS
    known = set(ALGORITHMS) | {r.family for r in rows} | {r.spec for r in rows}
    unknown = [o for o in only if o not in known]
    if unknown:
        raise InvalidArgumentError(
            f"--only {unknown[0]!r} is not an algorithm ({', '.join(ALGORITHMS)}), an MDP family "
            f"({', '.join(sorted({r.family for r in rows}))}) or a row of this grid")
    algs = tuple(a for a in ALGORITHMS if a in only) or ALGORITHMS
    picked = tuple(r for r in rows if r.family in only or r.spec in only) or rows
    return picked, algs


def _cell_numbers(cell: Cell, directory: Path) -> dict:
    summary = json.loads((directory / "summary.json").read_text())
    from pgexplore.report.reproduce import load_curves

    curves = load_curves(directory)
    with np.load(directory / "final.npz") as z:
        n_actions = int(z["theta"].shape[-1])
    v = summary["v_star"]
    solve = [calls_to_solve(e, c, v) for e, c in zip(curves["error"], curves["calls"], strict=True)]
    first = [first_reward(r, c) for r, c in zip(curves["ret"], curves["calls"], strict=True)]
    manifest = json.loads((directory / "manifest.json").read_text())
    return {"solve": solve, "first": first, "solved": summary["solved"],
            "final_error": summary["final_error"], "regret": summary["regret"], "v_star": v,
            "seconds": manifest.get("seconds", float("nan")), "n_actions": n_actions}


def aggregate(cell_list: list[Cell], out: Path) -> list[dict]:
    """One table row per (algorithm, MDP) from the finished cells' directories."""
    table = []
    keyed: dict[tuple[str, str], list[Cell]] = {}
    for c in cell_list:
        keyed.setdefault((c.algorithm, c.row.spec), []).append(c)
    for (algorithm, spec), group in keyed.items():
        row = group[0].row
        parts = [_cell_numbers(c, out / "cells" / c.name) for c in group]

        def cat(key: str, parts: list[dict] = parts) -> np.ndarray:
            return np.concatenate([np.asarray(p[key], float) for p in parts])

        solve, first = cat("solve"), cat("first")
        entry = {"algorithm": algorithm, "family": row.family, "mdp": spec, "budget": row.budget,
                 "runs": int(solve.size), "solved_share": float(np.mean(cat("solved"))),
                 "median_calls_to_solve": float(np.median(solve)),
                 "median_calls_to_first_reward": float(np.median(first)),
                 "final_error_mean": float(np.mean(cat("final_error"))),
                 "final_error_over_v_star": float(np.mean(cat("final_error")) / parts[0]["v_star"]),
                 "regret_mean": float(np.nanmean(cat("regret"))),
                 "regret_share": float(np.nanmean(cat("regret")) / (parts[0]["v_star"] * row.budget)),
                 "wall_s": float(sum(p["seconds"] for p in parts)),
                 "lower_bound": (lower_bound(row.depth, parts[0]["n_actions"])
                                 if row.depth else float("nan")),
                 "bsuite_deepsea_score": (float(np.mean(solve <= min(2 ** row.sea_size + 100, 10_000)))
                                          if row.sea_size else float("nan"))}
        table.append(entry)
    return table


def run_benchmark(out: str | Path, quick: bool = False, only: list[str] | None = None,
                  runs: int | None = None, groups: int = 2, backend: str = "local",
                  jobs: int = 1, address: str | None = None, log=print,
                  options: dict | None = None) -> list[dict]:
    """Run the grid into ``out`` (resumable), then write benchmark.json / .parquet, the plots
    and benchmark.html; returns the table."""
    if backend not in ("local", "ray"):
        raise InvalidArgumentError(f"--backend {backend!r} must be local or ray")
    rows, algorithms = select(QUICK_ROWS if quick else FULL_ROWS, only)
    runs = runs if runs is not None else (4 if quick else 20)
    grid = cells(rows, algorithms, runs, min(groups, runs), options=options)
    out = Path(out)
    (out / "cells").mkdir(parents=True, exist_ok=True)
    t0 = time.time()
    todo = [(c.config, str(out / "cells" / c.name)) for c in grid]
    if backend == "ray":
        from pgexplore.experiments.sweep import on_ray

        on_ray(run_cell, [(*t, BUSY_WAIT_S) for t in todo], address)
    elif jobs > 1:
        import multiprocessing as mp
        from concurrent.futures import ProcessPoolExecutor

        with ProcessPoolExecutor(max_workers=jobs, mp_context=mp.get_context("spawn")) as pool:
            for c, _ in zip(grid, pool.map(run_cell, *zip(*todo, strict=True)), strict=True):
                log(f"ran {c.name}")
    else:
        for c, t in zip(grid, todo, strict=True):
            log(f"cell {c.name} ({c.config.runs} runs x {c.config.episodes} calls)")
            run_cell(*t)
    table = aggregate(grid, out)
    settings = {"quick": quick, "runs": runs, "groups": min(groups, runs), "backend": backend,
                "sampling": "start", "algorithms": list(algorithms),
                "rows": [{"spec": r.spec, "budget": r.budget} for r in rows],
                "options": dict(options or {}),
                "seconds": time.time() - t0}
    write_outputs(out, table, settings)
    return table


def write_outputs(out: Path, table: list[dict], settings: dict) -> None:
    """benchmark.json, benchmark.parquet, one calls-to-solve plot per family, benchmark.html."""
    import pyarrow as pa

    from pgexplore.experiments.store import write_parquet
    from pgexplore.plots.figures import benchmark_plot
    from pgexplore.report.html import write_benchmark_report

    atomic_write_json(out / "benchmark.json", {"settings": settings, "table": table})
    write_parquet(out / "benchmark.parquet", pa.Table.from_pylist(table))
    images = []
    for family in dict.fromkeys(r["family"] for r in table):
        rows = [r for r in table if r["family"] == family]
        images.extend(benchmark_plot(rows, family, out / f"calls_to_solve_{family}", _size))
    write_benchmark_report(out / "benchmark.html", pivot(table), COLUMNS,
                           [display_row(r) for r in sorted_rows(table)], settings, images)


COLUMNS = ("MDP", "algorithm", "budget", "runs", "solved", "median calls to solve",
           "lower bound", "first reward", "final err / V*", "regret / (V* K)", "regret",
           "DeepSea score", "wall (s)")


def share(r: dict) -> str:
    """The regret (5.12) over the budget's K calls as a share of V*(s0): the mean shortfall of
    an episode, comparable across MDPs (RiverSwim's rewards make its plain regret 1e5-1e6).
    Rows written before it was recorded derive it from the final error and its ratio to V*."""
    value = r.get("regret_share")
    if value is None and r["final_error_over_v_star"] > 0:
        v_star = r["final_error_mean"] / r["final_error_over_v_star"]
        value = r["regret_mean"] / (v_star * r["budget"])
    return "-" if value is None or value != value else f"{value:.3f}"


def display_row(r: dict) -> tuple[str, ...]:
    """A table row as text, in COLUMNS order (the README's table and benchmark.html)."""
    def num(x: float) -> str:
        return "-" if x != x else "not solved" if x == float("inf") else f"{x:,.0f}"

    score = r["bsuite_deepsea_score"]
    return (r["mdp"], r["algorithm"], f"{r['budget']:,}", str(r["runs"]), f"{r['solved_share']:.0%}",
            num(r["median_calls_to_solve"]), num(r["lower_bound"]),
            num(r["median_calls_to_first_reward"]), f"{r['final_error_over_v_star']:.2f}",
            share(r), f"{r['regret_mean']:.3g}", "-" if score != score else f"{score:.0%}",
            f"{r['wall_s']:.1f}")


def sorted_rows(table: list[dict]) -> list[dict]:
    return sorted(table, key=lambda r: (r["family"], _size(r["mdp"]), r["algorithm"]))


def _size(spec: str) -> int:
    params = dict(kv.split("=") for kv in spec.partition(":")[2].split(",") if "=" in kv)
    return next((int(params[k]) for k in ("depth", "horizon", "size", "n_states") if k in params), 6)


def markdown_table(table: list[dict]) -> str:
    """The README's table: one line per (algorithm, MDP)."""
    lines = ["| " + " | ".join(COLUMNS) + " |", "|" + " --- |" * len(COLUMNS)]
    lines += ["| " + " | ".join(display_row(r)) + " |" for r in sorted_rows(table)]
    return "\n".join(lines) + "\n"


def pivot(table: list[dict]) -> tuple[tuple[str, ...], list[tuple[str, ...]]]:
    """(header, rows): one row per MDP, one column per algorithm, each cell the runs solved and
    the median calls to solve (the README's matrix and the top of benchmark.html)."""
    algorithms = list(dict.fromkeys(r["algorithm"] for r in table))
    by = {(r["mdp"], r["algorithm"]): r for r in table}
    mdps = list(dict.fromkeys(r["mdp"] for r in sorted_rows(table)))
    rows = []
    for mdp in mdps:
        first = next(by[(mdp, a)] for a in algorithms if (mdp, a) in by)
        cells = []
        for a in algorithms:
            r = by.get((mdp, a))
            if r is None:
                cells.append("-")
                continue
            solve = r["median_calls_to_solve"]
            cells.append(f"{r['solved_share']:.0%}" + (f" · {solve:,.0f}" if np.isfinite(solve) else ""))
        bound = first["lower_bound"]
        rows.append((mdp, f"{first['budget']:,}", "-" if bound != bound else f"{bound:,.0f}", *cells))
    return ("MDP", "calls", "lower bound", *algorithms), rows


def pivot_markdown(table: list[dict]) -> str:
    """``pivot`` as a Markdown table."""
    header, rows = pivot(table)
    lines = ["| " + " | ".join(header) + " |", "|" + " --- |" * len(header)]
    lines += ["| " + " | ".join(row) + " |" for row in rows]
    return "\n".join(lines) + "\n"
