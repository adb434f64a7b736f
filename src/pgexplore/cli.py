"""The ``pgexplore`` command line: a thin shell over the library.

Every input error (file, spec, parameter, option) ends as one line on stderr and exit code 2.
"""

from __future__ import annotations

import functools
import inspect
import json
import math
import sys
import typing
from pathlib import Path
from typing import Annotated

import numpy as np
import typer
from rich.console import Console
from rich.table import Table

from pgexplore import __version__
from pgexplore.errors import InvalidArgumentError, PgexploreError

app = typer.Typer(add_completion=False, no_args_is_help=True, pretty_exceptions_enable=False,
                  help="Policy gradient and exploration on finite MDPs (thesis companion tool).")

MDPArg = Annotated[str, typer.Argument(metavar="SPEC_OR_FILE",
                                       help="Built-in spec (e.g. crossroads:depth=20) or .json/.npz")]
OptionalMDPArg = Annotated[str | None, typer.Argument(
    metavar="[SPEC_OR_FILE]", help="Built-in spec or .json/.npz (or 'mdp' in --config)")]
GammaOpt = Annotated[float | None, typer.Option("--gamma", help="Discount in [0, 1).")]


def _version(value: bool) -> None:
    if value:
        typer.echo(f"pgexplore {__version__}")
        raise typer.Exit()


@app.callback()
def _root(
    version: Annotated[bool, typer.Option("--version", callback=_version, is_eager=True,
                                          help="Print the version.")] = False,
) -> None:
    """Policy gradient and exploration on finite MDPs."""


@app.command("list")
def list_mdps() -> None:
    """List the built-in MDPs and their parameters."""
    from pgexplore.envs.registry import REGISTRY, params_of, summary_of

    table = Table(title="Built-in MDPs (spec: NAME:key=value,...)")
    table.add_column("name", style="bold")
    table.add_column("parameters (default)")
    table.add_column("what it is")
    for name in REGISTRY:
        params = ", ".join(f"{p.name}: {p.type_name} = {_fmt_default(p.default)}"
                           for p in params_of(name))
        table.add_row(name, params, summary_of(name))
    Console(width=160).print(table)


def _fmt_default(x: object) -> str:
    if isinstance(x, tuple):
        return "/".join(str(v) for v in x)
    return str(x).lower() if isinstance(x, bool) or x is None else str(x)


def _finite(x: float) -> float | None:
    return None if not math.isfinite(x) else float(x)


def with_config_file(func):
    """The command ``func`` with a ``--config FILE.toml`` option: the file's keys are the
    command's option names (underscores; ``lambda`` for ``--lambda``; ``mdp`` for the MDP
    argument) and fill the options the command line leaves at their defaults; an unknown key or
    a value of the wrong type is an error naming the key, as for ``run --config``."""
    from pgexplore.algorithms.config import coerce, read_toml

    hints = typing.get_type_hints(func, include_extras=True)
    plain = typing.get_type_hints(func)
    sig = inspect.signature(func)

    @functools.wraps(func)
    def wrapper(ctx: typer.Context, config: Path | None = None, **kwargs):

        if config is not None:
            data = read_toml(config)
            for key, value in data.items():
                name = "lambda_" if key == "lambda" else key
                if name not in sig.parameters or key == "lambda_" or name == "as_json":
                    known = sorted("lambda" if k == "lambda_" else k for k in sig.parameters
                                   if k != "as_json")
                    raise InvalidArgumentError(f"{config}: unknown key {key!r}; known: {', '.join(known)}")
                # By name: typer's context may carry its own copy of click's enum.
                if getattr(ctx.get_parameter_source(name), "name", "DEFAULT") == "DEFAULT":
                    kwargs[name] = coerce(name, value, plain[name])
        return func(**kwargs)

    ctx_param = inspect.Parameter("ctx", inspect.Parameter.POSITIONAL_OR_KEYWORD, annotation=typer.Context)
    cfg_option = typer.Option("--config", help="TOML file with any of these options")
    cfg_param = inspect.Parameter("config", inspect.Parameter.KEYWORD_ONLY, default=None,
                                  annotation=Annotated[Path | None, cfg_option])
    params = [ctx_param] + [p.replace(annotation=hints[p.name], kind=inspect.Parameter.KEYWORD_ONLY)
                            for p in sig.parameters.values()] + [cfg_param]
    wrapper.__signature__ = sig.replace(parameters=params, return_annotation=None)
    wrapper.__annotations__ = {p.name: p.annotation for p in params} | {"return": None}
    return wrapper


