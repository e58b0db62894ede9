"""The `cttm train`, `cttm inspect`, `cttm predict` and `cttm raster` commands.

Argument parsing over `cttm.deploy` (train, model card, predict) and the model files of
`cttm.models.persist`; registered on the shared app of `cttm.cli._common` when `cttm.cli`
imports this module. No logic lives here.
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Annotated, Any

import typer

from cttm.cli._common import (
    SVM_NEIGHBOURHOOD_HELP,
    SVM_SEARCH_HELP,
    app,
    clean_errors,
    console,
    output_path,
    parse_taus,
    progress_bar,
    renamed_option,
)
from cttm.config import MAX_EVENT_SAMPLES
from cttm.exceptions import ConfigError
from cttm.models.registry import method_names, methods_help

SAVEABLE_HELP = methods_help(method_names(saveable=True)) + "."

__all__ = ["inspect_command", "predict_command", "raster_command", "train_command"]


@app.command("train", rich_help_panel="Deploy")
@clean_errors
def train_command(
    dataset: Annotated[str, typer.Argument(help="Dataset folder, 'synthetic', 'hri:PATH', "
                                                "'watch' or 'blink'.")],
    out: Annotated[Path, typer.Option("--out", help="Model file to write (*.cttm.npz); the "
                                                    "Markdown card goes beside it (*.cttm.md).")],
    method: Annotated[str, typer.Option("--method", help=SAVEABLE_HELP)] = "cttm",
    taus: Annotated[str | None, typer.Option(help="Comma-separated τ with their own readout "
                                                  "(default 0.1..1.0).")] = None,
    cv: Annotated[bool, typer.Option("--cv", help="First score the method per τ by "
                                                  "leave-one-subject-out over the training "
                                                  "subjects (one refit per subject) and store "
                                                  "the scores in the card.")] = False,
    config: Annotated[Path | None, typer.Option(
        "--config", help="CTTM configuration as TOML (cttm, snn-png, snn-strings and cttm-plus; "
                         "default: the paper's).")] = None,
    seed: Annotated[int, typer.Option(help="Random seed.")] = 0,
    n_jobs: Annotated[int, typer.Option("--n-jobs", help="Threads (-1: all cores).")] = -1,
    svm_search: Annotated[str | None, typer.Option("--svm-search", help=SVM_SEARCH_HELP)]
    = None,
    svm_neighbourhood: Annotated[int | None, typer.Option(
        "--svm-neighbourhood", help=SVM_NEIGHBOURHOOD_HELP)] = None,
) -> None:
    """Fit a method on every event of a dataset; write the safe model file and its card."""
    from cttm.config import PAPER_TAUS, CTTMConfig, from_toml
    from cttm.deploy import train_model

    cfg = None
    if config is not None:
        try:
            text = config.read_text(encoding="utf-8")
        except UnicodeDecodeError:
            raise ConfigError(f"--config {config}: not UTF-8 text.") from None
        try:
            cfg = from_toml(CTTMConfig, text)
        except ConfigError as exc:
            raise ConfigError(f"--config {config}: {exc}") from None

    if n_jobs == 0 or n_jobs < -1:
        raise ConfigError(f"--n-jobs must be -1 (all cores) or a positive number. Got {n_jobs}.")
    from cttm.experiment import check_svm_search

    check_svm_search(svm_search, svm_neighbourhood)
    output_path(out, force=False, kind="file")
    with progress_bar() as bar:
        tasks: dict[str, Any] = {}

        def on_stage(stage: str, done: int, total: int) -> None:
            if stage not in tasks:
                tasks[stage] = bar.add_task(stage, total=total)
            bar.update(tasks[stage], completed=done, total=total)

        result = train_model(dataset, method, out, taus=parse_taus(taus, PAPER_TAUS), seed=seed,
                             n_jobs=n_jobs, cv=cv, config=cfg, on_stage=on_stage,
                             svm_search=svm_search, svm_neighbourhood=svm_neighbourhood,
                             on_fold=lambda d, t: on_stage("cross-validation folds", d, t))
    td = result.card["training_data"]
    selected = [s["name"] for s in result.card["selected_encodings"]]
    shown = ", ".join(selected[:10]) + (f" and {len(selected) - 10} more"
                                        if len(selected) > 10 else "")
    console.print(f"{method}: trained on {td['n_events']} events of {td['n_subjects']} "
                  f"subjects" + (f"; encodings {shown}" if selected else ""),
                  highlight=False, markup=False)
    console.print(f"wrote {result.path} (sha256 {result.sha256[:16]}…) and {result.card_path}",
                  highlight=False, markup=False)


@app.command("inspect", rich_help_panel="Deploy")
@clean_errors
def inspect_command(
    model_path: Annotated[Path, typer.Argument(help="Model file (*.cttm.npz).")],
    as_json: Annotated[bool, typer.Option("--json", help="Print the card as JSON.")] = False,
) -> None:
    """Verify a model file and print its model card (Markdown, or JSON with --json)."""
    from cttm.deploy import card_markdown, model_card
    from cttm.models.persist import load_model_file

    if as_json:
        print(json.dumps(model_card(model_path), indent=2, sort_keys=True))
        return
    loaded = load_model_file(model_path)
    print(card_markdown(loaded.header, (loaded.extra or {}).get("card"), loaded.sha256),
          end="")


@app.command("predict", rich_help_panel="Deploy")
@clean_errors
def predict_command(
    model_path: Annotated[Path, typer.Argument(help="Model file from 'cttm train'.")],
    data: Annotated[str, typer.Argument(help="A dataset (folder, 'synthetic', ...), an .xdf "
                                             "recording, or a signals table (.csv/.tsv/"
                                             ".parquet, first column 'time').")],
    events: Annotated[Path | None, typer.Option(
        "--events", help="Events table (onset, duration in s; trial_type optional) for an "
                         "XDF file or a signals table.")] = None,
    taus: Annotated[str, typer.Option("--taus", help="Observed fraction(s) of each event, "
                                                     "comma-separated.")] = "1.0",
    tau: Annotated[str | None, typer.Option("--tau", hidden=True,
                                            help="Old spelling of --taus.")] = None,
    sample_rate_hz: Annotated[float | None, typer.Option(
        "--sample-rate-hz", help="Rate of a signals table (default: the model's).")] = None,
    max_samples: Annotated[int, typer.Option(help="Longer events keep their first samples.")]
    = MAX_EVENT_SAMPLES,
    out: Annotated[Path | None, typer.Option("--out", help="TSV file of per-event "
                                                           "predictions.")] = None,
    seed: Annotated[int, typer.Option(help="Seed when DATA is 'synthetic'.")] = 0,
) -> None:
    """Predict give/keep for every event's τ-prefix with any saved model (its own labels)."""
    from cttm.deploy import predict_data

    if out is not None and out.is_dir():
        raise ConfigError(f"--out {out} is a folder; give a file name such as "
                          f"{out / 'predictions.tsv'}.")
    if out is not None:
        output_path(out, force=False, kind="file")
    if max_samples < 1:
        raise ConfigError(f"--max-samples must be >= 1. Got {max_samples}.")
    taus = parse_taus(renamed_option(taus, tau, new="--taus", old="--tau", default="1.0"),
                      (1.0,))
    result = predict_data(model_path, data, taus=taus, events=events,
                          sample_rate_hz=sample_rate_hz, max_samples=max_samples, seed=seed)
    frame = result.frame
    n_events = len(frame) // len(taus)
    if result.metrics is not None:
        for m in result.metrics:
            console.print(f"τ = {m['tau']:g}: F1(give) {m['f1_give']:.3f}, macro-F1 "
                          f"{m['macro_f1']:.3f}, balanced accuracy "
                          f"{m['balanced_accuracy']:.3f} on {n_events} events", highlight=False)
    else:
        for tau_value, part in frame.groupby("tau", sort=True):
            console.print(f"τ = {tau_value:g}: {int(part['predicted'].sum())} give, "
                          f"{int((part['predicted'] == 0).sum())} keep of {len(part)} events "
                          "(no labels in the data)", highlight=False)
    if out is not None:
        out.parent.mkdir(parents=True, exist_ok=True)
        frame.to_csv(out, sep="\t", index=False)
        console.print(f"wrote {out}", highlight=False, markup=False)


