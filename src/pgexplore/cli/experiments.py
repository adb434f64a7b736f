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
    quiet: Annotated[bool, Opt("--quiet", help="no progress lines on stderr")] = False,
) -> None:
    """Re-run every chapter-6 experiment and write figures and OUT/report.html (every figure
    OUT holds: --only rebuilds those and keeps the others)."""
    from pgexplore.report.reproduce import reproduce as run_reproduce

    require(jobs >= 1, f"--jobs {jobs} must be at least 1")
    log = progress_log(quiet)
    try:
        path = run_reproduce(out, quick=quick, only=only, jobs=jobs, log=log)
    finally:
        log.close()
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
    quiet: Annotated[bool, Opt("--quiet", help="no progress lines on stderr (--json: none "
                                               "either)")] = False,
    setting: Annotated[str, Opt("--setting", help="discounted: the thesis' matrix | finite: "
                                                  "the finite-horizon rows (episodes of H "
                                                  "steps, the peers' published forms)")] = "discounted",
    scaling: Annotated[bool, Opt("--scaling", help="DeepSea's scaling grid instead: N = 10 to "
                                                   "100 (stochastic: to 50), 20,000 calls, "
                                                   "slopes on log-log axes (quick: N = 10, 20, "
                                                   "30, 2,000 calls)")] = False,
) -> None:
    """Algorithms x exploration MDPs from s0 on one sampler: calls to solve, runs solved and
    regret, each read from the error of every episode, with 95% intervals; writes
    OUT/benchmark.html, .json, .parquet and plots."""
    from pgexplore.experiments.matrix import run_benchmark
    from pgexplore.experiments.matrix_table import markdown_table, pivot_markdown

    require(jobs >= 1, f"--jobs {jobs} must be at least 1")
    require(runs is None or runs >= 1, f"--runs {runs} must be at least 1")
    options = parse_settings(set_ or [])
    log = progress_log(quiet or as_json)
    try:
        table = run_benchmark(out, quick=quick, only=only, runs=runs, backend=backend, jobs=jobs,
                              address=address, log=log, options=options, remeasure=remeasure,
                              setting=setting, scaling=scaling)
    finally:
        log.close()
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
    from pgexplore.experiments import compare as comparing
    from pgexplore.report.compare_page import COLUMNS, cells, write_compare_page

    require(metric in plotted(), f"--metric {metric!r} must be one of {', '.join(plotted())}")
    require(out is None or out.suffix.lower() in (".png", ".html"),
            f"--out {out}: write a .png or an .html")
    found = comparing.compare(dirs, allow_different_mdps)
    loaded = [comparing.load(e) for e in found]  # each directory's curves read once
    rows = [comparing.measure(e, data) for e, data in zip(found, loaded, strict=True)]
    columns = COLUMNS

    def draw(png: Path) -> Path:
        return comparing.plot(found, metric, png, loaded)

    if out is not None and out.suffix.lower() == ".png":
        draw(out)
    elif out is not None:
        write_compare_page(out, rows, [comparing.settings(e) for e in found], metric,
                           plotted()[metric], draw)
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
