"""The `cttm` command line: parses arguments into configs and calls the library.

No logic lives here; every command is a thin wrapper over a library function, and every
CTTMError becomes one red line on stderr and exit status 1 (no traceback).
"""

from __future__ import annotations

import functools
import sys
from collections.abc import Callable
from pathlib import Path
from typing import Annotated, Any, TypeVar

import typer
from rich.console import Console
from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn
from rich.table import Table

from cttm._version import __version__
from cttm.exceptions import CTTMError

F = TypeVar("F", bound=Callable[..., Any])

app = typer.Typer(
    name="cttm",
    help="Early turn-taking prediction with the Cognitive Turn-taking Model (CTTM).",
    no_args_is_help=True,
    add_completion=False,
    pretty_exceptions_enable=False,
)
console = Console()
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


def _summary_table(summary, title: str) -> Table:
    table = Table(title=title)
    for col in summary.columns:
        table.add_column(str(col), justify="left" if col == "subject" else "right")
    for row in summary.itertuples(index=False):
        table.add_row(*[f"{v:.1f}" if isinstance(v, float) else str(v) for v in row])
    return table


@app.command()
@clean_errors
def simulate(
    out: Annotated[Path, typer.Option("--out", help="Dataset folder to write.")],
    subjects: Annotated[int, typer.Option(help="Number of simulated subjects.")] = 12,
    trials: Annotated[int, typer.Option(help="Trials per subject.")] = 5,
    seed: Annotated[int, typer.Option(help="Random seed.")] = 0,
    difficulty: Annotated[float, typer.Option(help="Noise/confounder scale (1 = default).")] = 1.0,
    csv: Annotated[bool, typer.Option("--csv", help="Write signals as CSV, not Parquet.")] = False,
) -> None:
    """Simulate the surgical turn-taking dataset and write it in the dataset layout."""
    from cttm.data.synthetic import SimulatorConfig
    from cttm.data.synthetic import simulate as run_simulation
    from cttm.data.tables import save_dataset

    cfg = SimulatorConfig(n_subjects=subjects, n_trials=trials, difficulty=difficulty)
    with progress_bar() as bar:
        task = bar.add_task("simulating trials", total=subjects * trials)
        ds = run_simulation(cfg, seed=seed, progress=lambda d, t: bar.update(task, completed=d))
        task2 = bar.add_task("writing files", total=len(ds.recordings))
        save_dataset(out, ds.recordings, ds.annotations, name=ds.name, units=ds.units,
                     signal_format="csv" if csv else "parquet",
                     progress=lambda d, t: bar.update(task2, completed=d))
    events, report = ds.segment()
    console.print(_summary_table(events.summary(), f"{ds.name} (seed {seed}) → {out}"))
    for message in report.messages[:3]:
        console.print(f"[dim]{message}[/]")


@app.command()
@clean_errors
def info(
    dataset: Annotated[Path, typer.Argument(help="Dataset folder (with dataset.toml).")],
) -> None:
    """Print a dataset's summary: events per subject and class, and event lengths."""
    from cttm.data.tables import load_dataset

    ds = load_dataset(dataset)
    events, report = ds.segment()
    console.print(_summary_table(
        events.summary(),
        f"{ds.name}: {len(ds.recordings)} trials, {events.n_channels} channels at "
        f"{events.sample_rate_hz:g} Hz",
    ))
    if report.n_truncated:
        console.print(f"[dim]{report.n_truncated} events longer than {ds.max_samples} samples "
                      "keep their first samples.[/]")


@app.command("plot-trial")
@clean_errors
def plot_trial_command(
    dataset: Annotated[Path, typer.Argument(help="Dataset folder, or 'synthetic'.")],
    out: Annotated[Path, typer.Option("--out", help="PNG file to write.")],
    subject: Annotated[str | None, typer.Option(help="Subject id (default: first).")] = None,
    trial: Annotated[str | None, typer.Option(help="Trial id (default: first).")] = None,
    start_s: Annotated[float, typer.Option(help="Window start (s).")] = 0.0,
    stop_s: Annotated[float, typer.Option(help="Window end (s).")] = 30.0,
    seed: Annotated[int, typer.Option(help="Seed when DATASET is 'synthetic'.")] = 0,
) -> None:
    """Plot one trial's key channels with its give/keep events shaded."""
    from cttm.exceptions import DataError
    from cttm.plots_trial import plot_trial

    if str(dataset) == "synthetic":
        from cttm.data.synthetic import SimulatorConfig
        from cttm.data.synthetic import simulate as run_simulation

        ds: Any = run_simulation(SimulatorConfig(n_subjects=1, n_trials=1), seed=seed)
    else:
        from cttm.data.tables import load_dataset

        ds = load_dataset(dataset)
    pairs = list(zip(ds.recordings, ds.annotations, strict=True))
    chosen = [(r, a) for r, a in pairs
              if (subject is None or r.subject == subject)
              and (trial is None or str(r.trial) == trial)]
    if not chosen:
        raise DataError(f"No trial matches subject={subject!r}, trial={trial!r}.")
    rec, ann = chosen[0]
    out.parent.mkdir(parents=True, exist_ok=True)
    plot_trial(rec, ann, window_s=(start_s, stop_s), out=out)
    console.print(f"wrote {out}")


@app.command()
@clean_errors
def demo(
    out: Annotated[Path, typer.Option("--out", help="Output folder.")] = Path("runs/demo"),
    seed: Annotated[int, typer.Option(help="Random seed.")] = 0,
) -> None:
    """The main job: simulate the built-in dataset and summarise it."""
    simulate(out=out / "data", subjects=12, trials=5, seed=seed, difficulty=1.0, csv=False)


def main() -> None:  # the console-script entry point
    app()


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