@app.command("raster", rich_help_panel="Deploy")
@clean_errors
def raster_command(
    model_path: Annotated[Path, typer.Argument(help="A cttm, snn-png, snn-strings or "
                                                    "cttm-plus model file.")],
    dataset: Annotated[str, typer.Argument(help="Dataset folder (or another dataset spec).")],
    out: Annotated[Path, typer.Option("--out", help="PNG file to write.")],
    event: Annotated[int, typer.Option(help="Event index.")] = 0,
    feature: Annotated[int, typer.Option(help="Network (selected feature) index.")] = 0,
    tau: Annotated[float, typer.Option(help="Observed fraction in (0, 1].")] = 1.0,
    seed: Annotated[int, typer.Option(help="Seed when DATASET is 'synthetic'.")] = 0,
) -> None:
    """Plot the firing map of one event in one network, with its NHNF (paper Fig. 5)."""
    from cttm._prefix import truncate_events
    from cttm.experiment import resolve_dataset
    from cttm.models.persist import load_model
    from cttm.plots import plot_nhnf_over_raster

    if not (math.isfinite(tau) and 0 < tau <= 1):
        raise ConfigError(f"--tau must be a number in (0, 1]. Got {tau}.")
    output_path(out, force=False, kind="file")
    model = load_model(model_path)
    if callable(getattr(model, "front_end", None)):  # cttm-plus: the front end of τ
        front = model.front_end(tau)
        extractor, quantizer, bank = front.extractor, front.quantizer, front.bank
    else:
        extractor, quantizer, bank = (getattr(model, name, None) for name in (
            "feature_extractor_", "quantizer_", "bank_"))
    if bank is None:
        raise ConfigError(f"{model_path} holds a {type(model).__name__}, which has no spiking "
                          "networks; raster needs a cttm, snn-png, snn-strings or cttm-plus "
                          "model.")
    ev = resolve_dataset(dataset, seed=seed).events
    if not 0 <= event < len(ev):
        raise ConfigError(f"--event must be in [0, {len(ev)}). Got {event}.")
    if not 0 <= feature < bank.n_features:
        raise ConfigError(f"--feature must be in [0, {bank.n_features}). Got {feature}.")
    x = ev.X[event][:, model.column_order(ev.channel_names, ev.sample_rate_hz)]
    encoded = extractor.transform(truncate_events([x], tau))
    levels = quantizer.transform(encoded)
    batch = bank.responses([[levels[0]]], feature)
    label = "give" if ev.y[event] == 1 else "keep"
    out.parent.mkdir(parents=True, exist_ok=True)
    plot_nhnf_over_raster(batch.spikes_of(0), int(batch.durations_ms[0]),
                          n_neurons=batch.n_neurons, n_bins=bank.descriptor.n_bins,
                          title=f"{ev.describe(event)}, {label}, τ = {tau:g}, network of "
                                f"{extractor.selected_names_[feature]}", out=out)
    console.print(f"wrote {out}", highlight=False, markup=False)


