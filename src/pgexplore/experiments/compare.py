"""Results directories side by side: runs, sweep cells or benchmark cells, one entry each, with
the benchmark's measures and 95% intervals (``experiments.measures``) and one plot of their
curves (``pgexplore compare``).

A directory is a run (it holds summary.json), a sweep (sweep.json: one entry per cell) or a
benchmark (cells/: one entry per method and MDP, its groups of runs pooled, as the benchmark
table pools them). Each entry reports its runs, the share solved (final err <= 0.1 V*(rho),
Wilson interval), the median calls to solve (bootstrap interval over runs) and the mean
regret of its summaries (bootstrap interval). Calls to solve are exact where the run measured
the error at every episode; on a coarser metric grid they are read on its points, and the
entry says the grid's spacing (its resolution, in calls).
"""

from __future__ import annotations

import json
import re
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from pgexplore.engine.records import plotted
from pgexplore.errors import InvalidArgumentError
from pgexplore.experiments import measures


@dataclass(frozen=True)
class Entry:
    """One compared set of runs: its label, MDP, method and run directories."""

    label: str
    mdp: str
    algorithm: str
    dirs: tuple[Path, ...]


def _toml(directory: Path) -> dict:
    from pgexplore.engine.options import read_toml

    return read_toml(directory / "config.toml")


def _config(directory: Path) -> dict:
    data = _toml(directory)
    return data.get("run", data)


def _problem(data: dict, mdp: str) -> str:
    """The problem a run solved (``data`` its config.toml): its MDP, and in the finite setting
    its H ("SPEC (finite, H 20)"), since an H-step error is on another scale than a discounted
    one."""
    run = data.get("run", data)
    if run.get("setting", "discounted") != "finite":
        return mdp
    return f"{mdp} (finite, H {data.get(run['algorithm'], {}).get('horizon')})"


def _run_entry(directory: Path, label: str | None = None) -> Entry:
    if not (directory / "summary.json").exists():
        raise InvalidArgumentError(f"{directory} holds no finished run (no summary.json)")
    data = _toml(directory)
    run = data.get("run", data)
    mdp = _problem(data, run["mdp"])
    return Entry(label or f"{run['algorithm']} on {mdp} ({directory.name})", mdp,
                 run["algorithm"], (directory,))


def entries(directory: str | Path) -> list[Entry]:
    """The entries a results directory holds (module docstring)."""
    directory = Path(directory)
    if not directory.is_dir():
        raise InvalidArgumentError(f"{directory} is not a directory")
    if (directory / "summary.json").exists():
        return [_run_entry(directory)]
    if (directory / "sweep.json").exists():
        cells = json.loads((directory / "sweep.json").read_text())["cells"]
        return [_run_entry(directory / c["name"], f"{directory.name}/{c['name']}") for c in cells
                if (directory / c["name"] / "summary.json").exists()]
    if (directory / "cells").is_dir():
        groups: dict[str, list[Path]] = {}
        for cell in sorted((directory / "cells").iterdir()):
            if (cell / "summary.json").exists():
                groups.setdefault(re.sub(r"__g\d+$", "", cell.name), []).append(cell)
        out = []
        for dirs in groups.values():
            data = _toml(dirs[0])
            run = data.get("run", data)
            # the benchmark's row: its groups differ in layout only (the table pools them)
            row = _problem(data, re.sub(r"[,:]layout_seed=\d+", "", run["mdp"]))
            out.append(Entry(f"{run['algorithm']} on {row} ({directory.name}, {len(dirs)} groups)",
                             row, run["algorithm"], tuple(dirs)))
        return out
    raise InvalidArgumentError(f"{directory} holds no run, sweep or benchmark (no summary.json, "
                               "sweep.json or cells/)")


def load(entry: Entry) -> tuple[dict[str, np.ndarray], list[dict]]:
    """(curves {metric: (runs, episodes)}, summaries) of an entry's runs, pooled."""
    from pgexplore.report.reproduce import load_curves

    parts = [load_curves(d) for d in entry.dirs]
    summaries = [json.loads((d / "summary.json").read_text()) for d in entry.dirs]
    width = min(p["calls"].shape[1] for p in parts)
    return ({k: np.concatenate([p[k][:, :width] for p in parts]) for k in parts[0]
             if all(k in p for p in parts)}, summaries)


def _solve_on_grid(error: np.ndarray, calls: np.ndarray, v_star: float) -> tuple[float, float, float]:
    """(calls to solve, calls to first solve, resolution): ``measures.calls_to_solve`` and
    ``calls_to_first_solve`` on the episodes the run measured (every one, resolution 0; else
    its metric grid, resolution the largest step)."""
    seen = np.isfinite(error)
    if not seen.any():
        return float("nan"), float("nan"), float("nan")
    at = calls[seen]
    steps = np.diff(at)
    resolution = float(steps.max()) if seen.sum() < seen.size and steps.size else 0.0
    return (measures.calls_to_solve(error[seen], at, v_star),
            measures.calls_to_first_solve(error[seen], at, v_star), resolution)


def settings(entry: Entry) -> dict:
    """The run settings of ``entry`` (its first directory's config.toml, the ``[run]`` table)."""
    return _config(entry.dirs[0])


