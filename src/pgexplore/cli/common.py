"""What the ``pgexplore`` commands share: the app, the MDP argument, ``--config`` files and the
one-line errors."""

from __future__ import annotations

import functools
import inspect
import math
import typing
from pathlib import Path
from typing import Annotated

import typer

from pgexplore.errors import InvalidArgumentError

app = typer.Typer(add_completion=False, no_args_is_help=True, pretty_exceptions_enable=False,
                  help="Policy gradient and exploration on finite MDPs (thesis companion tool).")

MDPArg = Annotated[str, typer.Argument(metavar="SPEC_OR_FILE",
                                       help="Built-in spec (e.g. crossroads:depth=20) or .json/.npz")]
OptionalMDPArg = Annotated[str | None, typer.Argument(
    metavar="[SPEC_OR_FILE]", help="Built-in spec or .json/.npz (or 'mdp' in --config)")]
GammaOpt = Annotated[float | None, typer.Option("--gamma", help="Discount in [0, 1).")]
Opt = typer.Option


def progress_log(quiet: bool = False):
    """The progress lines' printer of a long command: stderr on a terminal; nothing under
    ``--json`` (``quiet``) or when stderr is not a terminal (a log file, a pipe, CI)."""
    import sys

    if quiet or not sys.stderr.isatty():
        return lambda message: None
    err = text_console(stderr=True)
    return lambda message: err.print(message)


def fmt_default(x: object) -> str:
    if isinstance(x, tuple):
        return "/".join(str(v) for v in x)
    return str(x).lower() if isinstance(x, bool) or x is None else str(x)


def finite(x: float) -> float | None:
    return None if not math.isfinite(x) else float(x)


def with_config_file(func):
    """The command ``func`` with a ``--config FILE.toml`` option: the file's keys are the
    command's option names (underscores; ``lambda`` for ``--lambda``; ``mdp`` for the MDP
    argument) and fill the options the command line leaves at their defaults; an unknown key or
    a value of the wrong type is an error naming the key, as for ``run --config``."""
    from pgexplore.engine.options import coerce, read_toml, unknown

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
                    known = {"lambda" if k == "lambda_" else k for k in sig.parameters
                             if k != "as_json"}
                    raise unknown("key", key, known, str(config))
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


def need_mdp(mdp: str | None) -> str:
    if mdp is None:
        raise InvalidArgumentError("no MDP: give SPEC_OR_FILE or set mdp in --config")
    return mdp


def require(cond: bool, message: str) -> None:
    if not cond:
        raise InvalidArgumentError(message)


def parse_settings(items: list[str]) -> dict:
    """``--set KEY=VALUE`` items as a dict; VALUE read as a TOML value (3, 1e-4, true, "x"),
    else as the string itself (bernstein)."""
    import tomllib

    out = {}
    for item in items:
        key, eq, text = item.partition("=")
        require(bool(eq) and bool(key.strip()), f"--set {item!r} must be KEY=VALUE")
        try:
            value = tomllib.loads(f"v = {text}")["v"]
        except tomllib.TOMLDecodeError:
            value = text
        out[key.strip()] = value
    return out


def text_console(**kwargs):
    """A rich Console that prints user text (paths, specs, state names) as text: no markup
    (a "[/]" in a name is not a closing tag), no highlighting."""
    from rich.console import Console

    return Console(markup=False, highlight=False, **kwargs)
