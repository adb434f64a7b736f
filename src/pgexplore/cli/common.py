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


class ProgressLog:
    """The progress printer of a long command (``reproduce``, ``benchmark``), on stderr.

    On a terminal each line prints as it comes, and a followed ``Eta``
    (``experiments.progress.follow``) also drives a rich bar (k of N, elapsed, time left).
    Off a terminal (a log file, a pipe, CI, ``nohup``) a line prints at most every ``every``
    seconds (30), and while an item runs longer a line with the time so far and the time left
    comes every ``every`` seconds: a log is never silent for long. ``quiet``: nothing."""

    def __init__(self, quiet: bool = False, every: float = 30.0, stream=None):
        import sys

        self.stream = stream or sys.stderr
        self.quiet, self.every = quiet, every
        self.tty = bool(getattr(self.stream, "isatty", lambda: False)())
        self.last = float("-inf")
        self.bar = self.task = self.eta = None
        self._stop = None

    def _print(self, message: str) -> None:
        import time

        self.last = time.monotonic()
        if self.bar is not None:
            self.bar.console.print(message)
        elif self.tty:
            text_console(stderr=True).print(message)
        else:
            self.stream.write(message + "\n")
            self.stream.flush()

    def __call__(self, message: str) -> None:
        import time

        if self.quiet:
            return
        if self.bar is not None and self.eta is not None and message.startswith("["):
            self.bar.update(self.task, completed=self.eta.k, description=self.eta.label)
            return
        if self.tty or time.monotonic() - self.last >= self.every:
            self._print(message)

    def follow(self, eta) -> None:
        """Follow ``eta``: a bar on a terminal, periodic status lines off one."""
        import threading

        if self.quiet:
            return
        self.eta = eta
        if self.tty:
            from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn

            self.bar = Progress(TextColumn("{task.description}"), BarColumn(), MofNCompleteColumn(),
                                TimeElapsedColumn(), TextColumn("{task.fields[left]}"),
                                console=text_console(stderr=True))
            self.task = self.bar.add_task("", total=len(eta.work), left="")
            self.bar.start()
        self._stop = threading.Event()
        threading.Thread(target=self._tick, args=(eta, self._stop), daemon=True).start()

    def _tick(self, eta, stop) -> None:
        import time

        while not stop.wait(min(self.every, 5.0) if self.bar is not None else self.every / 3):
            if eta.finished:
                return
            if self.bar is not None:
                from pgexplore.experiments.progress import duration

                left = eta.remaining()
                self.bar.update(self.task, completed=eta.k, description=eta.label,
                                left="" if left != left else f"about {duration(left)} left")
            elif time.monotonic() - self.last >= self.every:
                self._print(eta.status())

    def close(self) -> None:
        """Stop following: the bar ends at N of N."""
        if self._stop is not None:
            self._stop.set()
        if self.bar is not None:
            self.bar.update(self.task, completed=len(self.eta.work))
            self.bar.stop()
            self.bar = None


def progress_log(quiet: bool = False) -> ProgressLog:
    """The progress printer of a long command (``ProgressLog``); ``quiet``: nothing (``--json``,
    ``--quiet``)."""
    return ProgressLog(quiet)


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