def measure(entry: Entry, loaded: tuple | None = None) -> dict:
    """The table row of ``entry``: runs, solved share, median calls to solve and mean regret,
    each with its 95% interval, the median first solve, and the calls-to-solve resolution (0:
    exact); the runs' regrets, V*(rho) and the calls of the budget (for the aggregates). The
    regret is the runs' own (their summaries'): ``regret`` names it, truncated (5.2) or full
    (1.30)."""
    curves, summaries = load(entry) if loaded is None else loaded
    v_star = summaries[0]["v_star"]
    solved = np.concatenate([np.asarray(s["solved"], bool) for s in summaries])
    regret = np.concatenate([np.asarray([np.nan if r is None else r for r in s["regret"]], float)
                             for s in summaries])
    if "error" in curves and v_star is not None:
        solve, first, res = zip(*(_solve_on_grid(e, c, v_star)
                                  for e, c in zip(curves["error"], curves["calls"], strict=True)),
                                strict=True)
        solve, first = np.asarray(solve), np.asarray(first)
        resolution = float(max(res))
    else:
        solve = first = np.full(solved.size, np.nan)
        resolution = float("nan")
    finite_regret = regret[np.isfinite(regret)]
    return {"label": entry.label, "mdp": entry.mdp, "algorithm": entry.algorithm,
            "runs": int(solved.size), "solved_share": float(solved.mean()),
            "solved_share_ci95": measures.wilson_interval(int(solved.sum()), solved.size),
            "median_calls_to_solve": float(np.median(solve)),
            "median_calls_to_solve_ci95": measures.bootstrap_interval(solve, np.median),
            "median_calls_to_first_solve": float(np.median(first)),
            "calls_to_solve_resolution": resolution,
            "regret": _config(entry.dirs[0]).get("regret", "truncated"),
            "regret_runs": regret.tolist(), "v_star": v_star, "budget": int(curves["calls"][0, -1])
            if "calls" in curves else None,
            "regret_mean": float(finite_regret.mean()) if finite_regret.size else float("nan"),
            "regret_mean_ci95": measures.bootstrap_interval(finite_regret, np.mean)}


def compare(dirs: list[str | Path], allow_different_mdps: bool = False) -> list[Entry]:
    """The entries of ``dirs`` in order; entries of different MDPs (a finite-horizon run's MDP
    with its H being another one than the discounted run's) are refused, naming two, unless
    ``allow_different_mdps``."""
    found = [e for d in dirs for e in entries(d)]
    if not found:
        raise InvalidArgumentError("no finished runs in " + ", ".join(map(str, dirs)))
    mdps = list(dict.fromkeys(e.mdp for e in found))
    if len(mdps) > 1 and not allow_different_mdps:
        raise InvalidArgumentError(f"the directories hold different MDPs ({mdps[0]!r} and "
                                   f"{mdps[1]!r}): --allow-different-mdps compares them anyway")
    return found


def _range(metric: str, v_star: float | None) -> tuple[float | None, float | None]:
    """The bounds the quantity cannot leave: err (1.29) and the regret are at least 0, the
    value V^pi(rho) at most V*(rho)."""
    return {"error": (0.0, None), "regret": (0.0, None), "value": (None, v_star)}.get(metric, (None, None))


def band(curves: dict, summaries: list[dict], metric: str) -> tuple[np.ndarray, ...]:
    """(calls, mean, lo, hi) of ``metric`` on the episodes every run measured: the mean over
    runs and its 95% band (``measures.mean_band``) clipped to the quantity's range."""
    y, x = curves[metric], curves["calls"].mean(axis=0)
    cols = np.isfinite(y).all(axis=0)  # the grid's episodes
    mean, lo, hi = measures.mean_band(y[:, cols])
    low, high = _range(metric, summaries[0].get("v_star"))
    if low is not None or high is not None:
        lo, hi = np.clip(lo, low, high), np.clip(hi, low, high)
    return x[cols], mean, lo, hi


def plot(found: list[Entry], metric: str, path: str | Path, loaded: list | None = None) -> Path:
    """Mean and 95% band (``measures.mean_band``) of ``metric`` against the calls, one line
    per entry, labelled with its method and MDP; the band clipped to the quantity's range
    (``_range``: a t interval of a mean near 0 reaches below it); a .png (and the plot of an
    .html). ``loaded``: each entry's ``load``, when the caller has them."""
    from pgexplore.plots.figures import METHOD_COLORS, plt

    if metric not in plotted():
        raise InvalidArgumentError(f"--metric {metric!r} must be one of {', '.join(plotted())}")
    fig, ax = plt.subplots(figsize=(7, 4))
    for i, entry in enumerate(found):
        curves, summaries = load(entry) if loaded is None else loaded[i]
        if metric not in curves:
            continue
        x, mean, lo, hi = band(curves, summaries, metric)
        color = METHOD_COLORS[i % len(METHOD_COLORS)]
        ax.plot(x, mean, color=color, label=entry.label)
        if curves[metric].shape[0] > 1:
            ax.fill_between(x, lo, hi, color=color, alpha=0.2, lw=0)
    ax.set_xlabel("calls to the sampling model")
    ax.set_ylabel(plotted()[metric])
    ax.legend(loc="upper center", bbox_to_anchor=(0.5, -0.16), ncol=1)  # below: no data hidden
    fig.tight_layout()
    path = Path(path)
    fig.savefig(path, bbox_inches="tight")
    plt.close(fig)
    return path
