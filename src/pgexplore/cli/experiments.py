"""``reproduce``, ``sweep``, ``benchmark`` and ``bench``: the many-run commands."""

from __future__ import annotations

import json
import sys
from pathlib import Path
from typing import Annotated

import typer
from rich.table import Table

from pgexplore.cli.common import (
    Opt,
    app,
    parse_settings,
    progress_log,
    require,
    text_console,
    with_config_file,
)
from pgexplore.engine.records import plotted
from pgexplore.errors import InvalidArgumentError
from pgexplore.experiments.jsontext import strict_json


@app.command()
@with_config_file
def reproduce(
    quick: Annotated[bool, Opt("--quick", help="fewer runs and episodes (about 80 s on 2 cores)")] = False,
    only: Annotated[list[str] | None, Opt("--only", help="figure number or name (repeatable)")] = None,
    out: Annotated[Path, Opt("--out", help="output directory")] = Path("reproduce"),
    jobs: Annotated[int, Opt("--jobs", help="processes running experiments in parallel")] = 1,
) -> None:
    """Re-run every chapter-6 experiment and write figures and OUT/report.html."""
    from pgexplore.report.reproduce import reproduce as run_reproduce

    require(jobs >= 1, f"--jobs {jobs} must be at least 1")
    path = run_reproduce(out, quick=quick, only=only, jobs=jobs, log=progress_log())
    typer.echo(f"wrote {path}")


@app.command()
def sweep(
    file: Annotated[Path | None, typer.Argument(metavar="[FILE.toml]", help="sweep definition")] = None,
    backend: Annotated[str, Opt(help="local | ray")] = "local",
    address: Annotated[str | None, Opt(help="Ray cluster address (default: auto)")] = None,
    out: Annotated[Path, Opt("--out", help="directory of the cells")] = Path("sweep"),
    summary: Annotated[Path | None, Opt("--summary", help="print the table of a sweep DIR")] = None,
    as_json: Annotated[bool, Opt("--json", help="with --summary: JSON on stdout")] = False,
    resume: Annotated[bool, Opt("--resume", help="continue the sweep OUT holds (an error if "
                                                 "none); a plain re-run continues too")] = False,
) -> None:
    """Run a TOML grid of `run` options (one results directory per cell), or summarize one."""
    from pgexplore.experiments.sweep import run_sweep, summarize_sweep

    if summary is None:
        if file is None:
            raise InvalidArgumentError("give a sweep FILE.toml, or --summary DIR")
        err = text_console(stderr=True)
        run_sweep(file, out, backend=backend, address=address, log=lambda m: err.print(m),
                  resume=resume)
        summary = out
    rows = summarize_sweep(summary)
    if as_json:
        sys.stdout.write(json.dumps(strict_json(rows), allow_nan=False) + "\n")
        return
    table = Table(title=f"sweep {summary}")
    cols = [k for k in rows[0] if k not in ("status",)] + ["status"] if rows else []
    for c in cols:
        table.add_column(c)
    for row in rows:
        table.add_row(*[f"{row[c]:.4g}" if isinstance(row.get(c), float) else str(row.get(c, ""))
                        for c in cols])
    text_console(width=200).print(table)


@app.command()
@with_config_file
def benchmark(
    quick: Annotated[bool, Opt("--quick", help="a small grid, 4 runs per cell (minutes)")] = False,
    only: Annotated[list[str] | None, Opt("--only", help="an algorithm, MDP family or row "
                                                         "(repeatable)")] = None,
    runs: Annotated[int | None, Opt("--runs", help="runs per cell (default 20; quick 4)")] = None,
    out: Annotated[Path, Opt("--out", help="output directory (resumable)")] = Path("benchmark"),
    jobs: Annotated[int, Opt("--jobs", help="processes running cells in parallel")] = 1,
    backend: Annotated[str, Opt(help="local | ray")] = "local",
    address: Annotated[str | None, Opt(help="Ray cluster address (default: auto)")] = None,
    as_json: Annotated[bool, Opt("--json", help="the table as JSON on stdout")] = False,
    markdown: Annotated[bool, Opt("--markdown", help="the summary and the full table as Markdown")] = False,
    set_: Annotated[list[str] | None, Opt("--set", help="KEY=VALUE: a method option for every "
                                                        "cell of a method that takes it, or "
                                                        "METHOD.KEY=VALUE for that method's "
                                                        "(repeatable; use a new --out)")] = None,
    remeasure: Annotated[bool, Opt("--remeasure", help="run again the cells of OUT measured on "
                                                       "the old metric grid")] = False,
) -> None:
    """Algorithms x exploration MDPs from s0 on one sampler: calls to solve, runs solved and
    regret, each read from the error of every episode, with 95% intervals; writes
    OUT/benchmark.html, .json, .parquet and plots."""
    from pgexplore.experiments.matrix import run_benchmark
    from pgexplore.experiments.matrix_table import markdown_table, pivot_markdown

    require(jobs >= 1, f"--jobs {jobs} must be at least 1")
    require(runs is None or runs >= 1, f"--runs {runs} must be at least 1")
    options = parse_settings(set_ or [])
    table = run_benchmark(out, quick=quick, only=only, runs=runs, backend=backend, jobs=jobs,
                          address=address, log=progress_log(as_json), options=options,
                          remeasure=remeasure)
    if as_json:
        sys.stdout.write(json.dumps(strict_json(table), allow_nan=False) + "\n")
    elif markdown:
        sys.stdout.write(pivot_markdown(table) + "\n" + markdown_table(table))
    else:
        typer.echo(pivot_markdown(table) + f"wrote {out / 'benchmark.html'}")


