"""Deploy a method: train it on a dataset, describe it in a model card, predict on new data.

`train_model` fits any saveable method (`cttm.models.registry`) on every event of a dataset,
optionally estimates its early scores first by leave-one-subject-out over the training
subjects (`cv=True`), and writes the safe model file (`cttm.models.persist`) with the model
card in its header (``extra["card"]``, covered by the file's digest) and as Markdown beside
it. `model_card` reads the card back from a verified file. `predict_data` runs a saved
model on a dataset, an XDF recording or a signals table plus an events table, with or
without give/keep labels: channels are matched by name and the sample rate is checked
(`EarlyPredictionMixin.column_order`), and labels come from the model's own decision rule.
The command line (`cttm train`, `cttm inspect`, `cttm predict`) only calls these.
docs/architecture.md describes the layering.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from cttm._version import __version__
from cttm.config import MAX_EVENT_SAMPLES, PAPER_TAUS, CTTMConfig
from cttm.data.tables import TABLE_SUFFIXES, read_events_table, signals_columns
from cttm.exceptions import (
    ConfigError,
    DataError,
    ModelFileError,
    ModelOutputError,
)

__all__ = ["PredictionInput", "PredictionResult", "TrainedModel", "card_markdown",
           "card_path_for", "fitted_card", "model_card", "predict_data",
           "read_prediction_input", "streaming_lines", "train_model", "write_card"]

CARD_VERSION = 1


@dataclass(frozen=True)
class TrainedModel:
    """What `train_model` wrote."""

    model: Any
    path: Path
    card_path: Path
    card: dict[str, Any]
    sha256: str


def card_path_for(model_path: str | Path) -> Path:
    """``model.cttm.npz`` → ``model.cttm.md``: the Markdown card beside a model file."""
    p = Path(model_path)
    return p.with_suffix(".md") if p.suffix == ".npz" else p.with_name(p.name + ".md")


def _selected(model: Any) -> list[dict[str, Any]]:
    """The selected encodings with their χ²; CTTM+ with one front end per τ, and
    CTTM-joint (an early and a whole-event front end), give the front end of each τ, with
    its τ."""
    if getattr(model, "early_front_", None) is not None:
        return [{**row, "tau": float(tau)} for tau in model.taus_
                for row in _encodings(model.front_end(float(tau)).extractor)]
    fronts = getattr(model, "fronts_", None)
    if fronts is not None:
        if len(fronts) == 1:
            return _encodings(fronts[0].extractor)
        return [{**row, "tau": float(tau)} for front, tau in zip(fronts, model.taus_,
                                                                 strict=True)
                for row in _encodings(front.extractor)]
    ex = getattr(model, "feature_extractor_", None)
    return [] if ex is None else _encodings(ex)


def polychronous_groups(model: Any) -> list[dict[str, Any]] | None:
    """Per network of an SNN-PNG model: its encoding, group count, longest path and the
    median group size and span (None for a model without groups)."""
    groups = getattr(model, "groups_", None)
    if groups is None:
        return None
    names = model.feature_extractor_.selected_names_
    return [{"network": i, "encoding": str(names[i]), "groups": len(g),
             "longest_path": int(g.longest_path.max()) if len(g) else 0,
             "median_firings": float(np.median(g.sizes)) if len(g) else 0.0,
             "median_span_ms": float(np.median(g.spans_ms)) if len(g) else 0.0}
            for i, g in enumerate(groups)]


def _encodings(ex: Any) -> list[dict[str, Any]]:
    chi2: dict[str, float] = {}
    if ex.ranking_ is not None:
        table = ex.ranking_.set_index("name")["chi2"]
        chi2 = {str(n): float(table[n]) for n in ex.selected_names_ if n in table.index}
    return [{"name": str(n), "chi2": chi2.get(str(n))} for n in ex.selected_names_]


def _choices(model: Any) -> list[dict[str, Any]] | None:
    """CTTM+'s choice per τ (descriptor, m, readout, its setting and inner-CV score, and
    the SVM candidates' grid search)."""
    choices = getattr(model, "choices_", None)
    if choices is None:
        return None
    keys = ("tau", "descriptor", "m", "readout", "C", "gamma", "score_cv", "search",
            "neighbourhood")
    return [{k: c[k] for k in keys if k in c} for c in choices]


