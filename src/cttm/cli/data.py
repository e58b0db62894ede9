"""The `cttm import` and `cttm agreement` commands: argument parsing over cttm.data.

Registered on the shared app of `cttm.cli._common` when `cttm.cli` imports this module.
No logic lives here.
"""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer
from rich.table import Table

from cttm.cli._common import app, clean_errors, output_path
from cttm.exceptions import DataError

__all__ = ["agreement_command", "import_command"]


def _parse_label_map(pairs: list[str] | None) -> dict[str, str] | None:
    if not pairs:
        return None
    mapping = {}
    for pair in pairs:
        value, sep, label = pair.rpartition("=")
        if not sep or not value:
            raise DataError(f"--label {pair!r}: write VALUE=give or VALUE=keep.")
        mapping[value] = label
    return mapping


@app.command("import")
@clean_errors
def import_command(
    manifest: Annotated[Path, typer.Argument(help="Manifest of sessions (.toml or .csv).")],
    out: Annotated[Path, typer.Option("--out", help="Dataset folder to write.")],
    csv: Annotated[bool, typer.Option("--csv", help="Write signals as CSV, not Parquet.")] = False,
    force: Annotated[bool, typer.Option(
        "--force", help="Write even if the folder exists (files of the same name are replaced).")
    ] = False,
    on_truncated: Annotated[str, typer.Option(
        "--on-truncated", help="A truncated XDF file: 'raise', or 'warn' and import what is "
                               "there.")] = "raise",
) -> None:
    """Convert recorded sessions (XDF + annotations) into a dataset folder."""
    from cttm._validation import check_choice
    from cttm.cli._common import console, progress_bar
    from cttm.data.importer import import_manifest, read_manifest

    check_choice(on_truncated, "on_truncated", ("raise", "warn"))
    man = read_manifest(manifest)
    output_path(out, force=force)
    with progress_bar() as bar:
        task = bar.add_task("importing sessions", total=len(man.sessions))
        summary = import_manifest(man, out, signal_format="csv" if csv else "parquet",
                                  progress=lambda d, t: bar.update(task, completed=d),
                                  on_truncated=on_truncated)
    table = Table(title=f"{summary.name} → {summary.path}: {len(summary.channel_names)} "
                        f"channels at {summary.sample_rate_hz:g} Hz")
    for col in summary.sessions.columns:
        table.add_column(str(col), justify="left" if col == "subject" else "right")
    for row in summary.sessions.itertuples(index=False):
        table.add_row(*[str(v) for v in row])
    console.print(table)
    for message in summary.messages:
        console.print(f"[yellow]{message}[/]")


@app.command("agreement")
@clean_errors
def agreement_command(
    first: Annotated[Path, typer.Argument(help="First annotator's file (.eaf/.TextGrid/.tsv).")],
    second: Annotated[Path | None, typer.Argument(
        help="Second annotator's file (default: the first file, another tier).")] = None,
    tier: Annotated[str | None, typer.Option(help="Tier of the first annotator.")] = None,
    tier2: Annotated[str | None, typer.Option(
        "--tier2", help="Tier of the second annotator (default: --tier).")] = None,
    duration_s: Annotated[float | None, typer.Option(
        help="Annotated span from 0 s (default: the last event's end).")] = None,
    rate_hz: Annotated[float, typer.Option(help="Grid rate (Hz).")] = 20.0,
    label: Annotated[list[str] | None, typer.Option(
        "--label", help="Map an annotation value to give/keep, e.g. --label request=give.")
    ] = None,
    ignore_unknown: Annotated[bool, typer.Option(
        help="Drop annotation values that --label does not map.")] = False,
) -> None:
    """Cohen's κ between two annotators' tiers on a 20 Hz give/keep/none grid."""
    import numpy as np

    from cttm.cli._common import console
    from cttm.data.annotations import agreement, label_grid, read_annotations

    mapping = _parse_label_map(label)
    second_path = second if second is not None else first
    second_tier = tier2 if tier2 is not None else tier
    if second is None and tier2 is None:
        raise DataError("Give a second file, or --tier2 for another tier of the same file.")
    a = read_annotations(first, tier=tier, label_map=mapping, ignore_unknown=ignore_unknown)
    b = read_annotations(second_path, tier=second_tier, label_map=mapping,
                         ignore_unknown=ignore_unknown)
    if duration_s is None:
        ends = [float(np.max(x.onset_s + x.duration_s)) for x in (a, b) if len(x)]
        if not ends:
            raise DataError("Neither annotator has a give/keep event; nothing to compare.")
        duration_s = max(ends)
    kappa = agreement(a, b, duration_s, rate_hz)
    grid_a, grid_b = label_grid(a, duration_s, rate_hz), label_grid(b, duration_s, rate_hz)
    table = Table(title=f"Cohen's κ = {kappa:.3f} over {duration_s:.1f} s at {rate_hz:g} Hz "
                        f"({100 * float(np.mean(grid_a == grid_b)):.1f} % of samples agree)")
    classes = ["give", "keep", "none"]
    table.add_column("first \\ second")
    for c in classes:
        table.add_column(c, justify="right")
    for ca in classes:
        table.add_row(ca, *[str(int(np.sum((grid_a == ca) & (grid_b == cb)))) for cb in classes])
    console.print(table)
