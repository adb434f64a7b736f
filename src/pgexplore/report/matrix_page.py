"""``pgexplore benchmark``'s offline page: the matrix, each family's figures, every cell.

The matrix has one row per MDP and one column per method; a cell reads "runs solved ·
median calls to solve" over its 95% interval, bold where the method ties for best
(``experiments.benchmark_table``). The page states the provenance of the measurements once
and marks every cell measured otherwise (another pgexplore, commit, library or core count).
"""

from __future__ import annotations

import collections
import html
import json
from pathlib import Path

from pgexplore.experiments.matrix_table import (
    COLUMNS,
    display_row,
    matrix,
    row_label,
    sorted_rows,
)
from pgexplore.experiments.provenance import COMPARED, differing
from pgexplore.experiments.store import atomic_write_bytes
from pgexplore.report.html import PROBE, STYLE, _img

PAGE_STYLE = STYLE + """
body { max-width: 1400px; }
table.matrix { font-size: 12px; } table.matrix td, table.matrix th { padding: .25em .45em; }
table.matrix td { white-space: nowrap; text-align: right; vertical-align: top; }
table.matrix td:first-child { text-align: left; }
.ci { color: #555; font-size: 11px; }
.best { font-weight: bold; }
.mark { color: #D55E00; } .noise { color: #0072B2; }
.legend { font-size: 12px; color: #333; }
table.cells { font-size: 11px; } table.cells td { white-space: nowrap; }
"""

# Lets a headless browser report the matrix's layout: its width against the page's, and the
# most text lines any of its cells takes.
LAYOUT_PROBE = """
window.addEventListener('load', function () {
  var t = document.querySelector('table.matrix');
  var lines = 0;
  t.querySelectorAll('td, th').forEach(function (c) {
    var lh = parseFloat(getComputedStyle(c).lineHeight) || 1.4 * parseFloat(getComputedStyle(c).fontSize);
    var pad = parseFloat(getComputedStyle(c).paddingTop) + parseFloat(getComputedStyle(c).paddingBottom);
    lines = Math.max(lines, Math.round((c.clientHeight - pad) / lh));
  });
  document.body.setAttribute('data-layout', JSON.stringify({
    matrix: t.getBoundingClientRect().width, page: document.body.clientWidth, lines: lines}));
});
"""

MEASURES = (
    "<p>Every method on the same sampler from an s0-reset model: one call is one reset of the "
    "real model, every call counted. Every measure is read from the exact error "
    "err(&pi;<sub>k</sub>) (1.29) of every episode's policy, none from a grid. Calls to solve: "
    "the first call after which err &le; 0.1 V*(s0) in every later episode to the end of the "
    "budget (median over runs; a run not solved counts as never, and the cell shows only the "
    "runs solved where most runs are not). Runs solved: the method's final policy has err "
    "&le; 0.1 V*(s0). Regret (1.30): the sum over every episode of err(&pi;<sub>k</sub>). "
    "Intervals are 95%: Wilson's for the runs solved, the percentile bootstrap over runs "
    "(10,000 resamples, seed 0) for the median calls and the mean regret, Student's t for "
    "the regret curves' bands. Lower bound (crossroads): 1 + H (A - 1)/2 episodes. DeepSea "
    "score (bsuite): share of runs solved within min(2^N + 100, 10,000) calls.</p>"
    "<p>Each matrix cell: runs solved &middot; median calls to solve, and below it the "
    "median's 95% interval. <b>Bold</b>: tied for best in its row (the fewest median calls, "
    "and every method whose interval overlaps that one's). explore and maxent, which "
    "reuse their exploration, are measured on the task policy they learn while they explore, "
    "not on their exploring episodes' policies; every other method, pcpg included, on the "
    "policy each episode executes (docs/baselines.md, \"Which policy\").</p>")


FINITE_MEASURES = (
    "<p><b>The finite-horizon setting</b> (<code>--setting finite</code>): every episode runs "
    "exactly H steps (H beside each row), gamma = 1, and each method runs in its published "
    "finite-horizon form, a rule per step h. err(&pi;<sub>k</sub>) is V*<sub>0</sub>(s0) - "
    "V<sup>&pi;<sub>k</sub></sup><sub>0</sub>(s0), the executed plan's exact H-step value "
    "by backward induction, in the MDP's own reward units (not (1.11)'s normalized ones); "
    "V*(s0) below means V*<sub>0</sub>(s0), and the regret is the sum of these errors. These "
    "numbers do not compare with the discounted matrix's.</p>")


