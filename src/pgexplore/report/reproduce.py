"""``pgexplore reproduce``: run every chapter-6 experiment, draw its figures, write the report.

Runs go through the resumable runner (OUT/runs/<panel>), so an interrupted reproduce picks up
where it stopped. Each figure gets PNG + SVG + the data behind it (JSON) in OUT/figures, a
verdict measured on our data, and a record of what it was built from (``*.figure.json``: the
verdict, the counts, quick or full, and when). OUT/report.html ties together every figure
OUT holds a record of, not only this call's: ``reproduce --only 6.8`` after a full run
rebuilds 6.8 and keeps the other figures, each marked with the counts it was built at.
"""

from __future__ import annotations

import json
import platform
import time
from collections.abc import Callable
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from pgexplore import __version__
from pgexplore.experiments.chapter6 import FigureSpec, Panel, figures
from pgexplore.experiments.runner import run_experiment
from pgexplore.experiments.store import atomic_write_json, atomic_write_npz

Log = Callable[[str], None]


@dataclass
class FigureResult:
    spec: FigureSpec
    images: list[Path]
    data: Path
    verdict: str
    holds: str  # "holds", "partly", "does not hold", "n/a"
    seconds: float
    counts: str = "quick"  # "quick" or "full (thesis counts)": the runs the figure was built on
    built: str = ""  # when, as the report writes dates


def _record_path(spec: FigureSpec, figdir: Path) -> Path:
    return figdir / f"fig{spec.number.replace('.', '_')}-{spec.name}.figure.json"


def _write_record(result: FigureResult, figdir: Path) -> None:
    atomic_write_json(_record_path(result.spec, figdir), {
        "figure": result.spec.number, "images": [p.name for p in result.images],
        "data": result.data.name, "verdict": result.verdict, "holds": result.holds,
        "seconds": result.seconds, "counts": result.counts, "built": result.built})


def _read_record(spec: FigureSpec, figdir: Path) -> FigureResult | None:
    """The figure as an earlier call built it, or None: no record, a damaged one, or one whose
    files are gone (the report then leaves the figure out rather than show a broken one)."""
    try:
        r = json.loads(_record_path(spec, figdir).read_text())
        images, data = [figdir / n for n in r["images"]], figdir / r["data"]
        if not all(p.is_file() for p in [*images, data]):
            return None
        return FigureResult(spec, images, data, r["verdict"], r["holds"], float(r["seconds"]),
                            r["counts"], r["built"])
    except (OSError, ValueError, KeyError, TypeError):
        return None