def _search(model: Any) -> list[dict[str, Any]]:
    rows = []
    for record in getattr(model, "search_", []) or []:
        rows.append({k: record[k] for k in ("tau", "C", "gamma", "cv", "f1_give_cv", "search",
                                            "neighbourhood") if k in record})
    return rows


def _search_name(row: dict[str, Any]) -> str:
    """A search row's search as the card shows it, e.g. "path (4 neighbours)"."""
    name = str(row.get("search", "exhaustive"))
    return f"{name} ({row['neighbourhood']} neighbours)" if "neighbourhood" in row else name


def _cv_scores(estimator: Any, events: Any, taus: Sequence[float], n_jobs: int,
               progress: Callable[[int, int], None] | None) -> dict[str, Any]:
    from cttm.evaluation.loso import evaluate_early

    n_subjects = int(np.unique(events.groups).size)
    if n_subjects < 2:
        raise DataError(f"--cv needs at least 2 training subjects for leave-one-subject-out; "
                        f"the data have {n_subjects}.")
    result = evaluate_early(estimator, list(events.X), events.y, events.groups, taus=taus,
                            n_jobs=n_jobs, progress=progress)
    keys = ("tau", "f1_give", "macro_f1", "balanced_accuracy", "f1_give_fold_mean",
            "f1_give_fold_sd")
    return {
        "protocol": f"leave-one-subject-out over the {n_subjects} training subjects, "
                    "each fold refitted from scratch with the same parameters",
        "rows": [{k: float(row[k]) for k in keys if k in row} for row in result.per_tau()],
    }


def train_model(
    dataset: Any,
    method: str,
    out: str | Path,
    *,
    taus: Sequence[float] = PAPER_TAUS,
    seed: int = 0,
    n_jobs: int = -1,
    cv: bool = False,
    config: CTTMConfig | None = None,
    extra: dict[str, Any] | None = None,
    on_stage: Callable[[str, int, int], None] | None = None,
    on_fold: Callable[[int, int], None] | None = None,
    svm_search: str | None = None,
    svm_neighbourhood: int | None = None,
) -> TrainedModel:
    """Fit `method` on every event of `dataset` and write the model file and its card.

    Parameters
    ----------
    dataset : str or DatasetInfo
        A dataset spec as for `cttm.experiment.resolve_dataset`, or a resolved one.
    method : str
        A saveable method of the registry (`cttm.models.registry.method_names(saveable=True)`).
    out : path
        The model file to write (conventionally ``*.cttm.npz``); the card goes to
        `card_path_for(out)`.
    taus : sequence of float
        τ with their own readout (methods without per-τ readouts ignore it); also the τ of
        the cross-validated scores.
    cv : bool
        First estimate the early scores per τ by leave-one-subject-out over the training
        subjects (one refit per subject; the reported model is then fitted on all of
        them). Without it the card says that no cross-validated score was computed.
    extra : dict, optional
        More JSON sections for the file's ``extra`` (e.g. streaming settings).
    svm_search : {'exhaustive', 'halving', 'path'}, optional
        The SVM readouts' grid search (as `cttm evaluate --svm-search`); None keeps the
        method's default. The card's ``inner_search`` rows say which ran.
    svm_neighbourhood : {8, 4}, optional
        The 'path' search's climb neighbourhood (as `cttm evaluate --svm-neighbourhood`);
        None keeps the method's default.
    """
    from sklearn.base import clone

    from cttm.experiment import DatasetInfo, make_estimator, resolve_dataset
    from cttm.models.persist import load_model_file, save_model
    from cttm.models.registry import method_info

    if not method_info(method).saveable:
        raise ConfigError(f"The anchor method {method!r} cannot be saved as a model file (its "
                          "fitted state lives in aeon or tslearn objects, not in cttm's model-"
                          f"file components); evaluate it with `cttm evaluate DATASET --methods "
                          f"{method}` instead.")
    out = Path(out)
    if out.is_dir():
        raise ConfigError(f"--out {out} is a folder; give a model file name such as "
                          f"{out / (method + '.cttm.npz')}.")
    if extra is not None and "card" in extra:
        raise ConfigError("extra may not hold a 'card' section; train_model writes it.")
    info = dataset if isinstance(dataset, DatasetInfo) else resolve_dataset(str(dataset),
                                                                            seed=seed)
    ev = info.events
    estimator = make_estimator(method, channel_names=ev.channel_names, seed=seed,
                               n_jobs=n_jobs, config=config, sample_rate_hz=ev.sample_rate_hz,
                               svm_search=svm_search, svm_neighbourhood=svm_neighbourhood)
    if "taus" in estimator.get_params():
        estimator.set_params(taus=tuple(float(t) for t in taus))
    cv_block = None
    if cv:
        cv_block = _cv_scores(clone(estimator), ev, taus, n_jobs=1, progress=on_fold)
    if on_stage is not None:
        estimator.set_progress_hook(on_stage)
    estimator.fit(list(ev.X), ev.y, groups=ev.groups)
    estimator.set_progress_hook(None)
    counts = ev.counts()
    subjects = sorted({str(s) for s in ev.groups})
    card = {
        "card_version": CARD_VERSION,
        "method": method,
        "estimator": type(estimator).__name__,
        "cttm_version": __version__,
        "seed": int(seed),
        "channels": [{"name": str(c), "unit": info.units[i] if i < len(info.units) else ""}
                     for i, c in enumerate(ev.channel_names)],
        "sample_rate_hz": float(ev.sample_rate_hz),
        "training_data": {
            "name": info.name, "source": info.source, "licence": info.licence,
            "notes": info.notes, "n_events": len(ev),
            "counts": {"give": int(counts["give"]), "keep": int(counts["keep"])},
            "n_subjects": len(subjects), "subjects": subjects,
            "longest_event_samples": int(max(x.shape[0] for x in ev.X)),
        },
        # τ with a readout of their own; None: the method serves any τ in (0, 1]
        "taus": None if getattr(estimator, "taus_", None) is None
        else [float(t) for t in estimator.taus_],
        "selected_encodings": _selected(estimator),
        "inner_search": _search(estimator),
        "inner_choice": _choices(estimator),
        "cross_validation": cv_block,
        "polychronous_groups": polychronous_groups(estimator),
    }
    path = save_model(estimator, out, extra={**(extra or {}), "card": card})
    loaded = load_model_file(path)  # verify what was written, and get its digest
    card_path = card_path_for(path)
    card_path.write_text(card_markdown(loaded.header, card, loaded.sha256), encoding="utf-8")
    return TrainedModel(model=estimator, path=path, card_path=card_path, card=card,
                        sha256=loaded.sha256)


