"""The Evaluate panel of `cttm`: evaluate, demo, tables.

No logic lives here; every command is a thin wrapper over a library function, and every
CTTMError becomes one red line on stderr and exit status 1 (no traceback).
"""

from __future__ import annotations

from pathlib import Path
from typing import Annotated, Any

import typer
from rich.table import Table

from cttm.cli._common import (
    SCHEDULER_HELP,
    SVM_NEIGHBOURHOOD_HELP,
    SVM_SEARCH_HELP,
    app,
    clean_errors,
    console,
    output_path,
    progress_bar,
)

FORCE_HELP = "Write even if the output exists (files of the same name are replaced)."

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
    force: Annotated[bool, typer.Option("--force", help=FORCE_HELP)] = False,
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


@app.command()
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
    channels: Annotated[str | None, typer.Option(
        help="Comma-separated channels (default: the cue channels, else the first 8).")] = None,
    force: Annotated[bool, typer.Option("--force", help=FORCE_HELP)] = False,
) -> None:
    """Plot one trial's key channels with its give/keep events shaded."""
    from cttm.exceptions import ConfigError, DataError

    output_path(out, force=force, kind="file")
    from cttm.plots import plot_trial

    if not start_s < stop_s:
        raise ConfigError(f"--start-s ({start_s}) must be before --stop-s ({stop_s}).")
    names = None if channels is None else [c.strip() for c in channels.split(",") if c.strip()]
    if str(dataset) == "synthetic":  # the dataset `cttm simulate --seed SEED` writes
        from cttm.data.synthetic import simulate_trial

        if trial is not None and not trial.strip().isdigit():
            raise ConfigError(f"--trial must be a trial number. Got {trial!r}.")
        rec, ann = simulate_trial(subject or "P01", int(trial or 1), seed=seed)
    else:
        from cttm.data.tables import load_dataset

        ds: Any = load_dataset(dataset)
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


def _parse_taus(text: str | None) -> tuple[float, ...]:
    from cttm.config import PAPER_TAUS
    from cttm.exceptions import ConfigError

    if text is None:
        return PAPER_TAUS
    try:
        return tuple(float(t) for t in text.split(",") if t.strip())
    except ValueError:
        raise ConfigError(f"--taus must be comma-separated numbers. Got {text!r}.") from None


def _available_methods() -> list[str]:
    """The demo's methods: every installed method but the anchors, which need an
    environment of their own and run only when named (`cttm evaluate --methods`)."""
    import importlib

    from cttm.experiment import ANCHOR_METHODS, METHODS

    modules = {"cttm": "cttm", "dtw": "dtw", "ishii": "ishii", "snn-png": "snn_png",
               "prefix-lr": "prefix_lr", "cttm-plus": "cttm_plus", "snn-strings": "snn_strings"}
    found = []
    for name in METHODS:
        if name in ANCHOR_METHODS:
            continue
        try:
            importlib.import_module(f"cttm.models.{modules[name]}")
        except ImportError:
            continue
        found.append(name)
    return found


def _results_table(results: dict[str, Any]) -> Table:
    taus = results["taus"]
    table = Table(title=f"F1(give) by τ — {results['dataset']['name']}")
    table.add_column("method")
    for t in taus:
        table.add_column(f"{t:g}", justify="right")
    for name, block in results["methods"].items():
        table.add_row(name, *[f"{v:.3f}" for v in block["f1_give"]])
    floor = next(iter(results["methods"].values()))["all_give_f1"]
    table.add_row("[dim]all-give[/]", *[f"[dim]{floor:.3f}[/]"] * len(taus))
    return table


def _evaluate(dataset: str, methods: list[str], out: Path, taus: tuple[float, ...], seed: int,
              n_jobs: int, figures: bool = True, **options: Any) -> dict[str, Any]:
    from cttm._validation import check_taus
    from cttm.experiment import check_experiment_options, run_experiment

    check_taus(taus)
    check_experiment_options(methods=methods, n_jobs=n_jobs, **{
        k: v for k, v in options.items()
        if k in ("n_boot", "repeats", "nan_policy", "svm_search", "svm_neighbourhood")})

    with progress_bar() as bar:
        tasks: dict[str, Any] = {}
        stages: dict[tuple[str, str], Any] = {}

        def on_fold(method: str, done: int, total: int) -> None:
            if method not in tasks:
                tasks[method] = bar.add_task(f"{method}: folds", total=total)
            bar.update(tasks[method], completed=done, total=total)

        def on_stage(method: str, stage: str, done: int, total: int) -> None:
            key = (method, stage)
            if key not in stages:
                stages[key] = bar.add_task(f"  {method}: {stage}", total=total)
            bar.update(stages[key], completed=done, total=total)

        for m in methods:
            on_fold(m, 0, 1)
        results = run_experiment(dataset, methods=methods, out=out, taus=taus, seed=seed,
                                 n_jobs=n_jobs, figures=figures, on_fold=on_fold,
                                 on_stage=on_stage if n_jobs == 1 else None, **options)
    console.print(_results_table(results))
    secs = results["seconds"]
    console.print("time (s): " + ", ".join(f"{k} {v:.1f}" for k, v in secs.items()))
    console.print(f"wrote {out / 'results.json'}, {out / 'report.md'} and figures")
    return results


