"""The typer app and the helpers every command shares (errors, exit codes, output).

Only typer, rich and :mod:`hsmc.inputs` are imported here: every command imports what it
computes with inside its own function, so ``hsmc --help`` and light commands start quickly.
"""

from __future__ import annotations

import json
import math
import sys

import typer
from rich.console import Console
from rich.markup import escape

from ..inputs import param_value

app = typer.Typer(
    help="hsmc: robust, switching-free stabilization of 2-DOF underactuated mechanical systems "
    "(Aminsafaee & Shafiei, Robotica 2020).",
    no_args_is_help=True,
    add_completion=False,
    pretty_exceptions_enable=False,
    # help text is plain text: units such as "[s]" are not markup, user text never is
    rich_markup_mode=None,
)


def _console(stderr: bool) -> Console:
    """A console that writes unwrapped text and full-width tables when not on a terminal."""
    stream = sys.stderr if stderr else sys.stdout
    if stream.isatty():
        return Console(stderr=stderr, emoji=False)
    # piped or logged: no hard wrap at 80 columns, tables as wide as their cells need
    return Console(stderr=stderr, width=10_000, soft_wrap=True, color_system=None, emoji=False)


class _LazyConsole:
    """The console is made on first use, for the stream as it is then (tests swap it)."""

    def __init__(self, stderr: bool):
        self._stderr = stderr

    def print(self, *args, **kwargs):
        kwargs.setdefault("highlight", False)
        _console(self._stderr).print(*args, **kwargs)


console = _LazyConsole(stderr=False)
err_console = _LazyConsole(stderr=True)


def _print_version(value: bool):
    if value:
        from importlib.metadata import PackageNotFoundError, version

        try:
            typer.echo(f"hsmc {version('hsmc')}")
        except PackageNotFoundError:  # a source tree on PYTHONPATH, not installed
            from .. import __version__

            typer.echo(f"hsmc {__version__} (not installed)")
        raise typer.Exit()


@app.callback()
def _main(
    version: bool = typer.Option(
        False, "--version", callback=_print_version, is_eager=True, help="Print the version."
    ),
):
    """hsmc: robust, switching-free stabilization of 2-DOF underactuated mechanical systems."""


#: Exit codes: a run that broke down (singular, diverged, failed design) and bad input.
EXIT_FAILED, EXIT_BAD_INPUT = 1, 2


def fail(message: str, code: int = EXIT_BAD_INPUT):
    """Print ``message`` to stderr and exit with ``code``.

    ``message`` is shown verbatim (rich markup in it, e.g. from user text, is escaped).
    """
    err_console.print(f"[bold red]error:[/] {escape(str(message))}")
    raise typer.Exit(code)


#: hsmc's optional parts: extra (``pip install 'hsmc[EXTRA]'``) -> the modules it installs.
EXTRAS = {
    "app": ("panel", "bokeh"),
    "dask": ("dask", "distributed", "zarr"),
    "gym": ("gymnasium",),
}


def _installed(module: str) -> bool:
    """Whether ``module`` can be imported (found, not imported: no start-up cost)."""
    if module in sys.modules:
        return sys.modules[module] is not None
    import importlib.util

    try:
        return importlib.util.find_spec(module) is not None
    except (ImportError, ValueError):
        return False


def require_extra(extra: str, what: str, modules=None) -> None:
    """Exit 2 naming the extra to install when a module of ``extra`` that ``what`` (a
    command, an option) needs is missing; ``modules``: those needed (default: all of it)."""
    missing = [m for m in (modules or EXTRAS[extra]) if not _installed(m)]
    if missing:
        fail(
            f"{what} needs {', '.join(missing)}, not installed: install hsmc's [{extra}] "
            f"extra, pip install 'hsmc[{extra}]' (or 'hsmc[all]')"
        )


def warn(message: str) -> None:
    """A warning on stderr, ``message`` verbatim."""
    err_console.print(f"[yellow]warning:[/] {escape(str(message))}")


def wrote(path, what: str = "", *, json_out: bool = False) -> None:
    """The "wrote FILE" line: on stdout, or on stderr under ``--json`` (stdout then holds one
    JSON object)."""
    (err_console if json_out else console).print(
        escape(f"wrote {path}" + (f" ({what})" if what else ""))
    )


def parse_params(items: list[str] | None, option: str = "--param") -> dict[str, float]:
    """``["k=2.5", "alpha=0.6"]`` to a dict; a clear error for anything else."""
    out: dict[str, float] = {}
    for item in items or []:
        name, sep, value = item.partition("=")
        if not sep or not name.strip():
            fail(f"{option} {item!r} is not NAME=VALUE")
        try:
            v = param_value(value, f"{option} {item!r}")
        except ValueError as e:
            fail(str(e))
        if name.strip() in out:
            fail(f"{option} {name.strip()} given twice")
        out[name.strip()] = v
    return out


def jsonable(obj):
    """``obj`` with non-finite floats as None and tuples as lists (for ``json.dumps``)."""
    if isinstance(obj, float):
        return obj if math.isfinite(obj) else None
    if isinstance(obj, dict):
        return {k: jsonable(v) for k, v in obj.items()}
    if isinstance(obj, list | tuple):
        return [jsonable(v) for v in obj]
    return obj


def print_json(obj) -> None:
    """One JSON object on stdout (non-finite floats as null)."""
    sys.stdout.write(json.dumps(jsonable(obj)) + "\n")
