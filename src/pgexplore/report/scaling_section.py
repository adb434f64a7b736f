"""The benchmark page's DeepSea scaling section (``--scaling``): each family's figure
(``plots.scaling``) and the table of every method's slopes with their 95% intervals and its
walls per size."""

from __future__ import annotations

import html
from pathlib import Path

from pgexplore.experiments import measures
from pgexplore.experiments.scaling import FIT_FROM, MEASURES
from pgexplore.plots.matrix import family_name
from pgexplore.report.html import _img

TEXT = (
    "<p>How the cost of exploration grows with DeepSea's size N. Each panel: a measure's median "
    "over a method's runs at each N, in calls, with its 95% percentile-bootstrap bars; a hollow "
    "marker on the top edge: the median is not reached within the budget. Calls to first solve: "
    "the first call whose episode's policy has err &le; 0.1 V*(s0); calls to solve: the first "
    "after which every episode is; bsuite's learning time (deterministic DeepSea only): the "
    "first call at which fewer than 80% of the episodes so far were bad, an episode without the "
    "treasure (bsuite's <code>deep_sea/analysis.py</code>, threshold 0.8; the stochastic "
    "variant's bad episodes are moves left on the diagonal, which its returns do not show). "
    "Dashed: 2^N, bsuite's dithering line; dotted: N(N + 1), the reachable pairs, the cost of "
    "trying them one by one (slope 2).</p>"
    f"<p>Slope b: the least-squares slope of log median against log N over N &ge; {FIT_FROM}, "
    "with the 95% percentile-bootstrap interval (runs resampled within each size, "
    f"{measures.RESAMPLES:,} resamples, seed {measures.SEED}); sizes whose median is not "
    "reached are left out of the fit and named, "
    "and a resample with such a size among the fitted ones has slope inf. Wall: the seconds "
    "of each size's cell (all its runs), on the machine the provenance names.</p>")


def _slope(m: dict | None) -> str:
    if m is None:
        return "-"
    b, (lo, hi) = m["slope"], m["slope_ci95"]
    if b != b:
        return "-" if not m["unreached"] else f"not reached at N = {_sizes(m['unreached'])}"
    text = f"{b:.2f} <span class='ci'>[{lo:.2f}–{hi:.2f}]</span>"
    text += f" <span class='ci'>(N {m['fit_sizes'][0]}–{m['fit_sizes'][-1]})</span>"
    if m["unreached"]:
        text += f"<br><span class='ci'>not reached at N = {_sizes(m['unreached'])}</span>"
    return text


def _sizes(ns: list[int]) -> str:
    return ", ".join(str(n) for n in ns)


def scaling_html(entries: list[dict], out: Path) -> str:
    """The section: the text, then per (family, setting) its figure and slope table."""
    from pgexplore.plots.scaling import scaling_plot

    parts = ["<section><h2>DeepSea: how the cost of exploration grows with N</h2>", TEXT]
    for family, setting in dict.fromkeys((e["family"], e["setting"]) for e in entries):
        mine = [e for e in entries if (e["family"], e["setting"]) == (family, setting)]
        png = next(p for p in scaling_plot(mine, family, setting, out / f"scaling_{family}")
                   if p.suffix == ".png")
        names = [n for n in MEASURES if any(n in e["measures"] for e in mine)]
        head = ("<tr><th>method</th>" + "".join(f"<th>slope b, {html.escape(MEASURES[n][1])}</th>"
                                                 for n in names)
                + "<th>runs</th><th>wall per size (s)</th></tr>")
        body = "".join(
            f"<tr><td>{html.escape(e['algorithm'])}</td>"
            + "".join(f"<td>{_slope(e['measures'].get(n))}</td>" for n in names)
            + f"<td>{_sizes(sorted(set(e['runs'])))}</td><td>"
            + ", ".join(f"N {n}: {w:,.0f}" for n, w in zip(e["sizes"], e["wall_s"], strict=True))
            + "</td></tr>" for e in mine)
        parts.append(f"<h3>{html.escape(family_name(family))}, {setting} setting</h3>{_img(png)}"
                     f"<table class='cells'>{head}{body}</table>")
    return "".join(parts) + "</section>"