def _need_mdp(mdp: str | None) -> str:
    if mdp is None:
        raise InvalidArgumentError("no MDP: give SPEC_OR_FILE or set mdp in --config")
    return mdp


@app.command()
@with_config_file
def solve(
    mdp: OptionalMDPArg = None,
    gamma: GammaOpt = None,
    as_json: Annotated[bool, typer.Option("--json", help="One JSON object on stdout.")] = False,
) -> None:
    """Solve an MDP exactly: V*, optimal actions, visitation and coefficients."""
    from pgexplore.exact import (
        exploitation_coefficient,
        mismatch_coefficient,
        optimal_actions,
        optimal_policy_uniform,
        solve,
        state_visitation,
    )
    from pgexplore.mdp.io import load_mdp

    m = load_mdp(_need_mdp(mdp))
    g = m.resolve_gamma(gamma)
    sol = solve(m, g)
    acts = optimal_actions(sol.Q)
    pi_star = optimal_policy_uniform(sol.Q)
    d_star = state_visitation(m, pi_star, g, "start")
    mismatch = mismatch_coefficient(m, pi_star, g, rho="start", mu="uniform")
    exploit = exploitation_coefficient(m, g, mu="start")
    if as_json:
        out = {
            "mdp": m.name, "gamma": g, "states": list(m.state_names),
            "actions": list(m.action_names), "V_star": sol.V.tolist(),
            "Q_star": sol.Q.tolist(), "optimal_actions": acts, "d_star": d_star.tolist(),
            "mismatch_coefficient_uniform": _finite(mismatch),
            "exploitation_coefficient": exploit,
        }
        sys.stdout.write(json.dumps(out) + "\n")
        return
    table = Table(title=f"{m.name}: V* (normalized, (1.11)), gamma = {g:g}")
    table.add_column("state")
    table.add_column("V*", justify="right")
    table.add_column("V*/(1-gamma)", justify="right")
    table.add_column("optimal actions")
    table.add_column("d*(s) from start", justify="right")
    for s, name in enumerate(m.state_names):
        label = name + (" (terminal)" if m.terminal[s] else "")
        table.add_row(label, f"{sol.V[s]:.6g}", f"{sol.V[s] / (1 - g):.6g}",
                      ", ".join(m.action_names[a] for a in acts[s]), f"{d_star[s]:.4g}")
    console = Console()
    console.print(table)
    console.print(f"V*(start) = {float(m.start @ sol.V):.6g}   "
                  f"mismatch coefficient (3.6), rho = start, mu uniform: {mismatch:.6g}   "
                  f"exploitation coefficient (Def 3.11): {exploit:.6g}")


@app.command()
def graph(
    mdp: MDPArg,
    output: Annotated[Path, typer.Option("-o", "--output", help="FILE.dot, .svg, .png or .pdf")],
) -> None:
    """Export the transition graph (Definition 1.10) as DOT or render it with Graphviz."""
    from pgexplore.mdp.graph import write_graph
    from pgexplore.mdp.io import load_mdp

    path = write_graph(load_mdp(mdp), output)
    typer.echo(f"wrote {path}")


def _require(cond: bool, message: str) -> None:
    if not cond:
        raise InvalidArgumentError(message)