def fitted_card(estimator: Any, *, method: str, seed: int, training_data: dict[str, Any],
                channel_names: Sequence[str], sample_rate_hz: float) -> dict[str, Any]:
    """The model card of an estimator fitted outside `train_model` (`cttm train-live`).

    `training_data` holds what `card_markdown` shows of the data: name, source, licence,
    notes, n_events (training observations: events, or windows in window mode), counts
    (give, keep), n_subjects, subjects, longest_event_samples. Channel units are not
    known here. No cross-validated score is computed.
    """
    return {
        "card_version": CARD_VERSION, "method": method,
        "estimator": type(estimator).__name__, "cttm_version": __version__,
        "seed": int(seed),
        "channels": [{"name": str(c), "unit": ""} for c in channel_names],
        "sample_rate_hz": float(sample_rate_hz), "training_data": dict(training_data),
        "taus": None if getattr(estimator, "taus_", None) is None
        else [float(t) for t in estimator.taus_],
        "selected_encodings": _selected(estimator), "inner_search": _search(estimator),
        "inner_choice": _choices(estimator), "cross_validation": None,
        "polychronous_groups": polychronous_groups(estimator),
    }


def write_card(model_path: str | Path) -> Path:
    """Write the Markdown card of a verified model file beside it (`card_path_for`)."""
    from cttm.models.persist import load_model_file

    loaded = load_model_file(model_path)
    path = card_path_for(model_path)
    path.write_text(card_markdown(loaded.header, (loaded.extra or {}).get("card"),
                                  loaded.sha256), encoding="utf-8")
    return path


def _schedule_runs(tau_for_n: Sequence[float]) -> list[tuple[int, int, float]]:
    """(first n, last n, τ) of each run of equal τ in a schedule τ(n), n from 1."""
    runs: list[tuple[int, int, float]] = []
    for n, tau in enumerate(tau_for_n, 1):
        if runs and runs[-1][2] == tau:
            runs[-1] = (runs[-1][0], n, tau)
        else:
            runs.append((n, n, tau))
    return runs


