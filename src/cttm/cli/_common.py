"""What every `cttm` command module shares: the Typer app, the consoles, one error guard.

`cttm.cli` and the command modules (`cttm.cli.data`, ...) import from here, never from
each other, so the command modules form no import circle.
"""

from __future__ import annotations

import functools
import math
import re
import sys
import typing
from collections.abc import Callable
from pathlib import Path
from typing import Annotated, Any, TypeVar

import typer
from rich.console import Console
from rich.markup import escape
from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn

from cttm._version import __version__
from cttm.exceptions import ConfigError, CTTMError

__all__ = ["FORCE_HELP", "PANELS", "SCHEDULER_HELP", "SVM_NEIGHBOURHOOD_HELP", "SVM_SEARCH_HELP",
           "DataSeedOption", "ForceOption", "NJobsOption", "SeedOption", "app", "clean_errors",
           "console", "err_console", "output_path", "parse_taus", "progress_bar",
           "renamed_option"]

F = TypeVar("F", bound=Callable[..., Any])

SCHEDULER_HELP = ("Run on a dask cluster: a scheduler address, or 'local' for a LocalCluster "
                  "on this machine. Every (method, fold) is a task, all sent at once, and "
                  "each fold's per-τ readout searches tasks of their own.")
SVM_SEARCH_HELP = ("Grid search of the SVM readouts (cttm, cttm-plus, ishii): 'exhaustive' "
                   "(the paper's: every point at every τ; default of cttm), 'path' (full "
                   "grid at τ = 1, a hill-climb from the previous τ's choice below; default "
                   "of ishii and cttm-plus) or 'halving'. Default: each method's own.")
SVM_NEIGHBOURHOOD_HELP = ("Grid points the 'path' search's hill-climb scores around its "
                          "current (C, γ): 8 (its neighbours in C, in γ and on the diagonals) "
                          "or 4 (only those sharing its C or its γ). Applies to the methods "
                          "whose search is 'path'. Default: each method's own (4 for ishii, "
                          "8 for cttm and cttm-plus).")

# The help panels of `cttm --help`, in order; each command names its own.
PANELS = ("Data", "Evaluate", "Deploy", "Live", "Study")

FORCE_HELP = "Write even if the output exists (files of the same name are replaced)."
# Options that mean the same in every command, spelled and explained once.
ForceOption = Annotated[bool, typer.Option("--force", help=FORCE_HELP)]
SeedOption = Annotated[int, typer.Option("--seed", help="Model seed (every method's "
                                                        "random_state).")]
DataSeedOption = Annotated[int, typer.Option(
    "--data-seed", help="Seed of the simulated data when DATASET is 'synthetic'.")]
NJobsOption = Annotated[int, typer.Option("--n-jobs", help="Workers (-1: one per core).")]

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


# Where an unexpected error (a bug) should be reported; named in the CLI's last guard.
REPORT_BUGS_TO = "the cttm issue tracker (with the command you ran and this line)"


class _Options:
    """Root options of the current invocation (one process runs one command)."""

    debug = False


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
    debug: Annotated[
        bool, typer.Option("--debug", help="Show the full traceback of an unexpected error.")
    ] = False,
) -> None:
    """Early turn-taking prediction with the Cognitive Turn-taking Model (CTTM)."""
    _Options.debug = debug


# Library messages name Python parameters; a parameter whose name differs from its flag.
_FLAG_ALIASES = {"label_map": "label"}


def _flags_of(fn: Callable[..., Any]) -> dict[str, str]:
    """Python parameter name -> the command's flag (``n_jobs`` -> ``--n-jobs``)."""
    try:
        hints = typing.get_type_hints(fn, include_extras=True)
    except Exception:  # an unresolvable annotation only costs the hint translation
        return {}
    flags = {}
    for name, hint in hints.items():
        for info in getattr(hint, "__metadata__", ()):
            if isinstance(info, typer.models.OptionInfo):
                decls = [d for d in (info.param_decls or ()) if d.startswith("--")]
                flags[name] = decls[0].split("/")[0] if decls else \
                    "--" + name.replace("_", "-")
    for python_name, option in _FLAG_ALIASES.items():
        if option in flags:
            flags.setdefault(python_name, flags[option])
    return flags


def cli_message(text: str, flags: dict[str, str]) -> str:
    """Rewrite a library message for a command line: Python parameters become its flags.

    ``The 'n_jobs' parameter`` -> ``The option --n-jobs``; ``nan_policy='interpolate'`` ->
    ``--nan-policy interpolate``; ``ignore_unknown=True`` -> ``--ignore-unknown``.
    Parameters the command has no flag for are left as they are.
    """
    for name, flag in flags.items():
        text = text.replace(f"The '{name}' parameter", f"The option {flag}")
        text = re.sub(rf"(?<![\w.]){name}=True\b", flag, text)
        text = re.sub(rf"(?<![\w.]){name}='([^']*)'", rf"{flag} \1", text)
        if "_" in name:  # a bare Python identifier; plain words ("out", "tau") stay
            text = re.sub(rf"(?<![\w.'-]){name}(?![\w=])", flag, text)
    return text