@app.command()
@with_config_file
def gradcheck(
    mdp: OptionalMDPArg = None,
    estimator: Annotated[str, typer.Option(help="reinforce | reinforce-baseline | actor-critic | "
                                                "nstep | td-lambda")] = "reinforce",
    theta_seed: Annotated[int | None, typer.Option(
        help="Draw theta ~ N(0, 1) from this seed (default: all logits 0, uniform pi).")] = None,
    sampling: Annotated[str, typer.Option(help="Reset distribution mu: start | uniform.")] = "start",
    episodes: Annotated[int, typer.Option(help="Independent one-trajectory estimates.")] = 10_000,
    horizon: Annotated[int | None, typer.Option(
        help="Trajectory length H (default: gamma^H < 1e-6).")] = None,
    beta: Annotated[float, typer.Option(help="Truncation beta of (4.10) in [0, 1].")] = 1.0,
    lambda_: Annotated[float, typer.Option("--lambda", help="Log-barrier weight lambda of (4.1).")] = 0.0,
    baseline: Annotated[str, typer.Option(help="reinforce-baseline: constant|running|critic.")] = "running",
    n: Annotated[int, typer.Option(help="n of the nstep estimator.")] = 3,
    td_lambda: Annotated[float, typer.Option(help="lambda of TD(lambda).")] = 0.9,
    critic: Annotated[str, typer.Option(help="Critic start: exact (V^pi) | zero.")] = "exact",
    literal: Annotated[bool, typer.Option(help="Drop the gamma^t weight: the thesis' printed, "
                                               "biased form of (4.10)/(4.12).")] = False,
    seed: Annotated[int, typer.Option(help="PRNG seed of the trajectories.")] = 0,
    as_json: Annotated[bool, typer.Option("--json", help="One JSON object on stdout.")] = False,
) -> None:
    """Measure an estimator against the exact grad L_lambda (Assumption 3.8's C1, C2, moments)."""
    from pgexplore.estimators import EstimatorParams, EstimatorSpec
    from pgexplore.estimators.diagnostics import gradcheck as run_gradcheck
    from pgexplore.mdp.io import load_mdp

    mdp = _need_mdp(mdp)
    _require(sampling in ("start", "uniform"), f"--sampling {sampling!r} must be start or uniform")
    _require(critic in ("exact", "zero"), f"--critic {critic!r} must be exact or zero")
    _require(episodes >= 2, f"--episodes {episodes} must be at least 2")
    _require(horizon is None or horizon >= 1, f"--horizon {horizon} must be at least 1")
    _require(0.0 <= beta <= 1.0, f"--beta {beta} must lie in [0, 1]")
    _require(math.isfinite(lambda_) and lambda_ >= 0, f"--lambda {lambda_} must be >= 0")
    _require(0.0 <= td_lambda <= 1.0, f"--td-lambda {td_lambda} must lie in [0, 1]")
    _require(seed >= 0, f"--seed {seed} must be a non-negative integer")
    _require(theta_seed is None or theta_seed >= 0, f"--theta-seed {theta_seed} must be >= 0")
    m = load_mdp(mdp)
    spec = EstimatorSpec(name=estimator, baseline=baseline, n=n, discount_weight=not literal)
    params = EstimatorParams(beta=beta, lambda_=lambda_, td_lambda=td_lambda)
    theta = None
    if theta_seed is not None:
        theta = np.random.default_rng(theta_seed).normal(size=(m.n_states, m.n_actions))
    rep = run_gradcheck(m, spec, params, theta=theta, sampling=sampling, episodes=episodes,
                        horizon=horizon, seed=seed, critic=critic)
    if as_json:
        sys.stdout.write(json.dumps(rep) + "\n")
        return
    exact, mean, se = (np.asarray(rep[k]) for k in ("exact", "mean", "stderr"))
    table = Table(title=f"{m.name}: {estimator} vs exact grad L_lambda ({episodes} episodes, "
                        f"H = {rep['horizon']}, mu = {sampling})")
    for col in ("state", "action", "exact", "mean", "stderr", "z"):
        table.add_column(col, justify="right")
    for s_ in range(m.n_states):
        for a in range(m.n_actions):
            z = (mean[s_, a] - exact[s_, a]) / se[s_, a] if se[s_, a] > 0 else 0.0
            table.add_row(m.state_names[s_], m.action_names[a], f"{exact[s_, a]:.4g}",
                          f"{mean[s_, a]:.4g}", f"{se[s_, a]:.2g}", f"{z:+.2f}")
    console = Console()
    console.print(table)
    c2 = rep["C2_observed"]
    console.print(f"bias norm {rep['bias_norm']:.3g}   max |z| {rep['max_abs_z']:.2f}   "
                  f"C1 observed {rep['C1_observed']:.3g}   "
                  f"C2 observed {'n/a' if c2 is None else f'{c2:.3g}'}   "
                  f"second moment {rep['second_moment']:.3g}   "
                  f"real-model calls {rep['episodes']}, steps {rep['steps']}")


def _progress_bar():
    """A rich progress bar (episodes per second, ETA) on a terminal; nothing otherwise."""
    if not sys.stderr.isatty():
        return None, None
    from rich.progress import BarColumn, Progress, TextColumn, TimeRemainingColumn

    bar = Progress(TextColumn("episodes"), BarColumn(), TextColumn("{task.completed}/{task.total}"),
                   TextColumn("{task.fields[rate]} ep/s"), TimeRemainingColumn(),
                   console=Console(stderr=True))
    task = bar.add_task("run", total=None, rate="-")
    t0 = [None, 0]

    def update(done: int, total: int) -> None:
        import time

        if t0[0] is None:
            t0[0], t0[1] = time.time(), done
        rate = (done - t0[1]) / max(time.time() - t0[0], 1e-9)
        bar.update(task, completed=done, total=total, rate=f"{rate:,.0f}")

    return bar, update


Opt = typer.Option