@app.command()
@with_config_file
def bench(
    quick: Annotated[bool, Opt("--quick", help="smaller workloads, no end-to-end runs")] = False,
    as_json: Annotated[bool, Opt("--json", help="JSON on stdout")] = False,
    from_json: Annotated[Path | None, Opt("--from-json", help="print a saved --json run")] = None,
    markdown: Annotated[bool, Opt("--markdown", help="a Markdown table (for RESULTS.md)")] = False,
    plot: Annotated[Path | None, Opt("--plot", help="write the scaling rows' log-log plot here")] = None,
    only: Annotated[list[str] | None, Opt("--only", help="a row group (repeatable): engine, "
                                          "compile, random-large, end-to-end, scaling, exact, "
                                          "at-scale, planners, commands, errors")] = None,
) -> None:
    """Time the engine against the in-repo NumPy reference, side by side in one run."""
    from pgexplore.speed import run_all

    if from_json is not None:
        try:
            rows = json.loads(from_json.read_text())
        except (OSError, ValueError) as exc:
            raise InvalidArgumentError(f"cannot read benchmark results {from_json}: {exc}") from exc
    else:
        rows = run_all(quick, tuple(only or ()))
    if plot is not None:
        from pgexplore.speed import scaling_plot

        scaling_plot(rows, str(plot))
    if as_json:
        sys.stdout.write(json.dumps(strict_json(rows), allow_nan=False) + "\n")
        return
    cols = ["workload", "env_steps", "seconds", "steps_per_s", "episodes_per_s",
            "ratio_to_reference", "ratio_to_plain", "metrics_share", "metrics_share_wall", "compile_s",
            "peak_mb", "note"]

    def cell(row: dict, c: str) -> str:
        v = row.get(c, "")
        if v is None or (isinstance(v, float) and v != v):
            return "-"
        return f"{v:,.3g}" if isinstance(v, float) else str(v)

    if markdown:
        lines = ["| " + " | ".join(cols) + " |", "|" + " --- |" * len(cols)]
        lines += ["| " + " | ".join(cell(row, c) for c in cols) + " |" for row in rows]
        sys.stdout.write("\n".join(lines) + "\n")
        return
    table = Table(title="pgexplore bench" + (" (quick)" if quick else ""))
    for c in cols:
        table.add_column(c)
    for row in rows:
        table.add_row(*[cell(row, c) for c in cols])
    text_console(width=200).print(table)




def _interval(value: float, ci: list, fmt: str = "{:,.4g}") -> str:
    def one(x):
        return "-" if x is None or x != x else ("inf" if x == float("inf") else fmt.format(x))

    return f"{one(value)} ({one(ci[0])}-{one(ci[1])})"


@app.command()
def compare(
    dirs: Annotated[list[Path], typer.Argument(metavar="DIR...", help="results directories: runs, "
                                               "sweeps or benchmarks")],
    metric: Annotated[str, Opt("--metric", help="the plotted curve: " + " | ".join(plotted()))] = "error",
    out: Annotated[Path | None, Opt("--out", help="write the plot: FILE.png, or FILE.html with "
                                    "the table")] = None,
    allow_different_mdps: Annotated[bool, Opt("--allow-different-mdps",
                                              help="compare directories of different MDPs")] = False,
    as_json: Annotated[bool, Opt("--json", help="the table as JSON on stdout")] = False,
) -> None:
    """Put results directories side by side: runs solved, median calls to solve and regret,
    each with its 95% interval, and one plot of their curves (mean and band)."""
    import base64
    import html
    import tempfile

    from pgexplore.experiments import compare as comparing

    require(metric in plotted(), f"--metric {metric!r} must be one of {', '.join(plotted())}")
    require(out is None or out.suffix.lower() in (".png", ".html"),
            f"--out {out}: write a .png or an .html")
    found = comparing.compare(dirs, allow_different_mdps)
    loaded = [comparing.load(e) for e in found]  # each directory's curves read once
    rows = [comparing.measure(e, data) for e, data in zip(found, loaded, strict=True)]
    columns = ("entry", "runs", "solved (95%)", "median calls to solve (95%)", "regret (95%)")

    def cells(row: dict) -> list[str]:
        res = row["calls_to_solve_resolution"]
        solve = _interval(row["median_calls_to_solve"], row["median_calls_to_solve_ci95"],
                          "{:,.6g}")
        if res and res == res:
            solve += f", read every {res:,.0f} calls"
        return [row["label"], str(row["runs"]),
                _interval(row["solved_share"], row["solved_share_ci95"], "{:.0%}"), solve,
                _interval(row["regret_mean"], row["regret_mean_ci95"]) + f", {row['regret']}"]

    if out is not None:
        png = out if out.suffix.lower() == ".png" else Path(tempfile.mkdtemp()) / "compare.png"
        comparing.plot(found, metric, png, loaded)
        if out.suffix.lower() == ".html":
            head = "".join(f"<th>{html.escape(c)}</th>" for c in columns)
            body = "".join("<tr>" + "".join(f"<td>{html.escape(c)}</td>" for c in cells(r))
                           + "</tr>" for r in rows)
            image = base64.b64encode(png.read_bytes()).decode()
            out.write_text(f"<!doctype html><meta charset='utf-8'><title>pgexplore compare</title>"
                           f"<table border=1 cellpadding=4><tr>{head}</tr>{body}</table>"
                           f"<p><img alt='{html.escape(metric)} against calls, mean and 95% band' "
                           f"src='data:image/png;base64,{image}'></p>", encoding="utf-8")
    if as_json:
        sys.stdout.write(json.dumps(strict_json(rows), allow_nan=False) + "\n")
        return
    table = Table(title="pgexplore compare")
    for c in columns:
        table.add_column(c)
    for row in rows:
        table.add_row(*cells(row))
    text_console(width=200).print(table)
    if out is not None:
        typer.echo(f"wrote {out}")
