"""``pgexplore compare --out FILE.html``: the entries side by side as an offline page in the
benchmark page's look: a title, how each column is read, the table, each entry's settings,
the aggregates across rows where there are several (``experiments.aggregates``) and the plot.
"""

from __future__ import annotations

import html
import tempfile
from pathlib import Path

from pgexplore.experiments.store import atomic_write_bytes
from pgexplore.report.html import PROBE, _img
from pgexplore.report.matrix_page import PAGE_STYLE, aggregates_html

COLUMNS = ("entry", "runs", "solved (95%)", "calls to solve (95%)", "first solve", "regret (95%)")

REGRET = {"full": "full (1.30): the sum over episodes of err(&pi;<sub>k</sub>)",
          "truncated": "truncated (5.2): the sum over episodes of V*(&rho;) - V<sub>H</sub>"
                       "<sup>&pi;<sub>k</sub></sup>(&rho;), the value of the first H steps only, "
                       "so it is not comparable with a full regret"}


def _count(x: float) -> str:
    return "-" if x != x else "never" if x == float("inf") else f"{x:,.6g}"


def cells(row: dict) -> list[str]:
    """A row as text, in COLUMNS order: "not solved" (with how many runs were) where the median
    run never stays solved, never ``inf``."""
    lo, hi = row["solved_share_ci95"]
    solved = f"{row['solved_share']:.0%} ({lo:.0%}-{hi:.0%})"
    median = row["median_calls_to_solve"]
    if median == float("inf"):
        share = round(row["solved_share"] * row["runs"])
        solve = f"not solved ({share} of {row['runs']} runs end solved)"
    elif median != median:
        solve = "- (no err measured)"
    else:
        clo, chi = row["median_calls_to_solve_ci95"]
        solve = f"{_count(median)} ({_count(clo)}-{_count(chi)})"
        res = row["calls_to_solve_resolution"]
        if res and res == res:
            solve += f", read every {res:,.0f} calls"
    rlo, rhi = row["regret_mean_ci95"]
    regret = ("-" if row["regret_mean"] != row["regret_mean"] else
              f"{row['regret_mean']:,.4g} ({rlo:,.4g}-{rhi:,.4g}), {row['regret']}")
    return [row["label"], str(row["runs"]), solved, solve,
            _count(row["median_calls_to_first_solve"]), regret]


def _settings_html(settings: list[dict], rows: list[dict]) -> str:
    lines = []
    for row, run in zip(rows, settings, strict=True):
        text = ", ".join(f"{k} = {v}" for k, v in run.items())
        lines.append(f"<tr><td>{html.escape(row['label'])}</td><td>{html.escape(text)}</td></tr>")
    return ("<section><h2>Each entry's settings</h2><p>As its config.toml records them.</p>"
            "<table class='cells'><tr><th>entry</th><th>settings</th></tr>" + "".join(lines)
            + "</table></section>")


def write_compare_page(path: Path, rows: list[dict], settings: list[dict], metric: str,
                       label: str, plot) -> Path:
    """Write ``path`` (atomic). ``rows``: ``compare.measure``'s, ``settings``: each entry's run
    settings, ``plot(png_path)``: draws the curves of ``metric`` (axis ``label``)."""
    from pgexplore.experiments.aggregates import aggregate

    mdps = list(dict.fromkeys(r["mdp"] for r in rows))
    kinds = sorted({r["regret"] for r in rows})
    once = len({(r["mdp"], r["algorithm"]) for r in rows}) == len(rows)
    agg = aggregate(rows) if len(mdps) > 1 and kinds == ["full"] and once else None
    with tempfile.TemporaryDirectory() as work:  # the figures, embedded in the page
        image = _img(plot(Path(work) / "compare.png"))
        across = (aggregates_html(agg, Path(work), "profile") if agg is not None else
                  "<section><h2>Across rows</h2><p>No aggregates: they need entries of at least "
                  "two methods on at least two MDPs, one entry per method and MDP, every one "
                  "measured with the full regret (1.30, <code>run --regret full</code>).</p>"
                  "</section>")
    head = "".join(f"<th>{html.escape(c)}</th>" for c in COLUMNS)
    body = "".join("<tr>" + "".join(f"<td>{html.escape(c)}</td>" for c in cells(r)) + "</tr>"
                   for r in rows)
    title = f"pgexplore compare: {len(rows)} entr{'y' if len(rows) == 1 else 'ies'} on " + ", ".join(mdps)
    measures = (
        "<p>Each column, as it is read. <b>runs</b>: the entry's runs (a benchmark's groups "
        "pooled). <b>solved</b>: the share of runs whose final policy has err &le; 0.1 "
        "V*(&rho;), with Wilson's 95% interval. <b>calls to solve</b>: the median over runs of "
        "the first call after which err(&pi;<sub>k</sub>) (1.29) &le; 0.1 V*(&rho;) in every "
        "later episode, with the percentile bootstrap's 95% interval over runs (10,000 "
        "resamples, seed 0); exact where the run measured err at every episode, else read on "
        "its metric grid and said so (the value is then at most one spacing late). Where most "
        "runs never stay solved, the median is not reached: <i>not solved</i>. <b>first "
        "solve</b>: the median first call whose policy has err &le; 0.1 V*(&rho;) (never: most "
        "runs never got there). <b>regret</b>: the mean over runs of the run's own regret, with "
        "the bootstrap's 95% interval; it is the "
        + "; or the ".join(REGRET[k] for k in kinds if k in REGRET)
        + ".</p>")
    parts = [f"<!DOCTYPE html><html lang='en'><head><meta charset='utf-8'><title>{html.escape(title)}"
             f"</title><style>{PAGE_STYLE}</style><script>{PROBE}</script></head><body><header>"
             f"<h1>{html.escape(title)}</h1>", measures,
             f"<table class='cells'><tr>{head}</tr>{body}</table></header>",
             f"<section><h2>{html.escape(label)} against the calls</h2><p>Mean over runs and its "
             "pointwise Student-t 95% band, clipped to the quantity's range (err and the regret "
             "are at least 0, the value at most V*(&rho;)).</p>" + image + "</section>",
             across, _settings_html(settings, rows), "</body></html>"]
    atomic_write_bytes(path, "\n".join(parts).encode())
    return path