@app.command("groups", rich_help_panel="Deploy")
@clean_errors
def groups_command(
    model_path: Annotated[Path, typer.Argument(help="An snn-png model file.")],
    dataset: Annotated[str, typer.Argument(help="Dataset folder (or another dataset spec).")],
    out: Annotated[Path, typer.Option("--out", help="PNG file to write.")],
    feature: Annotated[int, typer.Option(help="Network (selected feature) index.")] = 0,
    give_event: Annotated[int | None, typer.Option(
        "--give-event", help="Give event shown (default: the first).")] = None,
    keep_event: Annotated[int | None, typer.Option(
        "--keep-event", help="Keep event shown (default: the first).")] = None,
    n_groups: Annotated[int, typer.Option("--n-groups", help="Strongest groups drawn.")] = 4,
    tau: Annotated[float, typer.Option(help="Observed fraction of the two events.")] = 1.0,
    seed: Annotated[int, typer.Option(help="Seed when DATASET is 'synthetic'.")] = 0,
    force: Annotated[bool, typer.Option("--force", help="Replace an existing file.")] = False,
) -> None:
    """Plot one network's strongest polychronous groups and those a give and a keep event
    activate (SNN-PNG's features)."""
    from cttm.deploy import group_figure

    if not (math.isfinite(tau) and 0 < tau <= 1):
        raise ConfigError(f"--tau must be a number in (0, 1]. Got {tau}.")
    if n_groups < 1:
        raise ConfigError(f"--n-groups must be at least 1. Got {n_groups}.")
    output_path(out, force=force, kind="file")
    out.parent.mkdir(parents=True, exist_ok=True)
    summary = group_figure(model_path, dataset, out, feature=feature, give_event=give_event,
                           keep_event=keep_event, n_groups=n_groups, tau=tau, seed=seed)
    console.print(summary, highlight=False, markup=False)
    console.print(f"wrote {out}", highlight=False, markup=False)