def streaming_lines(settings: dict[str, Any]) -> list[str]:
    """Markdown lines of a streaming model's settings (a model file's ``streaming``
    section): mode, trigger policy, τ schedule or window, channels and rate."""
    spec = settings.get("spec") or {}
    policy = spec.get("policy") or {}
    lines = ["## Streaming (cttm live)", "",
             f"- mode: {spec.get('mode')}" + (f" ({spec.get('method')})"
                                              if spec.get("method") else ""),
             f"- threshold: give when P(give) ≥ {_fmt(policy.get('threshold'))}",
             f"- policy: no decision before {policy.get('min_samples')} samples since onset "
             f"(event mode); hold-off {_fmt(policy.get('holdoff_s'))} s between decisions "
             "(window mode)",
             f"- sample rate: {_fmt(spec.get('sample_rate_hz'))} Hz, "
             f"{len(spec.get('channel_names') or [])} channels"]
    if policy.get("rearm_fraction") is not None and policy.get("threshold") is not None:
        lines.insert(-1, "- hysteresis: after a give, none until P(give) < "
                         f"{_fmt(policy['rearm_fraction'] * policy['threshold'])}")
    chosen = policy.get("selection") or {}
    inner = chosen.get("inner") or {}
    if inner:
        lines.insert(-1, f"- threshold chosen on held-out training subjects "
                         f"({chosen.get('inner_folds')} grouped inner folds) for at most "
                         f"{_fmt(chosen.get('max_false_per_min'))} false gives / min: there "
                         f"{_fmt(inner.get('detection_rate'))} of requests detected, median "
                         f"lead {_fmt(inner.get('median_lead_time_s'))} s, "
                         f"{_fmt(inner.get('false_per_min'))} false gives / min")
    if spec.get("mode") == "window":
        lines.append(f"- window: the last {spec.get('window_samples')} samples after every "
                     f"{spec.get('hop_samples')} sample(s), read at τ = 1")
        return lines
    lines += [f"- longest prefix predicted: {spec.get('max_samples')} samples since onset",
              f"- τ schedule (readout used for a prefix of n samples; "
              f"{spec.get('tau_rule', '')}):", "", "| n (samples since onset) | τ |",
              "|---|---|"]
    for first, last, tau in _schedule_runs(spec.get("tau_for_n") or []):
        lines.append(f"| {first}" + (f"–{last}" if last > first else "") + f" | {tau:g} |")
    return lines


def model_card(path: str | Path) -> dict[str, Any]:
    """The card of a verified model file: header facts, the stored card and the digest.

    Models saved without a card (e.g. by `save_model` directly) get the facts the header
    holds and ``card = None``.
    """
    from cttm.models.persist import load_model_file

    loaded = load_model_file(path)
    h = loaded.header
    model = loaded.model
    card = (loaded.extra or {}).get("card")
    names = getattr(model, "channel_names_in_", None)
    return {
        "file": str(path),
        "sha256": loaded.sha256,
        "format_version": h["format_version"],
        "written_by_cttm": h.get("cttm_version"),
        "method": h["method"],
        "estimator": h["estimator"],
        "params": h["params"],
        "channel_names": None if names is None else [str(n) for n in names],
        "n_channels": int(model.n_channels_in_),
        "sample_rate_hz": getattr(model, "sample_rate_hz_", None),
        "extra_sections": sorted((loaded.extra or {}).keys()),
        "polychronous_groups": polychronous_groups(model),
        "streaming": ((loaded.extra or {}).get("streaming") or {}).get("spec"),
        "card": card,
    }


def _fmt(value: Any) -> str:
    if value is None:
        return "—"
    if isinstance(value, float):
        return f"{value:.3f}" if abs(value) >= 1e-3 or value == 0 else f"{value:.3g}"
    return str(value)


def _params_lines(params: dict[str, Any]) -> list[str]:
    lines = []
    for name, value in sorted(params.items()):
        if isinstance(value, dict) and "$config" in value:
            lines.append(f"- `{name}`: {value['$config']} (below)")
        elif name == "channel_names" and isinstance(value, list):
            lines.append(f"- `{name}`: {len(value)} names (see Channels)")
        else:
            lines.append(f"- `{name}`: `{value}`")
    return lines


