"""``pgexplore run``: one method for R runs into a results directory; its options grouped by
the methods that take them."""

from __future__ import annotations

import inspect
import json
import sys
import typing
from pathlib import Path
from typing import Annotated

import numpy as np
import typer

from pgexplore.cli.common import Opt, app, fmt_default, text_console
from pgexplore.errors import InvalidArgumentError
from pgexplore.experiments.jsontext import strict_json


def progress_bar(total: int):
    """A rich progress bar of ``total`` episodes on a terminal (nothing otherwise):
    "compiling" until the first chunk is done (JAX compiles it with the run: up to about 30 s),
    then episodes per second measured over the chunks after it, and the time left."""
    if not sys.stderr.isatty():
        return None, None
    import time

    from rich.progress import BarColumn, Progress, TextColumn, TimeRemainingColumn

    bar = Progress(TextColumn("{task.fields[phase]}"), BarColumn(),
                   TextColumn("{task.completed}/{task.total} episodes"),
                   TextColumn("{task.fields[rate]}"), TimeRemainingColumn(),
                   console=text_console(stderr=True))
    task = bar.add_task("run", total=total, phase="compiling", rate="")
    seen: list[tuple[float, int]] = []  # (time, episodes done) after each chunk

    def update(done: int, total: int) -> None:
        seen.append((time.perf_counter(), done))
        (t1, d1), (t2, d2) = seen[0], seen[-1]  # the first chunk's time holds the compile
        rate = f"{(d2 - d1) / (t2 - t1):,.0f} ep/s" if d2 > d1 and t2 > t1 else "measuring"
        bar.update(task, completed=done, total=total, phase="running", rate=rate)

    return bar, update


def _panels() -> dict[str, tuple[str, ...]]:
    """Each option's help panel: the methods that take it (shared options: "Run")."""
    from dataclasses import fields

    from pgexplore.engine.config import all_configs

    takers: dict[str, list[str]] = {}
    for name, cls in all_configs().items():
        for f in fields(cls):
            takers.setdefault(f.name, []).append(name)
    every = tuple(all_configs())
    return {k: ("every method",) if tuple(v) == every else tuple(v) for k, v in takers.items()}


def _preset_note(key: str) -> str:
    """Where an option's default comes from the method's practical preset: its values, each
    with the methods that take it, the most common one last ("else")."""
    from collections import Counter

    from pgexplore.engine.config import all_configs

    seen = {name: cls.PRESETS["practical"][key] for name, cls in all_configs().items()
            if key in getattr(cls, "PRESETS", {}).get("practical", {})}
    values = Counter(map(str, seen.values()))
    if len(values) < 2:
        return ""
    common = values.most_common(1)[0][0]
    parts = [f"{v.lower()} ({', '.join(m for m, x in seen.items() if str(x) == v)})"
             for v in values if v != common]
    return f" (practical preset: {'; '.join(parts)}; else {common.lower()})"


def _config_parameters() -> list[inspect.Parameter]:
    """One ``--name`` option per config key (``--lambda`` for lambda_), typed from its
    annotation, its help from the field, default None (not given), in one help panel per
    group of methods that take it."""
    from dataclasses import fields

    from pgexplore.engine.config import RunConfig, all_configs, key_types, renamed

    types_ = key_types()
    panels = _panels()
    owners: dict[str, list] = {f.name: [RunConfig] for f in fields(RunConfig)
                               if f.name not in ("mdp", "options")}
    for cls in all_configs().values():
        for f in fields(cls):
            if cls not in owners.setdefault(f.name, []):
                owners[f.name].append(cls)
    out = []
    for name, classes in owners.items():
        args = [t for t in typing.get_args(types_[name]) if t is not type(None)] or [types_[name]]
        base = args[0]
        flag = "--lambda" if name == "lambda_" else "--" + name.replace("_", "-")
        decls = [f"{flag}/--no-{flag[2:]}"] if base is bool else [flag]
        panel = "Run" if classes[0] is RunConfig else "Options of " + ", ".join(panels[name])
        out.append(inspect.Parameter(name, inspect.Parameter.KEYWORD_ONLY, default=None,
                                     annotation=Annotated[base | None, Opt(
                                         *decls, help=_help(name, classes, base),
                                         rich_help_panel=panel)]))
    for old, (_method, new) in renamed().items():  # the old, prefixed spellings, hidden
        base = next(p.annotation for p in out if p.name == new).__origin__
        out.append(inspect.Parameter(old, inspect.Parameter.KEYWORD_ONLY, default=None,
                                     annotation=Annotated[base, Opt(
                                         "--" + old.replace("_", "-"), hidden=True)]))
    return out