def _reference(table: list[dict]) -> dict:
    """The provenance most cells share (the date aside)."""
    counts = collections.Counter(json.dumps({k: r.get("provenance", {}).get(k) for k in COMPARED})
                                 for r in table)
    return json.loads(counts.most_common(1)[0][0])


def _odd(r: dict, reference: dict) -> list[str]:
    prov = r.get("provenance") or {}
    return sorted(set(differing(reference, prov)) | set(prov.get("mixed", [])))


def random_rewards(spec: str) -> bool:
    """Whether the row's MDP draws its rewards at random (Gaussian noise on r(s, a))."""
    from pgexplore.mdp.io import load_mdp

    return getattr(load_mdp(spec), "reward_noise", None) is not None


def _matrix_html(table: list[dict], marked: set[tuple[str, str]]) -> str:
    header, rows = matrix(table)
    algorithms = header[3:]
    out = ["<table class='matrix'><tr>" + "".join(f"<th>{html.escape(h)}</th>" for h in header)
           + "</tr>"]
    for mdp, budget, bound, cells in rows:
        noisy = "<span class='noise' title='random rewards'>&Dagger;</span>" if random_rewards(mdp) else ""
        tds = [f"<td>{html.escape(row_label(table, mdp))}{noisy}</td><td>{budget}</td><td>{bound}</td>"]
        for a, cell in zip(algorithms, cells, strict=True):
            if cell is None:
                tds.append("<td>-</td>")
                continue
            solved, median, ci, best = cell
            text = html.escape(solved + (f" · {median}" if median else ""))
            mark = "<span class='mark'>&dagger;</span>" if (mdp, a) in marked else ""
            below = f"<br><span class='ci'>{html.escape(ci)}</span>" if ci else ""
            tds.append(f"<td><span class='{'best' if best else ''}'>{text}</span>{mark}{below}</td>")
        out.append("<tr>" + "".join(tds) + "</tr>")
    legend = ("<p class='legend'><span class='noise'>&Dagger;</span> random rewards: the row "
              "draws r(s, a) with Gaussian noise (its moves slip at random too); the measures are "
              "read from the exact err(&pi;<sub>k</sub>) of the mean reward, never from the "
              "noisy returns. <span class='mark'>&dagger;</span> measured otherwise (below the "
              "provenance).</p>")
    return "".join(out) + "</table>" + legend


def _cells_html(table: list[dict]) -> str:
    body = "".join("<tr>" + "".join(f"<td>{html.escape(v)}</td>" for v in display_row(r)) + "</tr>"
                   for r in sorted_rows(table))
    return ("<table class='cells'><tr>" + "".join(f"<th>{html.escape(c)}</th>" for c in COLUMNS)
            + f"</tr>{body}</table>")


def _provenance_html(table: list[dict], reference: dict, marked: set) -> str:
    dates = sorted({d for r in table if (d := (r.get("provenance") or {}).get("date"))})
    when = "unknown dates" if not dates else dates[0] if len(dates) == 1 else f"{dates[0]} to {dates[-1]}"
    text = ", ".join(f"{k} {reference.get(k)}" for k in COMPARED) + f", measured {when}"
    # the cells measured otherwise, grouped by their provenance (one line per group: a list of
    # every cell filled a screen when a whole method was measured on another commit)
    groups: dict[str, list[str]] = {}
    for r in sorted_rows(table):
        if (r["mdp"], r["algorithm"]) in marked:
            prov = r.get("provenance") or {}
            fields = ", ".join(f"{k} {prov.get(k)}" for k in _odd(r, reference))
            groups.setdefault(fields, []).append(f"{r['algorithm']} on {r['mdp']}")
    lines = "".join(
        f"<li>{html.escape(fields)}: {len(cells)} cell{'s' if len(cells) > 1 else ''} "
        f"<details><summary>which</summary>{html.escape('; '.join(cells))}</details></li>"
        for fields, cells in groups.items())
    note = (f"<div class='mark'>&dagger; measured otherwise:<ul>{lines}</ul></div>" if groups
            else "<p>Every cell has this provenance.</p>")
    meaning = ("<p class='legend'>commit: the git commit of the pgexplore checkout that measured "
               "the cells; <code>+dirty</code> after it: that checkout had changes not yet "
               "committed (the code that ran is that commit plus those changes); None: not run "
               "from a git checkout (an installed package, or a cell measured before commits "
               "were recorded). cores: the CPU cores JAX saw. <code>pgexplore benchmark</code> with a new "
               "<code>--out</code>, from a clean checkout, measures every cell with one "
               "provenance.</p>")
    return f"<p>Provenance: {html.escape(text)}.</p>{note}{meaning}"