def card_markdown(header: dict[str, Any], card: dict[str, Any] | None, sha256: str) -> str:
    """The model card as Markdown (what `cttm train` writes and `cttm inspect` prints)."""
    lines = [f"# Model card: {header['method']} ({header['estimator']})", ""]
    lines += [f"- cttm version: {header.get('cttm_version')} (model format "
              f"{header.get('format_version')})",
              f"- file SHA-256: `{sha256}` (detects corruption and edits; not a signature)"]
    sections = sorted(k for k in (header.get("extra") or {}) if k != "card")
    if sections:
        lines.append(f"- further sections stored with the model: {', '.join(sections)}")
    streaming = (header.get("extra") or {}).get("streaming")
    stream_lines = ["", *streaming_lines(streaming)] if isinstance(streaming, dict) else []
    if card is None:
        lines += ["", "No model card was stored with this model (saved without `cttm train`)."]
        lines += stream_lines
        lines += ["", "## Configuration", "", *_params_lines(header.get("params", {}))]
        return "\n".join(lines) + "\n"
    lines += [f"- seed: {card.get('seed')}", f"- sample rate: {_fmt(card.get('sample_rate_hz'))}"
              " Hz", ""]
    td = card.get("training_data", {})
    lines += ["## Training data", "",
              f"- name: {td.get('name')}", f"- source: {td.get('source') or '—'}",
              f"- licence: {td.get('licence') or 'not known'}",
              f"- events: {td.get('n_events')} (give {td.get('counts', {}).get('give')}, "
              f"keep {td.get('counts', {}).get('keep')})",
              f"- subjects ({td.get('n_subjects')}): {', '.join(td.get('subjects', []))}",
              f"- longest event: {td.get('longest_event_samples')} samples"]
    if td.get("notes"):
        lines.append(f"- notes: {td['notes']}")
    lines += ["", "## Channels", "", "| # | channel | unit |", "|---|---|---|"]
    for i, ch in enumerate(card.get("channels", [])):
        lines.append(f"| {i} | {ch['name']} | {ch.get('unit') or '—'} |")
    sel = card.get("selected_encodings") or []
    if sel and any("tau" in s for s in sel):
        lines += ["", "## Selected encodings (one selection per τ)", "",
                  "| τ | rank | encoding | χ² |", "|---|---|---|---|"]
        rank: dict[float, int] = {}
        for s in sel:
            rank[s["tau"]] = rank.get(s["tau"], 0) + 1
            lines.append(f"| {s['tau']:g} | {rank[s['tau']]} | {s['name']} | "
                         f"{_fmt(s.get('chi2'))} |")
    elif sel:
        lines += ["", "## Selected encodings", "", "| rank | encoding | χ² |", "|---|---|---|"]
        for i, s in enumerate(sel, 1):
            lines.append(f"| {i} | {s['name']} | {_fmt(s.get('chi2'))} |")
    cv = card.get("cross_validation")
    lines += ["", "## Cross-validated scores per τ", ""]
    if cv is None:
        lines.append("Not computed: train with `--cv` to estimate them by leave-one-subject-out "
                     "over the training subjects.")
    else:
        lines += [cv["protocol"] + ".", "",
                  "| τ | F1(give) | macro-F1 | balanced accuracy | F1(give) fold mean ± sd |",
                  "|---|---|---|---|---|"]
        for r in cv["rows"]:
            lines.append(f"| {r['tau']:g} | {_fmt(r.get('f1_give'))} | {_fmt(r.get('macro_f1'))}"
                         f" | {_fmt(r.get('balanced_accuracy'))} | "
                         f"{_fmt(r.get('f1_give_fold_mean'))} ± {_fmt(r.get('f1_give_fold_sd'))} |")
    search = card.get("inner_search") or []
    if search:
        lines += ["", "## Readout chosen by the inner grid search", "",
                  "Inner-CV F1 is the score the grid point was chosen on (optimistic).", "",
                  "| τ | C | γ | inner CV | search | inner-CV F1(give) |",
                  "|---|---|---|---|---|---|"]
        for r in search:
            lines.append(f"| {r.get('tau', 1.0):g} | {_fmt(r.get('C'))} | {_fmt(r.get('gamma'))} "
                         f"| {r.get('cv')} | {_search_name(r)} | "
                         f"{_fmt(r.get('f1_give_cv'))} |")
    choice = card.get("inner_choice") or []
    if choice:
        lines += ["", "## Readout chosen per τ by inner cross-validation", "",
                  "Chosen on the training subjects only; the inner-CV score is the one it was "
                  "chosen on (optimistic): macro-F1, or F1(give) for the paper's 'svm'.", "",
                  "| τ | descriptor | m | readout | C | γ | inner-CV score |",
                  "|---|---|---|---|---|---|---|"]
        for r in choice:
            lines.append(f"| {r.get('tau', 1.0):g} | {r.get('descriptor')} | {r.get('m')} | "
                         f"{r.get('readout')} | {_fmt(r.get('C'))} | {_fmt(r.get('gamma'))} | "
                         f"{_fmt(r.get('score_cv'))} |")
    lines += stream_lines
    groups = card.get("polychronous_groups")
    if groups:
        lines += ["", "## Polychronous groups (SNN-PNG's features)", "",
                  "| network | encoding | groups | longest path | median firings | "
                  "median span (ms) |", "|---|---|---|---|---|---|"]
        for g in groups:
            lines.append(f"| {g['network']} | {g['encoding']} | {g['groups']} | "
                         f"{g['longest_path']} | {_fmt(g['median_firings'])} | "
                         f"{_fmt(g['median_span_ms'])} |")
    lines += ["", "## Configuration", "", *_params_lines(header.get("params", {}))]
    for name, value in sorted(header.get("params", {}).items()):
        if isinstance(value, dict) and "$config" in value:
            from cttm.config import to_toml
            from cttm.models.persist import decode_params

            cfg = decode_params({name: value})[name]
            lines += ["", f"`{name}` ({value['$config']}):", "", "```toml",
                      to_toml(cfg).rstrip(), "```"]
    return "\n".join(lines) + "\n"