def _help(name: str, classes: list, base: type) -> str:
    """An option's help: its text and default, or, where the methods that take it mean
    different things by it (UCBVI's bonus_scale, optimistic NPG's), each one's."""
    from dataclasses import MISSING, fields

    from pgexplore.engine.config import all_configs
    from pgexplore.engine.options import help_of

    def one(cls) -> str:
        text = help_of(cls, name).replace("``", "")
        default = next(f.default for f in fields(cls) if f.name == name)
        if default is not None and default is not MISSING and base is not bool:
            text += f" (default {fmt_default(default)})"  # the flag's own default is None
        elif base is bool and default is not MISSING and default is not None:
            text += f" (default {'on' if default else 'off'})"
        return text

    texts = {cls: one(cls) for cls in classes}
    if name == "algorithm":  # the registry's names, a method registered at run time included
        from pgexplore.engine import registry

        return f"{texts[classes[0]]}: {' | '.join(registry.names())}"
    if len(set(texts.values())) == 1:
        return next(iter(texts.values())) + _preset_note(name).replace("``", "")
    methods = {cls: [m for m, c in all_configs().items() if c is cls] for cls in classes}
    return "; ".join(f"{', '.join(methods[cls])}: {text}" for cls, text in texts.items())


def run_cmd(
    mdp: Annotated[str | None, typer.Argument(metavar="[SPEC_OR_FILE]",
                                              help="MDP (or 'mdp' in --config)")] = None,
    config: Annotated[Path | None, Opt("--config", help="TOML file with any of these options")] = None,
    out: Annotated[Path | None, Opt("--out", help="results directory (default results/<name>)")] = None,
    resume: Annotated[bool, Opt("--resume", help="continue an interrupted run in --out (its "
                                                 "config.toml gives the options not given)")] = False,
    allow_version_change: Annotated[bool, Opt("--allow-version-change", help=(
        "with --resume: continue a run another pgexplore, JAX or jaxlib wrote"))] = False,
    as_json: Annotated[bool, Opt("--json", help="one JSON object on stdout")] = False,
    **options,
) -> None:
    """Run a method for R independent runs and write a results directory.

    --algorithm picks Algorithm 1, 2 or 5, a variant or a baseline. Its options are grouped
    below by the methods that take them; a TOML file (--config) gives them flat, or in a table
    "run" for the shared keys and one named after the method."""
    from dataclasses import fields

    from pgexplore.engine.config import build, config_from_mapping, load_toml, renamed
    from pgexplore.engine.options import field_name
    from pgexplore.mdp.io import load_mdp

    if resume and out is not None and not out.exists():
        raise InvalidArgumentError(f"--resume: {out} does not exist, so there is no run to continue "
                                   f"(a typo in --out?); without --resume, --out {out} starts one")
    given = {("lambda" if k == "lambda_" else k): v for k, v in options.items() if v is not None}
    if mdp is not None:
        given["mdp"] = mdp
    layers = [load_toml(config)] if config is not None else []
    if resume and out is not None and (out / "config.toml").exists():
        # ``run --resume --out DIR`` alone continues the run DIR holds, from its config
        layers.insert(0, load_toml(out / "config.toml"))
    layers.append(config_from_mapping(given, "command line"))
    if not any("mdp" in layer for layer in layers):
        raise InvalidArgumentError("no MDP: give SPEC_OR_FILE or set mdp in --config")
    cfg = build(*layers)
    applied = {f.name for f in fields(cfg)} | {f.name for f in fields(cfg.options)}
    old = renamed()
    ignored = sorted(k for k in given if field_name(k) not in applied
                     and old.get(k, ("",))[0] != cfg.algorithm)
    if ignored:
        text_console(stderr=True).print(f"note: {', '.join('--' + k.replace('_', '-') for k in ignored)} "
                                   f"not an option of {cfg.algorithm}; ignored")
    if out is None:
        safe = "".join(c if c.isalnum() or c in "-_." else "_" for c in cfg.mdp)
        out = Path("results") / f"{safe}-{cfg.algorithm}-{cfg.sampling}-seed{cfg.seed}"
    # The input is checked (options above, the MDP here) before the engine and JAX load, so an
    # error answers in about a second (benchmarks/RESULTS.md, "Input errors").
    mdp = load_mdp(cfg.mdp)
    from pgexplore.experiments.runner import run_experiment
    from pgexplore.runtime import enable_compilation_cache

    enable_compilation_cache()
    finished = resume and (out / "summary.json").exists()
    bar, update = progress_bar(cfg.episodes)
    if bar is not None:
        with bar:
            summary = run_experiment(cfg, out, resume=resume, progress=update,
                                     allow_version_change=allow_version_change, mdp=mdp)
    else:
        summary = run_experiment(cfg, out, resume=resume, allow_version_change=allow_version_change,
                                 mdp=mdp)
    if finished:
        text_console(stderr=True).print(
            f"note: {out} holds a finished run of {cfg.runs} runs x {cfg.episodes} calls; it is "
            "reported as it is. For more episodes or runs start a new run (--out NEW "
            "--episodes N): a finished run cannot be extended, its budget set its schedule")
    keys = ("runs", "sampling_calls", "decision_epochs", "final_error", "regret", "greedy_optimal",
            "solved", "out")
    if as_json:
        sys.stdout.write(json.dumps(strict_json({k: summary[k] for k in keys}), allow_nan=False) + "\n")
        return
    fe = np.asarray(summary["final_error"])
    regret = [r for r in summary["regret"] if r is not None]
    console = text_console()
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