def _one_line(text: str) -> str:
    return " ".join(str(text).split())


def clean_errors(fn: F) -> F:
    """The CLI's guard: every error becomes one line on stderr and exit status 1.

    Library errors (CTTMError) and unreadable paths are the user's to fix and print as
    they are (Python parameters renamed to the command's flags). Anything else is a bug
    in cttm: one line says so and where to report it; ``cttm --debug ...`` re-raises it
    with its traceback. Messages are escaped, so ``[nan]`` or a bracketed path is printed
    literally, never read as rich markup.
    """

    def fail(text: str) -> typer.Exit:
        err_console.print("[bold red]error:[/] " + escape(_one_line(text)), highlight=False,
                          soft_wrap=True)
        return typer.Exit(code=1)

    @functools.wraps(fn)
    def wrapper(*args: Any, **kwargs: Any) -> Any:
        try:
            return fn(*args, **kwargs)
        except typer.Exit:
            raise
        except CTTMError as exc:
            raise fail(cli_message(str(exc), _flags_of(fn))) from None
        except OSError as exc:
            if _Options.debug:
                raise
            where = f"{exc.filename}: " if exc.filename is not None else ""
            raise fail(f"{where}{exc.strerror or exc}.") from None
        except Exception as exc:
            if _Options.debug:
                raise
            raise fail(
                f"internal error, this is a bug in cttm: {type(exc).__name__}: {exc}. Please "
                f"report it to {REPORT_BUGS_TO}; run the command again as 'cttm --debug "
                "COMMAND ...' to see the traceback."
            ) from None

    return wrapper  # type: ignore[return-value]


def parse_taus(text: str | None, default: tuple[float, ...] | None,
               option: str = "--taus") -> tuple[float, ...] | None:
    """Comma-separated observation fractions in (0, 1], or `default` when not given."""
    if text is None:
        return default
    try:
        values = tuple(float(t) for t in text.split(",") if t.strip())
    except ValueError:
        values = ()
    if not values or any(not (math.isfinite(t) and 0 < t <= 1) for t in values):
        shown = f" ({list(values)})" if values else ""
        raise ConfigError(f"{option} must be comma-separated numbers in (0, 1]. Got "
                          f"{text!r}{shown}.")
    from cttm._validation import check_taus  # numpy: loaded once a command runs

    check_taus(values)  # strictly increasing, with its own message
    return values


def renamed_option(new_value: Any, old_value: Any, *, new: str, old: str,
                   default: Any = None) -> Any:
    """The value of an option that was renamed: the old spelling (a hidden option) still
    works for one release, with a note on stderr; giving both is an error."""
    if old_value is None:
        return new_value
    if new_value is not None and new_value != default:
        raise ConfigError(f"{old} is the old spelling of {new}; give only {new}.")
    err_console.print(f"note: {old} is now {new}; the old spelling will be removed in the next "
                      "release.", highlight=False, soft_wrap=True)
    return old_value


def output_path(path: Path, *, force: bool, kind: str = "folder", option: str = "--out") -> Path:
    """Check an output path before any work is done; every command calls this.

    `kind` is ``"folder"`` (a folder that the command fills) or ``"file"``. An existing
    non-empty folder is refused unless `force` (its old files would mix with the new
    ones); an existing file is replaced, with a note saying so unless `force`. A file where
    a folder is wanted (or the reverse) is refused always, naming the option.
    """
    path = Path(path)
    parents = [p for p in [path, *path.parents] if p.exists()]
    blocker = parents[0] if parents else None
    if kind == "folder":
        if path.exists() and not path.is_dir():
            raise ConfigError(f"{option} {path} is a file, not a folder; choose a folder.")
        if path.is_dir() and any(path.iterdir()) and not force:
            raise ConfigError(f"{option} {path} already exists and is not empty; pass --force "
                              "to write into it (files of the same name are replaced), or "
                              "choose another folder.")
    elif kind == "file":
        if path.is_dir():
            raise ConfigError(f"{option} {path} is a folder; give a file name inside it.")
        if path.is_file() and not force:
            err_console.print(f"note: {escape(str(path))} exists and will be replaced.",
                              highlight=False, soft_wrap=True)
    else:  # pragma: no cover - a programming error in a command module
        raise ValueError(f"kind must be 'folder' or 'file', not {kind!r}")
    if blocker is not None and blocker != path and not blocker.is_dir():
        raise ConfigError(f"{option} {path}: {blocker} is a file, so nothing can be written "
                          "under it.")
    return path


class _Progress(Progress):
    """Progress bars that vanish when the command fails, so an error stays one line."""

    def __exit__(self, exc_type: Any, exc: Any, tb: Any) -> None:
        if exc_type is not None:
            self.live.transient = True
            for task_id in list(self.task_ids):
                self.remove_task(task_id)
        super().__exit__(exc_type, exc, tb)


def progress_bar() -> Progress:
    return _Progress(
        TextColumn("[bold]{task.description}"), BarColumn(), MofNCompleteColumn(),
        TimeElapsedColumn(), console=err_console, transient=False,
    )