def _config_parameters() -> list[inspect.Parameter]:
    """One ``--name`` option per RunConfig field (``--lambda`` for lambda_), typed from its
    annotation, help from ``config.HELP``, default None (not given)."""
    from dataclasses import fields

    from pgexplore.algorithms.config import HELP, RunConfig, _field_types

    types_ = _field_types()
    out = []
    for f in fields(RunConfig):
        if f.name == "mdp":
            continue
        args = [t for t in typing.get_args(types_[f.name]) if t is not type(None)] or [types_[f.name]]
        base = args[0]
        flag = "--lambda" if f.name == "lambda_" else "--" + f.name.replace("_", "-")
        decls = [f"{flag}/--no-{flag[2:]}"] if base is bool else [flag]
        out.append(inspect.Parameter(f.name, inspect.Parameter.KEYWORD_ONLY, default=None,
                                     annotation=Annotated[base | None, Opt(*decls, help=HELP[f.name])]))
    return out


def run_cmd(
    mdp: Annotated[str | None, typer.Argument(metavar="[SPEC_OR_FILE]",
                                              help="MDP (or 'mdp' in --config)")] = None,
    config: Annotated[Path | None, Opt("--config", help="TOML file with any of these options")] = None,
    out: Annotated[Path | None, Opt("--out", help="results directory (default results/<name>)")] = None,
    resume: Annotated[bool, Opt("--resume", help="continue an interrupted run in --out")] = False,
    as_json: Annotated[bool, Opt("--json", help="one JSON object on stdout")] = False,
    **options,
) -> None:
    """Run Algorithm 1, 2 or 5 (or a baseline: random, qlearning, ucb-q) for R independent runs
    and write a results directory."""
    from pgexplore.algorithms.config import RunConfig, config_from_mapping, load_toml
    from pgexplore.experiments.runner import run_experiment

    given = {("lambda" if k == "lambda_" else k): v for k, v in options.items() if v is not None}
    if mdp is not None:
        given["mdp"] = mdp
    merged = load_toml(config) if config is not None else {}
    merged.update(config_from_mapping(given, "command line"))
    if "mdp" not in merged:
        raise InvalidArgumentError("no MDP: give SPEC_OR_FILE or set mdp in --config")
    cfg = RunConfig(**merged)
    if out is None:
        safe = "".join(c if c.isalnum() or c in "-_." else "_" for c in cfg.mdp)
        out = Path("results") / f"{safe}-{cfg.algorithm}-{cfg.sampling}-seed{cfg.seed}"
    bar, update = _progress_bar()
    if bar is not None:
        with bar:
            summary = run_experiment(cfg, out, resume=resume, progress=update)
    else:
        summary = run_experiment(cfg, out, resume=resume)
    keys = ("runs", "sampling_calls", "decision_epochs", "final_error", "regret", "greedy_optimal",
            "solved", "out")
    if as_json:
        sys.stdout.write(json.dumps({k: summary[k] for k in keys}) + "\n")
        return
    fe = np.asarray(summary["final_error"])
    regret = [r for r in summary["regret"] if r is not None]
    console = Console()
    console.print(f"{cfg.algorithm} on {cfg.mdp} ({cfg.sampling} resets), {cfg.runs} runs x "
                  f"{cfg.episodes} calls: final err_rho {fe.mean():.4g} +- {fe.std():.2g}, "
                  f"regret {np.mean(regret) if regret else float('nan'):.4g}, solved (err <= 0.1 V*) in "
                  f"{sum(summary['solved'])}/{cfg.runs} runs, greedy optimal in "
                  f"{sum(summary['greedy_optimal'])}/{cfg.runs} -> {summary['out']}")


def _with_config_options(func):
    """``func`` with the RunConfig options added to its signature (typer reads both the
    signature and the annotations)."""
    hints = typing.get_type_hints(func, include_extras=True)
    sig = inspect.signature(func)
    keep = [p.replace(annotation=hints[p.name]) for p in sig.parameters.values()
            if p.kind != inspect.Parameter.VAR_KEYWORD]
    extra = _config_parameters()
    func.__signature__ = sig.replace(parameters=keep + extra, return_annotation=None)
    func.__annotations__ = {**{p.name: p.annotation for p in keep + extra}, "return": None}
    return func


app.command("run")(_with_config_options(run_cmd))


