"""The Data panel of `cttm`: simulate, info, plot-trial, import, agreement, features.

Argument parsing over cttm.data and cttm.features; registered on the shared app of
`cttm.cli._common` when `cttm.cli` imports this module. No logic lives here.
"""

from __future__ import annotations

from pathlib import Path
from typing import Annotated, Any

import typer
from rich.table import Table

from cttm.cli._common import ForceOption, app, clean_errors, console, output_path, progress_bar
from cttm.exceptions import DataError

__all__ = ["agreement_command", "features", "import_command", "info", "plot_trial_command",
           "simulate"]


def _summary_table(summary, title: str) -> Table:
    table = Table(title=title)
    for col in summary.columns:
        table.add_column(str(col), justify="left" if col == "subject" else "right")
    for row in summary.itertuples(index=False):
        table.add_row(*[f"{v:.1f}" if isinstance(v, float) else str(v) for v in row])
    return table


@app.command(rich_help_panel="Data")
@clean_errors
def simulate(
    out: Annotated[Path, typer.Option("--out", help="Dataset folder to write.")],
    subjects: Annotated[int, typer.Option(help="Number of simulated subjects.")] = 12,
    trials: Annotated[int, typer.Option(help="Trials per subject.")] = 5,
    seed: Annotated[int, typer.Option(help="Random seed.")] = 0,
    difficulty: Annotated[float, typer.Option(help="Noise/confounder scale (1 = default).")] = 1.0,
    csv: Annotated[bool, typer.Option("--csv", help="Write signals as CSV, not Parquet.")] = False,
    force: ForceOption = False,
) -> None:
    """Simulate the surgical turn-taking dataset and write it in the dataset layout."""
    output_path(out, force=force)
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


@app.command(rich_help_panel="Data")
@clean_errors
def info(
    dataset: Annotated[Path, typer.Argument(help="Dataset folder (with dataset.toml).")],
    nan_policy: Annotated[str, typer.Option(
        "--nan-policy", help="'raise' on a non-finite sample, or 'interpolate' it.")] = "raise",
) -> None:
    """Print a dataset's summary: events per subject and class, and event lengths."""
    from cttm.data.tables import load_dataset

    ds = load_dataset(dataset, nan_policy=nan_policy)
    events, report = ds.segment()
    console.print(_summary_table(
        events.summary(),
        f"{ds.name}: {len(ds.recordings)} trials, {events.n_channels} channels at "
        f"{events.sample_rate_hz:g} Hz",
    ))
    if report.n_truncated:
        console.print(f"[dim]{report.n_truncated} events longer than {ds.max_samples} samples "
                      "keep their first samples.[/]")


@app.command("plot-trial", rich_help_panel="Data")
@clean_errors
def plot_trial_command(
    dataset: Annotated[str, typer.Argument(help="A dataset folder, or 'synthetic' (the "
                                                "simulator's trial, as `cttm simulate` "
                                                "writes it).")],
    out: Annotated[Path, typer.Option("--out", help="PNG file to write.")],
    subject: Annotated[str | None, typer.Option(help="Subject id (default: first).")] = None,
    trial: Annotated[str | None, typer.Option(help="Trial id (default: first).")] = None,
    start_s: Annotated[float, typer.Option(help="Window start (s).")] = 0.0,
    stop_s: Annotated[float, typer.Option(help="Window end (s).")] = 30.0,
    seed: Annotated[int, typer.Option(help="Seed when DATASET is 'synthetic'.")] = 0,
    channels: Annotated[str | None, typer.Option(
        help="Comma-separated channels (default: the cue channels, else the first 8).")] = None,
    force: ForceOption = False,
) -> None:
    """Plot one trial's key channels with its give/keep events shaded."""
    from cttm.exceptions import ConfigError, DataError

    output_path(out, force=force, kind="file")
    from cttm.plots import plot_trial

    if not start_s < stop_s:
        raise ConfigError(f"--start-s ({start_s}) must be before --stop-s ({stop_s}).")
    names = None if channels is None else [c.strip() for c in channels.split(",") if c.strip()]
    from cttm.data.specs import parse_spec

    spec = parse_spec(dataset)
    if spec.kind not in ("synthetic", "folder"):
        raise ConfigError(f"plot-trial plots a continuous trial: 'synthetic' or a dataset "
                          f"folder. Got {dataset!r} (cut events only).")
    if spec.kind == "synthetic":  # the dataset `cttm simulate --seed SEED` writes
        from cttm.data.synthetic import simulate_trial

        if trial is not None and not trial.strip().isdigit():
            raise ConfigError(f"--trial must be a trial number. Got {trial!r}.")
        rec, ann = simulate_trial(subject or "P01", int(trial or 1), seed=seed)
    else:
        from cttm.data.tables import load_dataset

        ds: Any = load_dataset(spec.path)
        pairs = list(zip(ds.recordings, ds.annotations, strict=True))
        chosen = [(r, a) for r, a in pairs
                  if (subject is None or r.subject == subject)
                  and (trial is None or str(r.trial) == trial)]
        if not chosen:
            known = ", ".join(f"{r.subject}/{r.trial}" for r, _ in pairs[:10])
            raise DataError(f"No trial matches subject={subject!r}, trial={trial!r}; "
                            f"subject/trial pairs: {known}{', …' if len(pairs) > 10 else ''}.")
        rec, ann = chosen[0]
    out.parent.mkdir(parents=True, exist_ok=True)
    plot_trial(rec, ann, channels=names, window_s=(start_s, stop_s), out=out)
    console.print(f"wrote {out}")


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


@app.command("import", rich_help_panel="Data")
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


@app.command("agreement", rich_help_panel="Data")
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


@app.command(rich_help_panel="Data")
@clean_errors
def features(
    dataset: Annotated[str, typer.Argument(help="Dataset folder, 'synthetic', 'hri:PATH', "
                                                "'watch' or 'blink'.")],
    out: Annotated[Path | None, typer.Option("--out", help="TSV file for the full ranking "
                                                           "(default: DATASET/features.tsv).")]
    = None,
    top: Annotated[int, typer.Option(help="Rows to print.")] = 10,
    seed: Annotated[int, typer.Option(help="Seed when DATASET is 'synthetic'.")] = 0,
    force: ForceOption = False,
) -> None:
    """Rank every <channel>_<filter> encoding by χ² on all events (like the paper's Table I)."""
    from cttm.experiment import resolve_dataset
    from cttm.features.extractor import FeatureExtractor

    target = out if out is not None else (
        Path(dataset) / "features.tsv" if Path(dataset).is_dir() else Path("features.tsv"))
    output_path(target, force=force, kind="file")
    info = resolve_dataset(dataset, seed=seed)
    ev = info.events
    ranking = FeatureExtractor(channel_names=ev.channel_names).fit(list(ev.X), ev.y).ranking_
    table = Table(title=f"Top {top} encodings by χ² — {info.name}")
    for col in ("rank", "channel", "filter", "chi2"):
        table.add_column(col, justify="right" if col in ("rank", "chi2") else "left")
    for row in ranking.head(top).itertuples(index=False):
        table.add_row(str(row.rank), row.channel, row.filter, f"{row.chi2:.1f}")
    console.print(table)
    target.parent.mkdir(parents=True, exist_ok=True)
    ranking.to_csv(target, sep="\t", index=False)
    console.print(f"wrote {target}")
