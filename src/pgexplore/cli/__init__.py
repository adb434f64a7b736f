"""The ``pgexplore`` command line: a thin shell over the library.

Every input error (file, spec, parameter, option) ends as one line on stderr and exit code 2;
a result file that cannot be written (a full disk, a file-size limit) as one line naming the
path and exit code 3, after which ``--resume`` continues.
"""

from __future__ import annotations

import sys
import warnings
from typing import Annotated

import typer
from rich.table import Table

from pgexplore import __version__
from pgexplore.cli.common import app, fmt_default, text_console
from pgexplore.errors import EXIT_STORAGE, PgexploreError, StorageError


def _register(argv: list[str]) -> None:
    """Import the command modules (each registers its commands); ``run``, whose option panels
    read every method's options, only when the command line names it or no command (the
    top-level help lists it), so that every other command starts without it."""
    from pgexplore.cli import exact  # noqa: F401

    first = next((a for a in argv if not a.startswith("-")), None)
    if first in (None, "run"):
        from pgexplore.cli import run  # noqa: F401
    from pgexplore.cli import experiments  # noqa: F401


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
        params = ", ".join(f"{p.name}: {p.type_name} = {fmt_default(p.default)}"
                           for p in params_of(name))
        table.add_row(name, params, summary_of(name))
    text_console(width=160).print(table)


def _flags_without_a_type() -> None:
    """Help lists a flag (--quick, --json/--no-json) with no type column: typer prints
    "<bool>" for it, as if it took a value. Set on the command line's own typer, when run."""
    from typer.core import TyperOption

    if getattr(TyperOption.display_type_rich, "_pgexplore", False):
        return
    shown = TyperOption.display_type_rich

    def display_type_rich(self, ctx):
        return None if self.is_flag else shown(self, ctx)

    display_type_rich._pgexplore = True
    TyperOption.display_type_rich = display_type_rich


def _note(message, category, filename, lineno, file=None, line=None) -> None:
    """An old option's spelling (``RenamedOptionWarning``) as one stderr line; any other
    warning as Python prints it."""
    from pgexplore.engine.options import RenamedOptionWarning

    if issubclass(category, RenamedOptionWarning):
        typer.echo(f"pgexplore: note: {message}", err=True)
    else:
        warnings._showwarning_orig(message, category, filename, lineno, file, line)


def main(argv: list[str] | None = None) -> int:
    """Run the app; input errors become one stderr line and exit code 2 (usage errors too: a
    misspelt flag names the nearest ones, "No such option: --episodez (Possible options:
    --episodes, ...)")."""
    try:  # typer 0.2x vendors click; earlier releases use click itself
        from typer._click import exceptions as click
    except ImportError:
        from click import exceptions as click
    _flags_without_a_type()
    _register(sys.argv[1:] if argv is None else list(argv))
    try:
        with warnings.catch_warnings():
            warnings.showwarning = _note
            code = app(args=argv, prog_name="pgexplore", standalone_mode=False)
        # typer >= 0.2x returns an Exit's code, Ctrl-C's included (130), instead of raising it.
        if isinstance(code, int) and not isinstance(code, bool) and code:
            if code == 130:
                raise KeyboardInterrupt
            return code
    except StorageError as exc:
        typer.echo(f"pgexplore: error: {exc}", err=True)
        return EXIT_STORAGE
    except PgexploreError as exc:
        typer.echo(f"pgexplore: error: {exc}", err=True)
        return 2
    except click.NoArgsIsHelpError as exc:
        typer.echo(exc.ctx.get_help() if exc.ctx else str(exc))
        return 2
    except click.UsageError as exc:
        command = exc.ctx.command_path if exc.ctx else "pgexplore"
        message = " ".join(exc.format_message().split())
        typer.echo(f"pgexplore: error: {message} (see '{command} --help')", err=True)
        return 2
    except (typer.Abort, KeyboardInterrupt):
        typer.echo("pgexplore: interrupted; what was written is kept: the same command continues "
                   "it (run: with --resume)", err=True)
        return 130
    except typer.Exit as exc:
        return exc.exit_code
    except SystemExit as exc:
        return exc.code if isinstance(exc.code, int) else 1
    return 0


if __name__ == "__main__":
    sys.exit(main())


# Commands that set up the compilation cache (which imports JAX) themselves, or run no JAX
# program: ``run`` does it after checking its input, so that an input error answers fast.
WITHOUT_JAX = frozenset({"list", "solve", "graph", "run", "compare"})


def console_main() -> None:
    """Console-script entry point: the process-wide XLA set-up (``runtime.configure``: host
    devices, loop threshold) and the on-disk compilation cache, then the command."""
    from pgexplore.runtime import configure, enable_compilation_cache

    configure()
    if next((a for a in sys.argv[1:] if not a.startswith("-")), None) not in WITHOUT_JAX:
        enable_compilation_cache()
    sys.exit(main())