# -- prediction on new data ----------------------------------------------------------------------
@dataclass(frozen=True)
class PredictionInput:
    """Events to predict: raw (L_k, M) matrices with their channels, rate and provenance."""

    X: tuple[np.ndarray, ...]
    channel_names: tuple[str, ...]
    sample_rate_hz: float
    table: pd.DataFrame  # subject, trial, onset_s, duration_s per event
    y: np.ndarray | None  # truth labels where the data carry give/keep, else None
    source: str


@dataclass(frozen=True)
class PredictionResult:
    """Per-event predictions (one row per event and τ) and metrics where labels are known."""

    frame: pd.DataFrame
    metrics: list[dict[str, Any]] | None


def _cut(recording: Any, onset: np.ndarray, duration: np.ndarray, labels: np.ndarray | None,
         max_samples: int | None, source: str) -> PredictionInput:
    from cttm.data.segment import Annotations, segment

    # The one cutting rule of the data layer (overlaps, bounds, zero-length events); it
    # needs a label per event, so unlabelled events carry a placeholder that is never used.
    placeholder = np.where(labels == 1, "give", "keep") if labels is not None else \
        np.full(onset.shape, "keep")
    ann = Annotations(onset_s=onset, duration_s=duration, label=placeholder, source=source)
    events, _ = segment(recording, ann, max_samples=max_samples)
    table = pd.DataFrame({"subject": events.subjects, "trial": events.trials,
                          "onset_s": events.onsets_s,
                          "duration_s": events.metadata["duration_s"].to_numpy()})
    return PredictionInput(X=tuple(events.X), channel_names=tuple(events.channel_names),
                           sample_rate_hz=float(events.sample_rate_hz), table=table,
                           y=events.y.copy() if labels is not None else None, source=source)