@app.command()
@with_config_file
def reproduce(
    quick: Annotated[bool, Opt("--quick", help="fewer runs and episodes (a few minutes)")] = False,
    only: Annotated[list[str] | None, Opt("--only", help="figure number or name (repeatable)")] = None,
    out: Annotated[Path, Opt("--out", help="output directory")] = Path("reproduce"),
    jobs: Annotated[int, Opt("--jobs", help="processes running experiments in parallel")] = 1,
) -> None:
    """Re-run every chapter-6 experiment and write figures and OUT/report.html."""
    from pgexplore.report.reproduce import reproduce as run_reproduce

    _require(jobs >= 1, f"--jobs {jobs} must be at least 1")
    err = Console(stderr=True)
    path = run_reproduce(out, quick=quick, only=only, jobs=jobs, log=lambda m: err.print(m))
    typer.echo(f"wrote {path}")


@app.command()
def sweep(
    file: Annotated[Path | None, typer.Argument(metavar="[FILE.toml]", help="sweep definition")] = None,
    backend: Annotated[str, Opt(help="local | ray")] = "local",
    address: Annotated[str | None, Opt(help="Ray cluster address (default: auto)")] = None,
    out: Annotated[Path, Opt("--out", help="directory of the cells")] = Path("sweep"),
    summary: Annotated[Path | None, Opt("--summary", help="print the table of a sweep DIR")] = None,
    as_json: Annotated[bool, Opt("--json", help="with --summary: JSON on stdout")] = False,
) -> None:
    """Run a TOML grid of `run` options (one results directory per cell), or summarize one."""
    from pgexplore.experiments.sweep import run_sweep, summarize_sweep

    if summary is None:
        if file is None:
            raise InvalidArgumentError("give a sweep FILE.toml, or --summary DIR")
        err = Console(stderr=True)
        run_sweep(file, out, backend=backend, address=address, log=lambda m: err.print(m))
        summary = out
    rows = summarize_sweep(summary)
    if as_json:
        sys.stdout.write(json.dumps(rows) + "\n")
        return
    table = Table(title=f"sweep {summary}")
    cols = [k for k in rows[0] if k not in ("status",)] + ["status"] if rows else []
    for c in cols:
        table.add_column(c)
    for row in rows:
        table.add_row(*[f"{row[c]:.4g}" if isinstance(row.get(c), float) else str(row.get(c, ""))
                        for c in cols])
    Console(width=200).print(table)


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
) -> None:
    """Algorithms x exploration MDPs from s0 on one sampler: calls to solve, runs solved,
    lower bounds; writes OUT/benchmark.html, .json, .parquet and plots."""
    from pgexplore.experiments.benchmark import markdown_table, pivot_markdown, run_benchmark

    _require(jobs >= 1, f"--jobs {jobs} must be at least 1")
    _require(runs is None or runs >= 1, f"--runs {runs} must be at least 1")
    err = Console(stderr=True)
    table = run_benchmark(out, quick=quick, only=only, runs=runs, backend=backend, jobs=jobs,
                          address=address, log=lambda m: err.print(m))
    if as_json:
        sys.stdout.write(json.dumps(table) + "\n")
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
) -> None:
    """Time the engine against the in-repo NumPy reference, side by side in one run."""
    from pgexplore.bench import run_all

    if from_json is not None:
        try:
            rows = json.loads(from_json.read_text())
        except (OSError, ValueError) as exc:
            raise InvalidArgumentError(f"cannot read benchmark results {from_json}: {exc}") from exc
    else:
        rows = run_all(quick)
    if plot is not None:
        from pgexplore.bench import scaling_plot

        scaling_plot(rows, str(plot))
    if as_json:
        sys.stdout.write(json.dumps(rows) + "\n")
        return
    cols = ["workload", "env_steps", "seconds", "steps_per_s", "episodes_per_s",
            "ratio_to_reference", "ratio_to_plain", "metrics_share", "metrics_share_wall", "compile_s",
            "peak_mb", "note"]

    def cell(row: dict, c: str) -> str:
        v = row.get(c, "")
        return "-" if isinstance(v, float) and v != v else f"{v:,.3g}" if isinstance(v, float) else str(v)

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
    Console(width=200).print(table)


def main(argv: list[str] | None = None) -> int:
    """Run the app; input errors become one stderr line and exit code 2 (usage errors too)."""
    try:
        app(args=argv, prog_name="pgexplore")
    except PgexploreError as exc:
        typer.echo(f"pgexplore: error: {exc}", err=True)
        return 2
    except SystemExit as exc:  # click's standalone mode: 0, or 2 for usage errors
        return exc.code if isinstance(exc.code, int) else 1
    return 0


if __name__ == "__main__":
    sys.exit(main())


def console_main() -> None:
    """Console-script entry point: the process-wide XLA set-up (``runtime.configure``: host
    devices, loop threshold) and the on-disk compilation cache, then the command."""
    from pgexplore.runtime import configure, enable_compilation_cache

    configure()
    enable_compilation_cache()
    sys.exit(main())