def load_curves(out: Path) -> dict[str, np.ndarray]:
    """curves.parquet as {metric: (runs, episodes)} arrays."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    t = pq.read_table(out / "curves.parquet")
    run = t.column("run").to_numpy()
    ep = t.column("episode").to_numpy()
    # The metric names as codes (no Python string per row: 7 million rows for 10 runs x
    # 100,000 episodes).
    metric = t.column("metric").combine_chunks()
    if not pa.types.is_dictionary(metric.type):
        metric = metric.dictionary_encode()
    codes = metric.indices.to_numpy(zero_copy_only=False)
    value = t.column("value").to_numpy()
    R, K = run.max() + 1, ep.max() + 1
    out_d = {}
    for i, name in enumerate(metric.dictionary.to_pylist()):
        sel = codes == i
        if not sel.any():
            continue
        a = np.full((R, K), np.nan)
        a[run[sel], ep[sel]] = value[sel]
        out_d[str(name)] = a
    return out_d


def _run_panel(args: tuple[Panel, bool, str]) -> str:
    panel, quick, root = args
    cfg = panel.resolved(quick)
    out = Path(root) / "runs" / (panel.key + ("-quick" if quick else ""))
    run_experiment(cfg, out, resume=True)
    return str(out)


def _panel_dir(root: Path, panel: Panel, quick: bool) -> Path:
    return root / "runs" / (panel.key + ("-quick" if quick else ""))


def _slope(regret_mean: np.ndarray) -> float:
    K = regret_mean.size
    ks = np.unique(np.geomspace(max(10, K // 50), K - 1, 8).astype(int))
    ks = ks[regret_mean[ks] > 0]
    if ks.size < 2:
        return float("nan")
    return float(np.polyfit(np.log(ks + 1), np.log(regret_mean[ks]), 1)[0])


def _panel_data(root: Path, panel: Panel, quick: bool) -> dict:
    out = _panel_dir(root, panel, quick)
    curves = load_curves(out)
    summary = json.loads((out / "summary.json").read_text())
    return {"label": panel.title(quick), "curves": curves, "summary": summary,
            "v_star": summary["v_star"], "value": curves["value"], "error": curves["error"],
            "regret": curves["regret"], "dir": out}


def _fmt(x: float) -> str:
    return f"{x:.3g}"


def build_figure(spec: FigureSpec, root: Path, quick: bool) -> FigureResult:
    from pgexplore.plots import figures as plots

    t0 = time.time()
    figdir = root / "figures"
    figdir.mkdir(parents=True, exist_ok=True)
    stem = figdir / f"fig{spec.number.replace('.', '_')}-{spec.name}"
    images: list[Path] = []
    data: dict = {"figure": spec.number, "claim": spec.claim}
    holds = "n/a"
    if spec.kind in ("value", "regret"):
        p = _panel_data(root, spec.panels[0], quick)
        R, K = p["value"].shape
        if spec.kind == "value":
            ret = p["curves"]["ret"]
            fig = plots.value_figure(ret, p["v_star"], f"Figure {spec.number}: {spec.caption}")
            ma = plots.moving_average(ret, 10)
            q = max(1, K // 10)
            first, last = float(np.nanmean(ma[:, :q])), float(np.nanmean(ma[:, -q:]))
            verdict = (f"moving average of the episode values of state high rose from {_fmt(first)} "
                       f"(first {q} episodes) to {_fmt(last)} (last {q}); exact V*(high) = "
                       f"{_fmt(p['v_star'])}; mean exact value of pi_k at the end "
                       f"{_fmt(float(np.nanmean(p['value'][:, -1])))} over {R} runs")
            holds = "holds" if last > first else "does not hold"
            data.update({"ret": ret.tolist(), "v_star": p["v_star"]})
        else:
            fig = plots.regret_figure(p["regret"], f"Figure {spec.number}: {spec.caption}")
            s = _slope(p["regret"].mean(axis=0))
            verdict = f"fitted log-log slope of the mean regret {_fmt(s)} ({R} runs, {K} episodes)"
            holds = "holds" if s < 1 else "does not hold"
            data.update({"regret": p["regret"].tolist()})
        images += plots.save(fig, stem)
    elif spec.kind == "error-regret":
        panels = [_panel_data(root, panel, quick) for panel in spec.panels]
        fig = plots.error_regret_figure(panels, f"Figure {spec.number}: {spec.caption}",
                                    zoom=spec.options.get("zoom", False))
        images += plots.save(fig, stem)
        parts, improved = [], []
        for p in panels:
            e0, e1 = float(np.mean(p["error"][:, 0])), float(np.mean(p["summary"]["final_error"]))
            sd = float(np.std(p["summary"]["final_error"]))
            zero = int(np.sum(np.all(np.nan_to_num(p["curves"]["ret"]) == 0.0, axis=1)))
            R = p["error"].shape[0]
            txt = (f"{p['label']}: err_rho {_fmt(e0)} -> {_fmt(e1)} +- {_fmt(sd)}, regret slope "
                   f"{_fmt(_slope(p['regret'].mean(axis=0)))}")
            if zero:
                txt += f"; no reward ever seen (value part of the estimate 0) in {zero}/{R} runs"
            parts.append(txt)
            improved.append(e1 < 0.9 * e0)
            data[p["label"]] = {"value": p["value"].tolist(), "regret": p["regret"].tolist(),
                                "v_star": p["v_star"], "final_error": p["summary"]["final_error"]}
        verdict = "; ".join(parts)
        holds = "holds" if all(improved) else ("partly" if any(improved) else "does not hold")
        if spec.number == "6.8":
            s0 = panels[-1]
            zero = int(np.sum(np.all(np.nan_to_num(s0["curves"]["ret"]) == 0.0, axis=1)))
            holds = "holds" if zero == s0["error"].shape[0] and improved[0] else "partly"
    elif spec.kind == "mu":
        # The first panel runs at the thesis' budget; any further one at a larger budget.
        from pgexplore.exact.solver import solver
        from pgexplore.mdp.io import load_mdp

        panels = [_panel_data(root, panel, quick) for panel in spec.panels]
        ex = panels[0]["summary"]["exploration"]
        d_exact, dhat = np.array(ex["d_exact"]), np.array(ex["dhat"])
        mdp = load_mdp(spec.panels[0].config.mdp)
        g = mdp.gamma
        S = mdp.n_states
        n = np.arange(S)
        ideal = np.where(mdp.terminal, 0.0, g**n)
        ideal = ideal / ideal.sum()
        uniform = solver(mdp).visitation(np.full((S, mdp.n_actions), 1 / mdp.n_actions), g, 0)
        steps = tuple(s for s in spec.options["steps"] if s < d_exact.shape[1])
        ratio = np.array(ex["inner_ratio"], dtype=float)
        covers = [np.array(p["summary"]["exploration"]["d_exact"])[:, -1] for p in panels]
        extra = tuple((f"final cover, {p['label']}", c) for p, c in zip(panels[1:], covers[1:], strict=True))
        fig = plots.mu_figure(d_exact, dhat, steps, ideal, uniform,
                              f"Figure {spec.number}: {spec.caption}", inner_ratio=ratio, extra=extra)
        images += plots.save(fig, stem)
        deep = slice(2 * (S - 2) // 3, S - 1)
        first = d_exact[:, 0].mean(axis=0)
        verdict = (f"mass on the deepest third of the chain (states {deep.start}-{deep.stop - 1}): "
                   f"step 0 {first[deep].sum():.2e}, ideal {ideal[deep].sum():.2e}, uniform policy "
                   f"{uniform[deep].sum():.2e}; |K^n| (poorly visited states) "
                   f"{np.mean(ex['K_size'], axis=0)[0]:.1f} -> {np.mean(ex['K_size'], axis=0)[-1]:.1f}")
        verdicts = []
        for p, cover in zip(panels, covers, strict=True):
            e = p["summary"]["exploration"]
            mass = cover.mean(axis=0)[deep].sum()
            covered = mass >= 0.5 * ideal[deep].sum()
            verdicts.append("holds" if covered else ("partly" if mass > 10 * uniform[deep].sum()
                                                     else "does not hold"))
            r = np.array(e["inner_ratio"], dtype=float)
            # The first inner problem starts cold, from the uniform policy, with the largest K^n
            # (benchmarks/exploration/LOG.md, "the first inner problem"): its ratio is shown apart.
            split = (f" ({np.nanmean(r[:, 0]):.2f} at the first, cold-started step, "
                     f"{np.nanmean(r[:, 1:]):.2f} after it)"
                     if np.isfinite(r[:, :1]).any() and np.isfinite(r[:, 1:]).any() else "")
            verdict += (f"; {p['label']}: final cover {mass:.2e} ({verdicts[-1]}: at least half the "
                        f"ideal holds), inner ratio (1 = inner problem solved) "
                        f"{np.nanmean(r):.2f} over the steps taken{split}, exploration ended after "
                        f"{np.mean(e['members']) - 1:.1f} steps")
        holds = verdicts[0]
        if holds != "holds" and "holds" in verdicts:
            holds = "partly"
            verdict += (f". At the thesis' budget it does not hold; it holds at the budget of "
                        f"'{panels[verdicts.index('holds')]['label']}'")
        data.update({"d_exact": d_exact.tolist(), "dhat": dhat.tolist(), "ideal": ideal.tolist(),
                     "uniform": uniform.tolist(), "inner_ratio": ex["inner_ratio"]})
    elif spec.kind == "compare":
        # The first panel is the baseline (Algorithm 2), the others Algorithm 5, the first of
        # them at the thesis' budget and any further at the budget that the claim needs.
        panels = [_panel_data(root, panel, quick) for panel in spec.panels]
        fig = plots.compare_figure(panels, f"Figure {spec.number}: {spec.caption}")
        images += plots.save(fig, stem)
        finals = [np.array(p["summary"]["final_error"]) for p in panels]
        parts, better = [], []
        for p, f in zip(panels, finals, strict=True):
            solved = int(sum(p["summary"].get("solved", [])))
            parts.append(f"{p['label']}: final err_rho {_fmt(f.mean())} +- {_fmt(f.std())}, solved "
                         f"(err <= 0.1 V*) in {solved}/{f.size} runs")
        for p, f in zip(panels[1:], finals[1:], strict=True):
            # Holds only when the difference exceeds two standard errors (and 1% of the error).
            diff = finals[0].mean() - f.mean()
            se = np.sqrt(finals[0].var(ddof=1) / finals[0].size + f.var(ddof=1) / f.size)
            better.append(diff > max(2 * se, 0.01 * finals[0].mean()))
            parts.append(f"{p['label']} against {panels[0]['label']}: difference {_fmt(diff)} (two "
                         f"standard errors {_fmt(2 * se)}): {'better' if better[-1] else 'not better'}")
        verdict = "; ".join(parts)
        holds = "holds" if better[0] else ("partly" if any(better) else "does not hold")
        if not better[0] and any(better):
            verdict += (f". At the thesis' budget it does not hold; it holds at the budget of "
                        f"'{panels[1 + better.index(True)]['label']}'")
        for p, f in zip(panels, finals, strict=True):
            data[p["label"]] = {"error": p["error"].tolist(), "final_error": f.tolist()}
    elif spec.kind.startswith("cartpole"):
        verdict, holds = _cartpole(spec, root, quick, stem, images, data)
    else:
        raise ValueError(spec.kind)
    if spec.graph:
        images += _graph(spec.graph, figdir / f"fig{spec.number.replace('.', '_')}-graph")
    data_path = stem.with_suffix(".json")
    atomic_write_json(data_path, data)
    result = FigureResult(spec, images, data_path, verdict, holds, time.time() - t0,
                          COUNTS[quick], time.strftime("%Y-%m-%d %H:%M:%S %Z"))
    _write_record(result, figdir)
    return result


COUNTS = {True: "quick", False: "full (thesis counts)"}
_CARTPOLE: dict = {}


def _cartpole(spec, root, quick, stem, images, data):
    from pgexplore.experiments.cartpole import rollout_states, train
    from pgexplore.plots import figures as plots

    runs, episodes = (10, 300) if quick else (10, 1000)
    key = (runs, episodes)
    if key not in _CARTPOLE:
        cache = root / "runs" / f"cartpole-{runs}x{episodes}.npz"
        cache.parent.mkdir(parents=True, exist_ok=True)
        lengths, final = train(0, runs, episodes, alpha=2.0)
        states = rollout_states(type(final)(*(x[0] for x in final)), seed=1)
        atomic_write_npz(cache, {"lengths": lengths, "states": states})
        _CARTPOLE[key] = (lengths, states)
    lengths, states = _CARTPOLE[key]
    if spec.kind == "cartpole-curve":
        images += plots.save(plots.cartpole_curve(lengths, f"Figure {spec.number}: {spec.caption}"), stem)
        q = max(10, episodes // 20)
        a, b = lengths[:, :10].mean(), lengths[:, -q:].mean()
        data["balanced_timesteps"] = lengths.tolist()
        # Criterion: the last episodes balance at least 1.5 times as long as the first ten.
        return (f"balanced timesteps (mean of {runs} runs): first 10 episodes {a:.1f}, last {q} "
                f"{b:.1f} of the 200-step limit (criterion: at least 1.5 times the first ten)",
                "holds" if b >= 1.5 * a else "does not hold")
    images += plots.save(plots.cartpole_frames(states, f"Figure {spec.number}: {spec.caption}"), stem)
    gif = stem.with_suffix(".gif")
    plots.save_gif(states, gif)
    images.append(gif)
    data["states"] = states.tolist()
    return (f"greedy learned policy balanced {len(states) - 1} steps in the rendered episode",
            "n/a")


def _graph(spec: str, stem: Path) -> list[Path]:
    import shutil

    from pgexplore.mdp.graph import write_graph
    from pgexplore.mdp.io import load_mdp

    mdp = load_mdp(spec)
    write_graph(mdp, stem.with_suffix(".dot"))
    if shutil.which("dot") is None:
        return []
    return [write_graph(mdp, stem.with_suffix(".png")), write_graph(mdp, stem.with_suffix(".svg"))]


def reproduce(out: str | Path, quick: bool = False, only: list[str] | None = None, jobs: int = 1,
              log: Log = print) -> Path:
    """Run the chosen chapter-6 experiments, build their figures and write OUT/report.html
    with every figure OUT holds (this call's and earlier calls', module docstring)."""
    from pgexplore.experiments.progress import Eta, follow
    from pgexplore.report.html import write_report

    root = Path(out)
    specs = figures(only)  # an unknown figure is refused before anything is written
    root.mkdir(parents=True, exist_ok=True)
    t0 = time.time()
    panels = {p.key: p for s in specs for p in s.panels}
    todo = [(p, quick, str(root)) for p in panels.values()]
    configs = [p.resolved(quick) for p, *_ in todo]
    eta = Eta([c.runs * c.episodes for c in configs])
    follow(log, eta)
    if jobs > 1 and len(todo) > 1:
        import multiprocessing as mp

        with ProcessPoolExecutor(max_workers=jobs, mp_context=mp.get_context("spawn")) as pool:
            log(eta.line(0, f"running {len(todo)} experiments in {jobs} processes"))
            for k, path in enumerate(pool.map(_run_panel, todo)):
                log(eta.line(k + 1, f"ran {path}") if k + 1 < len(todo) else f"ran {path}")
    else:
        for k, item in enumerate(todo):
            log(eta.line(k, f"running {item[0].key} ({'quick' if quick else 'full'})"))
            _run_panel(item)
    eta.finish()
    built = {}
    for spec in specs:
        log(f"figure {spec.number}: {spec.caption}")
        built[spec.number] = build_figure(spec, root, quick)
    # every figure OUT holds, in the catalogue's order: this call's, then earlier calls'
    results = [r for spec in figures(None)
               if (r := built.get(spec.number) or _read_record(spec, root / "figures"))]
    kept = len(results) - len(built)
    header = {"version": __version__, "date": time.strftime("%Y-%m-%d %H:%M:%S %Z"),
              "machine": f"{platform.node()} ({platform.machine()}, {platform.processor() or 'cpu'}, "
                         f"Python {platform.python_version()})",
              "seconds": time.time() - t0,
              "settings": f"{COUNTS[quick]}, {len(built)} figure{'s' * (len(built) != 1)} built"
                          + (f", {kept} kept from earlier calls" if kept else "")}
    return write_report(root / "report.html", results, header)