def read_prediction_input(
    data: str | Path,
    *,
    events: str | Path | None = None,
    sample_rate_hz: float | None = None,
    max_samples: int | None = MAX_EVENT_SAMPLES,
    streams: Sequence[str] | None = None,
    seed: int = 0,
) -> PredictionInput:
    """Events to predict from a dataset, an XDF file, or a signals table + events table.

    Parameters
    ----------
    data : str or path
        A dataset spec (`cttm.experiment.resolve_dataset`: folder, 'synthetic', ...), an
        ``.xdf`` recording, or a signals table (``.csv``/``.tsv``/``.parquet`` with a first
        column ``time`` in seconds, then one column per channel).
    events : path, optional
        Events table (``onset``, ``duration`` in seconds; ``trial_type`` give/keep optional)
        for an XDF file or a signals table. An XDF file without it uses its marker stream.
    sample_rate_hz : float, optional
        Rate of a signals table, or the grid an XDF file is resampled to (default: the
        model's rate; 20 Hz when unknown).
    max_samples : int, optional
        Longer events keep their first `max_samples` samples (as in training: 39).
    """
    from cttm.experiment import resolve_dataset

    path = Path(data)
    if path.suffix == ".xdf":
        from cttm.data.xdf import read_xdf

        rate = 20.0 if sample_rate_hz is None else float(sample_rate_hz)
        recording, annotations, _ = read_xdf(path, streams, sample_rate_hz=rate,
                                             subject=path.stem)
        if events is not None:
            onset, duration, labels = read_events_table(Path(events))
        elif annotations is not None and len(annotations):
            onset, duration = annotations.onset_s, annotations.duration_s
            labels = (annotations.label == "give").astype(np.int64)
        else:
            raise DataError(f"{path}: no marker stream with events; pass an events table "
                            "(--events) with onset and duration columns.")
        return _cut(recording, onset, duration, labels, max_samples, str(path))
    if path.suffix in TABLE_SUFFIXES and path.is_file():
        from cttm.data.segment import Recording
        from cttm.data.tables import read_signals

        if events is None:
            raise ConfigError(f"{path}: a signals table needs an events table (--events) with "
                            "onset and duration columns in seconds.")
        if sample_rate_hz is None:
            raise ConfigError(f"{path}: give the table's sample rate (--sample-rate-hz); the "
                            "model does not record one.")
        channels = signals_columns(path)
        signals, start = read_signals(path, channels, float(sample_rate_hz))
        recording = Recording(signals=signals, channel_names=tuple(channels),
                              sample_rate_hz=float(sample_rate_hz), subject=path.stem,
                              trial=1, start_time_s=start)
        onset, duration, labels = read_events_table(Path(events))
        return _cut(recording, onset, duration, labels, max_samples, str(path))
    if events is not None:
        raise ConfigError("--events is for an XDF file or a signals table; a dataset carries "
                          "its own events.")
    info = resolve_dataset(str(data), seed=seed)
    ev = info.events
    table = pd.DataFrame({"subject": ev.subjects, "trial": ev.trials, "onset_s": ev.onsets_s,
                          "duration_s": [x.shape[0] / ev.sample_rate_hz for x in ev.X]})
    return PredictionInput(X=tuple(ev.X), channel_names=tuple(ev.channel_names),
                           sample_rate_hz=float(ev.sample_rate_hz), table=table,
                           y=np.asarray(ev.y, dtype=np.int64), source=info.name)


