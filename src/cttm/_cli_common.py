"""What every `cttm` command module shares: the Typer app, the consoles, one error guard.

`cttm.cli` and the command modules (`cttm.cli_data`, ...) import from here, never from
each other, so the command modules form no import circle.
"""

from __future__ import annotations

import functools
import sys
from collections.abc import Callable
from typing import Annotated, Any, TypeVar

import typer
from rich.console import Console
from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn

from cttm._version import __version__
from cttm.exceptions import CTTMError

__all__ = ["app", "clean_errors", "console", "err_console", "progress_bar"]

F = TypeVar("F", bound=Callable[..., Any])

app = typer.Typer(
    name="cttm",
    help="Early turn-taking prediction with the Cognitive Turn-taking Model (CTTM).",
    no_args_is_help=True,
    add_completion=False,
    pretty_exceptions_enable=False,
)
# Off a terminal (CI logs, pipes) rich assumes 80 columns, which truncates the 11-column
# results table; a wider fixed width keeps every number readable there.
console = Console(width=None if sys.stdout.isatty() else 140)
err_console = Console(stderr=True)


def _version_callback(value: bool) -> None:
    if value:
        console.print(f"cttm {__version__}")
        raise typer.Exit()


@app.callback()
def _root(
    version: Annotated[
        bool, typer.Option("--version", callback=_version_callback, is_eager=True,
                           help="Print the version and exit.")
    ] = False,
) -> None:
    """Early turn-taking prediction with the Cognitive Turn-taking Model (CTTM)."""


def clean_errors(fn: F) -> F:
    """Turn library errors (and unreadable paths) into one line and exit status 1."""

    @functools.wraps(fn)
    def wrapper(*args: Any, **kwargs: Any) -> Any:
        try:
            return fn(*args, **kwargs)
        except (CTTMError, FileNotFoundError, PermissionError) as exc:
            err_console.print(f"[bold red]error:[/] {exc}", highlight=False, soft_wrap=True)
            raise typer.Exit(code=1) from None

    return wrapper  # type: ignore[return-value]


def progress_bar() -> Progress:
    return Progress(
        TextColumn("[bold]{task.description}"), BarColumn(), MofNCompleteColumn(),
        TimeElapsedColumn(), console=err_console, transient=False,
    )