def _method_settings_html(table: list[dict], settings: dict) -> str:
    """Each method's options as its cells ran them: its config's defaults with the grid's
    ``--set`` options that belong to it."""
    from pgexplore.engine import registry
    from pgexplore.engine.options import defaults

    given = settings.get("options") or {}
    rows = []
    for algorithm in dict.fromkeys(r["algorithm"] for r in sorted_rows(table)):
        if algorithm not in registry.names():
            continue
        own = defaults(registry.get(algorithm).config)
        own.update({k: v for k, v in given.items() if k in own})
        text = ", ".join(f"{k} = {v}" for k, v in own.items() if k not in ("episodes", "runs"))
        rows.append(f"<tr><td>{html.escape(algorithm)}</td><td>{html.escape(text)}</td></tr>")
    return ("<section><h2>Each method's settings</h2><p>Every method runs with these on every "
            "row (no per-row option).</p><table><tr><th>method</th><th>options</th></tr>"
            + "".join(rows) + "</table></section>")


def _interval_text(v: list) -> str:
    pe, lo, hi = v
    return f"{pe:.3f}" + ("" if lo != lo else f" <span class='ci'>[{lo:.3f}–{hi:.3f}]</span>")


def aggregates_html(agg: dict | None, out: Path, stem: str = "profile") -> str:
    """The aggregates section (``experiments.aggregates``): the performance profile's figure
    and values at tau = 1, 2, 5, 10, the IQM of the normalized scores and the probability of
    improvement, each with its 95% interval; a line saying why where there are none."""
    from pgexplore.experiments.aggregates import TAUS
    from pgexplore.plots.matrix import profile_plot

    if agg is None:
        return ("<section><h2>Across rows</h2><p>No aggregates: they need at least two methods "
                "on at least two common rows.</p></section>")
    png = next(p for p in profile_plot(agg, out / stem) if p.suffix == ".png")
    tau = agg["tau"]
    at = [tau.index(t) for t in TAUS]
    how = (f"runs resampled within each row (the first {agg['runs']} runs of every cell)"
           if agg["per_run"] else
           "rows resampled, one score a cell (its mean: these cells hold no per-run regrets); "
           "the probability of improvement is then the share of rows, with no interval")
    head = ("<tr><th>method</th>" + "".join(f"<th>&rho;({t:g})</th>" for t in TAUS)
            + "<th>IQM of the normalized score</th>"
            + f"<th>P({html.escape(agg['improvement']['of'])} &gt; method)</th></tr>")
    body = []
    for method, prof in agg["profile"].items():
        rho = "".join(f"<td>{prof['value'][i]:.2f} <span class='ci'>[{prof['lo'][i]:.2f}–"
                      f"{prof['hi'][i]:.2f}]</span></td>" for i in at)
        poi = agg["improvement"]["over"].get(method)
        body.append(f"<tr><td>{html.escape(method)}</td>{rho}<td>{_interval_text(agg['iqm'][method])}"
                    f"</td><td>{'-' if poi is None else _interval_text(poi)}</td></tr>")
    left = (f" Left out, for a method without a cell there: {html.escape(', '.join(agg['left_out']))}."
            if agg["left_out"] else "")
    return (
        "<section><h2>Across rows: how often each method is near the best</h2>"
        f"<p>Over the {len(agg['rows'])} rows where every method has a cell.{left} "
        "<b>Performance profile</b> (Dolan and Moré 2002): a method's ratio on a row is its mean "
        "regret (1.30) over the row's best (the lowest mean regret of any method there); "
        "&rho;(&tau;) is the share of rows where the ratio is at most &tau;, drawn exactly at "
        "every step; its interval keeps the row's best at its point estimate, so near &tau; = 1 "
        "the best method's interval reaches low (a resample of its runs can land above its own "
        "mean). <b>Normalized score</b> of a run: 1 - regret / (V*(s0) K), the mean share "
        "of V*(s0) its episodes' policies reached over the budget of K calls (1: optimal from "
        "the first call); <b>IQM</b>: its interquartile mean over runs and rows. "
        "<b>P(X &gt; Y)</b>: per row, the chance that a run of X scores higher than one of Y "
        "(ties half), averaged over rows, for the method with the highest IQM. Computed with "
        f"rliable (Agarwal et al. 2021); 95% intervals by its stratified bootstrap, {how}, "
        f"{agg['reps']:,} resamples, seed {agg['seed']}.</p>{_img(png)}"
        f"<table class='cells'>{head}{''.join(body)}</table></section>")