def predict_data(
    model: Any,
    data: str | Path | PredictionInput,
    *,
    taus: Sequence[float] = (1.0,),
    events: str | Path | None = None,
    sample_rate_hz: float | None = None,
    max_samples: int | None = MAX_EVENT_SAMPLES,
    seed: int = 0,
) -> PredictionResult:
    """Predict give/keep for every event's τ-prefix with a fitted or saved model.

    Parameters
    ----------
    model : estimator or path
        A fitted estimator, or a model file (verified by `cttm.models.persist`).
    data : str, path or PredictionInput
        As `read_prediction_input`.
    taus : sequence of float
        Observed fractions; each must have a readout in the model.

    Returns
    -------
    PredictionResult
        ``frame``: subject, trial, onset_s, duration_s, tau, p_give, predicted (the
        model's own label) and, where the data carry labels, label. ``metrics``: per τ
        F1(give), macro-F1, balanced accuracy where labels are known, else None.
    """
    from cttm.evaluation.metrics import classification_metrics
    from cttm.models._contract import finite_probabilities
    from cttm.models.persist import load_model

    source = None
    if isinstance(model, str | Path):
        source = model
        model = load_model(model)
    for t in taus:
        if not (isinstance(t, int | float) and math.isfinite(t)):
            raise ConfigError(f"--tau must be a number in (0, 1]. Got {t!r}.")
    rate = sample_rate_hz if sample_rate_hz is not None else getattr(model, "sample_rate_hz_",
                                                                     None)
    inp = data if isinstance(data, PredictionInput) else read_prediction_input(
        data, events=events, sample_rate_hz=rate, max_samples=max_samples, seed=seed)
    order = model.column_order(inp.channel_names, inp.sample_rate_hz)
    X = [x[:, order] for x in inp.X]
    try:
        labels, proba = model.predict_with_proba_taus(X, list(taus))
        # Checked here too: a method may override the contract's method.
        proba = finite_probabilities(proba, model, taus)
    except ModelOutputError as exc:
        if source is None:
            raise
        raise ModelFileError(f"{source}: {exc}") from None
    parts = []
    for t, tau in enumerate(taus):
        part = inp.table.copy()
        if inp.y is not None:
            part["label"] = inp.y
        part["tau"] = float(tau)
        part["p_give"] = proba[t, :, 1]
        part["predicted"] = labels[t]
        parts.append(part)
    metrics = None
    if inp.y is not None:
        metrics = [{"tau": float(tau), **classification_metrics(inp.y, labels[t])}
                   for t, tau in enumerate(taus)]
    return PredictionResult(frame=pd.concat(parts, ignore_index=True), metrics=metrics)


# -- figures of a saved model --------------------------------------------------------------------
def group_figure(model_path: str | Path, dataset: str, out: str | Path, *, feature: int = 0,
                 give_event: int | None = None, keep_event: int | None = None,
                 n_groups: int = 4, tau: float = 1.0, seed: int = 0) -> str:
    """Draw an SNN-PNG model's groups of one network and those two events activate.

    Loads the model, resolves the dataset, puts its channels in the model's order, and
    draws `cttm.plots.plot_polychronous_groups` for network `feature` with the first give
    and keep events (or the ones named) observed at τ. Returns a one-line summary.
    """
    from cttm._prefix import truncate_events
    from cttm.experiment import resolve_dataset
    from cttm.models.persist import load_model
    from cttm.plots import plot_polychronous_groups

    model = load_model(model_path)
    groups = getattr(model, "groups_", None)
    if groups is None:
        raise ConfigError(f"{model_path} holds a {type(model).__name__}, which has no "
                          "polychronous groups; groups needs an snn-png model.")
    if not 0 <= feature < len(groups):
        raise ConfigError(f"--feature must be in [0, {len(groups)}). Got {feature}.")
    ev = resolve_dataset(dataset, seed=seed).events
    chosen = {}
    for label, value, name in ((1, give_event, "--give-event"), (0, keep_event,
                                                                 "--keep-event")):
        if value is None:
            members = np.flatnonzero(ev.y == label)
            if not members.size:
                raise ConfigError(f"The dataset has no {'give' if label else 'keep'} event.")
            value = int(members[0])
        if not 0 <= value < len(ev):
            raise ConfigError(f"{name} must be in [0, {len(ev)}). Got {value}.")
        if ev.y[value] != label:
            raise ConfigError(f"{name} {value} is a {'give' if ev.y[value] else 'keep'} event.")
        chosen[label] = value
    order = model.column_order(ev.channel_names, ev.sample_rate_hz)
    responses = []
    for label in (1, 0):
        k = chosen[label]
        x = truncate_events([ev.X[k][:, order]], tau)
        levels = model.quantizer_.transform(model.feature_extractor_.transform(x))
        batch = model.bank_.responses([[levels[0]]], feature)
        acts = model.describe(batch, feature)
        responses.append((f"{'give' if label else 'keep'} event {k}",
                          batch.spikes_of(0), int(batch.durations_ms[0]), acts.activations(0)))
    name = model.feature_extractor_.selected_names_[feature]
    plot_polychronous_groups(groups[feature], n_groups=n_groups, responses=responses,
                             title=f"SNN-PNG network of {name}: {len(groups[feature])} "
                                   f"groups, τ = {tau:g}", out=out)
    return (f"network {feature} ({name}): {len(groups[feature])} groups; give event "
            f"{chosen[1]} activates {len(responses[0][3])}, keep event {chosen[0]} "
            f"{len(responses[1][3])}")