@app.command()
@clean_errors
def evaluate(
    dataset: Annotated[str, typer.Argument(help="'synthetic', a dataset folder, 'hri:PATH', "
                                                "'watch' or 'blink'.")],
    methods: Annotated[str, typer.Option(help="Comma-separated: cttm,dtw,ishii,snn-png,"
                                              "prefix-lr,cttm-plus,snn-strings; the anchors "
                                              "minirocket,teaser (`make anchors`),nonmyopic."
                                              )] = "cttm",
    out: Annotated[Path, typer.Option("--out", help="Output folder.")] = Path("runs/evaluate"),
    taus: Annotated[str | None, typer.Option(help="Comma-separated τ (default 0.1..1.0).")]
    = None,
    seed: Annotated[int, typer.Option(help="Model seed (every method's random_state).")] = 0,
    data_seed: Annotated[int, typer.Option("--data-seed", help="Seed of the simulated data "
                                                               "when DATASET is 'synthetic'.")]
    = 0,
    n_jobs: Annotated[int, typer.Option("--n-jobs", help="Folds in parallel (-1: all "
                                                         "cores; 1 shows per-stage bars).")]
    = -1,
    figures: Annotated[bool, typer.Option(help="Write figures.")] = True,
    n_boot: Annotated[int, typer.Option("--n-boot", help="Subject-bootstrap replicates of "
                                                         "the 95 % intervals (0: none).")]
    = 2000,
    reference: Annotated[str, typer.Option(help="Method the paired differences are taken "
                                                "against.")] = "prefix-lr",
    repeats: Annotated[int, typer.Option(help="Rerun each method with K model seeds and "
                                              "report the spread.")] = 1,
    scheduler: Annotated[str | None, typer.Option(help=SCHEDULER_HELP)] = None,
    nan_policy: Annotated[str, typer.Option(
        "--nan-policy", help="'raise' on a non-finite sample, or 'interpolate' it.")] = "raise",
    svm_search: Annotated[str | None, typer.Option("--svm-search", help=SVM_SEARCH_HELP)]
    = None,
    svm_neighbourhood: Annotated[int | None, typer.Option(
        "--svm-neighbourhood", help=SVM_NEIGHBOURHOOD_HELP)] = None,
    force: Annotated[bool, typer.Option("--force", help=FORCE_HELP)] = False,
) -> None:
    """Leave-one-subject-out early evaluation: results.json, report.md and figures."""
    from cttm.exceptions import ConfigError
    from cttm.experiment import METHODS

    names = [m.strip() for m in methods.split(",") if m.strip()]
    if not names:
        raise ConfigError(f"--methods names no method. Got {methods!r}; give one or more of "
                          f"{','.join(METHODS)}.")
    parsed_taus = _parse_taus(taus)
    output_path(out, force=force)
    _evaluate(dataset, names, out, parsed_taus, seed, n_jobs, figures, n_boot=n_boot,
              reference=reference, repeats=repeats, data_seed=data_seed,
              scheduler=scheduler, nan_policy=nan_policy, svm_search=svm_search,
              svm_neighbourhood=svm_neighbourhood)


@app.command()
@clean_errors
def demo(
    out: Annotated[Path, typer.Option("--out", help="Output folder.")] = Path("runs/demo"),
    seed: Annotated[int, typer.Option(help="Model seed (every method's random_state).")] = 0,
    data_seed: Annotated[int, typer.Option("--data-seed", help="Seed of the simulated data.")]
    = 0,
    n_jobs: Annotated[int, typer.Option("--n-jobs", help="Folds in parallel.")] = -1,
    svm_search: Annotated[str | None, typer.Option("--svm-search", help=SVM_SEARCH_HELP)]
    = None,
    scheduler: Annotated[str | None, typer.Option(help=SCHEDULER_HELP)] = None,
    svm_neighbourhood: Annotated[int | None, typer.Option(
        "--svm-neighbourhood", help=SVM_NEIGHBOURHOOD_HELP)] = None,
    force: Annotated[bool, typer.Option("--force", help=FORCE_HELP)] = False,
) -> None:
    """The main job: every method, leave-one-subject-out, on the built-in simulated dataset.

    The field's anchors (minirocket, teaser, nonmyopic) are left out: they run when named,
    `cttm evaluate synthetic --methods minirocket,teaser,nonmyopic`.
    """
    output_path(out, force=force)
    _evaluate("synthetic", _available_methods(), out, _parse_taus(None), seed, n_jobs,
              data_seed=data_seed, svm_search=svm_search, scheduler=scheduler,
              svm_neighbourhood=svm_neighbourhood)


@app.command()
@clean_errors
def features(
    dataset: Annotated[str, typer.Argument(help="Dataset folder, 'synthetic', 'hri:PATH', "
                                                "'watch' or 'blink'.")],
    out: Annotated[Path | None, typer.Option("--out", help="TSV file for the full ranking "
                                                           "(default: DATASET/features.tsv).")]
    = None,
    top: Annotated[int, typer.Option(help="Rows to print.")] = 10,
    seed: Annotated[int, typer.Option(help="Seed when DATASET is 'synthetic'.")] = 0,
    force: Annotated[bool, typer.Option("--force", help=FORCE_HELP)] = False,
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