def write_benchmark_page(out: Path, table: list[dict], settings: dict, agg: dict | None = None,
                         scaling: list[dict] | None = None) -> Path:
    """Write each family's figures and ``out``/benchmark.html (atomic); returns the page.
    ``agg``: the aggregates across rows (``experiments.aggregates.aggregate``), or None;
    ``scaling``: the scaling grid's entries (``experiments.scaling.scaling_table``), its section
    (``report.scaling_section``), or None."""
    from pgexplore.plots.matrix import calls_to_solve_plot, family_name, regret_plot
    from pgexplore.report.scaling_section import scaling_html

    quick = bool(settings.get("quick"))
    finite = settings.get("setting") == "finite"
    reference = _reference(table)
    marked = {(r["mdp"], r["algorithm"]) for r in table if _odd(r, reference)}
    sections = []
    for family in dict.fromkeys(r["family"] for r in sorted_rows(table)):
        rows = [r for r in table if r["family"] == family]
        name = family_name(family)
        for what, plot, stem in (("calls to solve", calls_to_solve_plot, "calls_to_solve"),
                                 ("regret", regret_plot, "regret")):
            images = plot(rows, family, out / f"{stem}_{family}")
            png = next(p for p in images if p.suffix == ".png")
            sections.append(f"<section><h2>{html.escape(name)}: {what}</h2>{_img(png)}</section>")
    grid = " (DeepSea's scaling)" if settings.get("scaling") else ""
    title = ("pgexplore benchmark" + grid + (", finite horizon" if finite else "")
             + (" (quick grid)" if quick else ""))
    heading = ("Exploration from s0: pgexplore's methods and the baselines" + grid
               + (", finite-horizon setting" if finite else "")
               + (" &mdash; quick grid (4 runs a cell, reduced budgets): not the full benchmark"
                  if quick else ""))
    parts = [f"<!DOCTYPE html><html lang='en'><head><meta charset='utf-8'><title>{title}</title>"
             f"<style>{PAGE_STYLE}</style><script>{PROBE}</script><script>{LAYOUT_PROBE}</script>"
             f"</head><body><header><h1>{heading}</h1>", MEASURES,
             FINITE_MEASURES if finite else "",
             _provenance_html(table, reference, marked), _matrix_html(table, marked), "</header>",
             aggregates_html(agg, out), scaling_html(scaling, out) if scaling else "", *sections,
             "<section><h2>Every cell</h2><p>regret / (V* K): the regret (1.30) over the budget's "
             "K calls as a share of V*(s0) times K, the mean shortfall of an episode: comparable "
             "across MDPs, where the plain regret is on each MDP's own reward scale (RiverSwim's "
             "10,000 makes it 1e5-1e6).</p>" + _cells_html(table) + "</section>",
             _method_settings_html(table, settings),
             "<section><h2>Settings</h2><pre>" + html.escape(json.dumps(settings, indent=1))
             + "</pre></section></body></html>"]
    path = out / "benchmark.html"
    atomic_write_bytes(path, "\n".join(parts).encode())
    return path
