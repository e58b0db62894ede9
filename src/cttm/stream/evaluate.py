"""`evaluate_online`: leave-one-subject-out streaming evaluation on continuous recordings.

Each fold builds the streaming model on the other subjects' recordings only (event mode:
their segmented events; window mode: windows cut from their recordings), chooses the
trigger threshold for an operating goal on those subjects' own out-of-sample runs
(`select_policy`; or takes a given one), runs the model over the held-out subject's whole
recordings (`cttm.stream.online.probability_trace`) and scores the policy's decisions
(docs/methods.md §10):

- detection rate: requests (give events) with at least one give decision inside them;
- lead time: request end − the first give decision inside it (detected requests only;
  median and mean, seconds);
- false decisions per minute: give decisions outside every request, per minute of
  recording time outside requests;
- start-up: a recording's first sample → the first sample the policy could decide on;
  and the time to its first give.

Each has a subject-bootstrap interval at the chosen thresholds; the same measures over a
threshold sweep of the held-out runs make the operating curve. Results go into
``results.json`` (section ``online``, this run's only; added to an existing file of
``cttm evaluate``), ``online_summary.tsv``, ``online_sweep.tsv``, ``online_requests.tsv``
(each request at the chosen threshold) and the plot ``online_tradeoff.png``, with the
floors of `cttm.stream.trigger.floor_points`.

With a fold folder (``fold_dir``), each outer fold's result (its chosen policy and the
held-out recordings' P(give) traces) is written there as soon as the fold ends, one
``.npz`` file per fold (no pickle), keyed by a fingerprint of everything the fold's
result depends on (the recordings and annotations, the method's parameters, mode, policy,
goal, threshold grid, window settings, cttm's version); ``resume=True`` reuses the files
whose fingerprint matches instead of refitting, so a run of hours that is stopped goes on
where it was. A resumed run's results equal those of a run made at once.
"""

from __future__ import annotations

import dataclasses
import json
import math
import os
import time
import zipfile
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import numpy as np
from joblib import Parallel, delayed

from cttm._parallel import resolve_n_jobs, single_thread_blas
from cttm._version import __version__
from cttm.config import MAX_EVENT_SAMPLES
from cttm.data.segment import Annotations, Recording, segment_many
from cttm.data.specs import load_recordings
from cttm.exceptions import ConfigError, DataError
from cttm.models._modelfile import digest
from cttm.stream.online import Trace, event_windows, probability_trace
from cttm.stream.predictor import StreamingSpec, TriggerPolicy
from cttm.stream.training import fit_event_model, fit_window_model
from cttm.stream.trigger import (
    INNER_FOLDS,
    THRESHOLD_GRID,
    OperatingGoal,
    Run,
    bootstrap_online,
    choose_threshold,
    inner_runs,
    pooled_summary,
    score_runs,
    sweep_runs,
)

__all__ = ["DEFAULT_THRESHOLDS", "FoldStore", "estimator_fingerprint", "evaluate_online",
           "fold_fitter", "load_recordings",
           "select_policy", "write_online"]

DEFAULT_THRESHOLDS = THRESHOLD_GRID


def fold_fitter(make_estimator: Callable[[], Any], *, mode: str, method: str,
                policy: TriggerPolicy, window_samples: int = 20, hop_samples: int = 1,
                train_hop_samples: int = 5, max_samples: int = MAX_EVENT_SAMPLES) -> Callable[
                    [list[Recording], list[Annotations]], tuple[Any, StreamingSpec]]:
    """A function building a streaming model of `mode` on given training recordings."""
    def fit(recs: list[Recording], anns: list[Annotations]) -> tuple[Any, StreamingSpec]:
        est = make_estimator()
        if mode == "event":
            events, _ = segment_many(list(zip(recs, anns, strict=True)),
                                     max_samples=max_samples)
            return fit_event_model(
                est, list(events.X), events.y, events.groups,
                channel_names=events.channel_names, sample_rate_hz=events.sample_rate_hz,
                policy=policy, max_samples=max_samples, method=method)
        model, spec, _ = fit_window_model(
            est, recs, anns, window_samples=window_samples, hop_samples=hop_samples,
            train_hop_samples=train_hop_samples, policy=policy, method=method)
        return model, spec

    return fit


def select_policy(recordings: Sequence[Recording], annotations: Sequence[Annotations],
                  fit: Callable[[list[Recording], list[Annotations]],
                                tuple[Any, StreamingSpec]],
                  policy: TriggerPolicy, goal: OperatingGoal, *,
                  thresholds: Sequence[float] = THRESHOLD_GRID,
                  n_folds: int = INNER_FOLDS) -> tuple[TriggerPolicy, list[dict[str, Any]]]:
    """`policy` with the threshold `goal` picks on out-of-sample runs of `recordings`
    (grouped inner folds of their subjects, `cttm.stream.trigger.inner_runs`); returns it
    and the inner sweep. Only `recordings` are used: pass the training subjects'."""
    runs = inner_runs(list(recordings), list(annotations), fit, probability_trace,
                      n_folds=n_folds)
    rows = sweep_runs(runs, policy, thresholds)
    row = choose_threshold(rows, goal)
    selection = {
        "max_false_per_min": goal.max_false_per_min,
        "rule": "most requests detected with at most max_false_per_min false gives per "
                "minute on the training subjects' out-of-sample runs (grouped inner "
                "folds); ties: longer median lead, lower threshold; none meeting it: the "
                "fewest false gives",
        "inner_folds": min(int(n_folds), len({str(r.subject) for r in recordings})),
        "inner_subjects": sorted({str(r.subject) for r in recordings}),
        "met": bool(row["false_per_min"] <= goal.max_false_per_min),
        "inner": {k: row[k] for k in ("threshold", "detection_rate", "median_lead_time_s",
                                       "false_per_min", "n_requests")},
    }
    chosen = dataclasses.replace(policy, threshold=float(row["threshold"]),
                                 selection=selection)
    return chosen, rows


def evaluate_online(
    recordings: Sequence[Recording],
    annotations: Sequence[Annotations],
    make_estimator: Callable[[], Any],
    *,
    mode: str = "event",
    method: str = "",
    policy: TriggerPolicy | None = None,
    goal: OperatingGoal | None = None,
    thresholds: Sequence[float] = DEFAULT_THRESHOLDS,
    window_samples: int = 20,
    hop_samples: int = 1,
    train_hop_samples: int = 5,
    max_samples: int = MAX_EVENT_SAMPLES,
    n_boot: int = 2000,
    seed: int = 0,
    n_jobs: int = 1,
    progress: Callable[[int, int], None] | None = None,
    fold_dir: str | Path | None = None,
    resume: bool = False,
) -> dict[str, Any]:
    """Leave-one-subject-out online evaluation of one method (module docstring).

    Parameters
    ----------
    make_estimator : callable
        Returns a fresh, unfitted estimator (one per fit).
    mode : {"event", "window"}
    policy : TriggerPolicy
        The policy; the sweep varies its threshold.
    goal : OperatingGoal, optional
        Choose each fold's threshold for this goal on the fold's training subjects only
        (`select_policy`); None: use `policy`'s threshold in every fold.
    n_boot, seed
        Subject bootstrap of the intervals (`cttm.stream.trigger.bootstrap_online`).
    n_jobs : int
        Outer folds in parallel (worker processes; −1: every core). The results do not
        depend on it.
    fold_dir : path, optional
        Write each outer fold's result there when it ends (module docstring).
    resume : bool
        Reuse the fold files of `fold_dir` made with the same data and settings; a fold
        file of the same fold made otherwise is an error (nothing is overwritten).

    Returns
    -------
    dict
        The ``online`` block of this method and mode: ``at_default`` (each fold's chosen,
        or the given, threshold) with ``ci``, ``folds``, ``sweep`` (held-out runs at each
        threshold of the grid, the operating curve), plus ``requests`` (one row per
        request at ``at_default``) and ``scores`` (per recording) for the writer.
    """
    policy = policy or TriggerPolicy()
    if mode not in ("event", "window"):
        raise ConfigError(f"The 'mode' parameter must be 'event' or 'window'. Got {mode!r}.")
    sweep_t = sorted({round(float(t), 6) for t in thresholds} | {policy.threshold})
    subjects = sorted({r.subject for r in recordings})
    if len(subjects) < (3 if goal is not None else 2):
        raise DataError("Leave-one-subject-out needs recordings of at least 2 subjects (3 "
                        "when the threshold is chosen on held-out training subjects).")
    fit = fold_fitter(make_estimator, mode=mode, method=method, policy=policy,
                      window_samples=window_samples, hop_samples=hop_samples,
                      train_hop_samples=train_hop_samples, max_samples=max_samples)
    t0 = time.perf_counter()
    store = None
    if fold_dir is not None:
        store = FoldStore(Path(fold_dir), recordings, annotations, {
            "method": method, "mode": mode, "estimator": estimator_fingerprint(
                make_estimator()), "policy": policy.to_dict(),
            "goal": None if goal is None else dataclasses.asdict(goal),
            "thresholds": [float(t) for t in thresholds], "window_samples": window_samples,
            "hop_samples": hop_samples, "train_hop_samples": train_hop_samples,
            "max_samples": max_samples})
    done = {h: store.load(str(h)) for h in subjects} if store is not None and resume else {}
    done = {h: fold for h, fold in done.items() if fold is not None}
    todo = [h for h in subjects if h not in done]
    n_jobs = max(1, min(resolve_n_jobs(n_jobs), len(todo)))
    jobs = [delayed(_online_fold)(recordings, annotations, held_out, fit, policy, goal,
                                  thresholds, store) for held_out in todo]
    runs: list[Run] = []
    fold_policy: dict[str, TriggerPolicy] = {}
    folds = []
    specs = []
    # Folds in parallel (joblib, processes); results come back in fold order, so the runs,
    # folds and everything after are the same for every n_jobs, and for a resumed run.
    with single_thread_blas():
        computed = Parallel(n_jobs=n_jobs, return_as="generator")(jobs)
        out = (done[h] if h in done else next(computed) for h in subjects)
        fold_seconds = 0.0
        for f, (held_out, spec, rule, fold_runs, seconds) in enumerate(out):
            fold_seconds += seconds
            specs.append(spec)
            fold_policy[held_out] = rule
            folds.append({"held_out": held_out, "threshold": rule.threshold,
                          "selection": None if rule.selection is None
                          else dict(rule.selection)})
            runs += fold_runs
            if progress is not None:
                progress(f + 1, len(subjects))
    sweep = sweep_runs(runs, policy, sweep_t)
    scores = []
    for run in runs:
        scores += score_runs([run], fold_policy[str(run.recording.subject)])
    at_default = {"threshold": policy.threshold if goal is None else None,
                  "thresholds_per_fold": [f["threshold"] for f in folds],
                  **pooled_summary(scores),
                  "ci": bootstrap_online(scores, n_boot=n_boot, seed=seed)}
    requests = []
    for run, score in zip(runs, scores, strict=True):
        rec, ann = run.recording, run.annotations
        give = [ev for ev in event_windows(rec, ann) if ev.label == "give"]
        for ev, lead in zip(give, score["lead_times_s"], strict=True):
            requests.append({"subject": rec.subject, "trial": str(rec.trial),
                             "onset_s": ev.onset_s, "end_s": ev.end_s,
                             "threshold": fold_policy[str(rec.subject)].threshold,
                             "detected": not math.isnan(lead), "lead_time_s": lead})
    minutes = sum(r.recording.n_samples / r.recording.sample_rate_hz for r in runs) / 60.0
    return {
        "method": method, "mode": mode,
        "policy": dataclasses.replace(policy, selection=None).to_dict(),
        "threshold_choice": "fixed" if goal is None else "nested",
        "goal": None if goal is None else dataclasses.asdict(goal),
        "window_samples": window_samples if mode == "window" else None,
        "hop_samples": hop_samples if mode == "window" else None,
        "tau_for_n_fold1": list(specs[0].tau_for_n) if specs[0].tau_for_n else None,
        "protocol": "leave-one-subject-out on continuous recordings"
                    + ("; each fold's threshold chosen on its training subjects' "
                       "out-of-sample runs (grouped inner folds)" if goal is not None else ""),
        "n_folds": len(subjects), "n_recordings": len(runs), "minutes": minutes,
        "at_default": at_default, "folds": folds, "sweep": sweep, "requests": requests,
        "scores": scores, "seconds": time.perf_counter() - t0,
        "fold_seconds": fold_seconds, "folds_reused": len(done),
    }


def _online_fold(recordings: Sequence[Recording], annotations: Sequence[Annotations],
                 held_out: Any, fit: Callable[[list[Recording], list[Annotations]],
                                              tuple[Any, StreamingSpec]],
                 policy: TriggerPolicy, goal: OperatingGoal | None,
                 thresholds: Sequence[float], store: FoldStore | None = None
                 ) -> tuple[str, StreamingSpec, TriggerPolicy, list[Run], float]:
    """One outer fold: fit on the other subjects, choose the threshold on them (when a goal
    is given), run the model over the held-out subject's recordings; kept in `store`.
    Returns the held-out subject, spec, policy, runs and the fold's seconds."""
    train, test = _split(recordings, annotations, held_out)
    t0 = time.perf_counter()
    model, spec = fit([r for r, _ in train], [a for _, a in train])
    rule = policy
    if goal is not None:
        rule, _ = select_policy([r for r, _ in train], [a for _, a in train], fit,
                                policy, goal, thresholds=thresholds)
    runs = [Run(probability_trace(model, spec, rec, ann), spec, rec, ann) for rec, ann in test]
    seconds = time.perf_counter() - t0
    if store is not None:
        store.save(str(held_out), spec, rule, runs, seconds=seconds)
    return str(held_out), spec, rule, runs, seconds


def _split(recordings: Sequence[Recording], annotations: Sequence[Annotations], held_out: Any
           ) -> tuple[list[tuple[Recording, Annotations]], list[tuple[Recording, Annotations]]]:
    """The (recording, annotations) pairs of the other subjects and of `held_out`."""
    pairs = list(zip(recordings, annotations, strict=True))
    return ([p for p in pairs if str(p[0].subject) != str(held_out)],
            [p for p in pairs if str(p[0].subject) == str(held_out)])


def estimator_fingerprint(estimator: Any) -> dict[str, str]:
    """The estimator's class and parameters as text, without those that change only its
    speed (``n_jobs``): what a fold's result depends on."""
    params = estimator.get_params(deep=False)
    return {"class": f"{type(estimator).__module__}.{type(estimator).__qualname__}",
            **{k: repr(v) for k, v in sorted(params.items()) if k != "n_jobs"}}


def _data_digest(recordings: Sequence[Recording], annotations: Sequence[Annotations]) -> str:
    """One SHA-256 over the recordings and their annotations (`digest` of model files:
    every field and array framed by its length, so no two data sets share a digest)."""
    meta, arrays = [], {}
    for i, (rec, ann) in enumerate(zip(recordings, annotations, strict=True)):
        meta.append([str(rec.subject), str(rec.trial), [str(c) for c in rec.channel_names],
                     float(rec.sample_rate_hz), float(rec.start_time_s)])
        arrays[f"{i}/signals"] = np.asarray(rec.signals, dtype=np.float64)
        arrays[f"{i}/onset_s"] = np.asarray(ann.onset_s, dtype=np.float64)
        arrays[f"{i}/duration_s"] = np.asarray(ann.duration_s, dtype=np.float64)
        arrays[f"{i}/label"] = np.array([str(v) for v in ann.label], dtype=np.str_)
    return digest({"recordings": meta}, arrays)


class FoldStore:
    """Outer folds' results on disk, one ``.npz`` per fold (module docstring).

    A file holds the fold's fingerprint, its streaming spec and chosen policy (JSON text)
    and, per held-out recording (in the order of the recordings given), the P(give) trace
    and the samples-since-onset column. Files are written to a temporary name and renamed,
    so a run stopped mid-write leaves no partial file.
    """

    def __init__(self, folder: Path, recordings: Sequence[Recording],
                 annotations: Sequence[Annotations], settings: dict[str, Any]) -> None:
        self.folder = Path(folder)
        self.recordings = list(recordings)
        self.annotations = list(annotations)
        self.settings = settings
        self.data = _data_digest(recordings, annotations)

    def key(self, held_out: str) -> str:
        header = {"cttm": __version__, "data": self.data, "held_out": held_out,
                  **self.settings}
        return digest(json.loads(json.dumps(header, default=str)), {})

    def path(self, held_out: str) -> Path:
        name = f"{self.settings['method']}-{self.settings['mode']}-{held_out}"
        safe = "".join(c if c.isalnum() or c in "-_." else "_" for c in name)
        return self.folder / f"{safe}.npz"

    def save(self, held_out: str, spec: StreamingSpec, rule: TriggerPolicy,
             runs: Sequence[Run], *, seconds: float) -> Path:
        self.folder.mkdir(parents=True, exist_ok=True)
        header = {"key": self.key(held_out), "held_out": held_out, "spec": spec.to_dict(),
                  "policy": rule.to_dict(), "n_runs": len(runs), "seconds": float(seconds)}
        arrays: dict[str, np.ndarray] = {"header": np.array(json.dumps(_json_safe(header)))}
        for i, run in enumerate(runs):
            arrays[f"p_give_{i}"] = np.asarray(run.trace.p_give, dtype=np.float64)
            arrays[f"n_samples_{i}"] = np.asarray(run.trace.n_samples, dtype=np.int64)
        path = self.path(held_out)
        tmp = path.with_name(path.name + ".part")
        with open(tmp, "wb") as fh:
            np.savez(fh, **arrays)
        os.replace(tmp, path)
        return path

    def load(self, held_out: str) -> tuple[str, StreamingSpec, TriggerPolicy,
                                           list[Run], float] | None:
        """The fold's stored result, or None when it has no file; a file of this fold made
        with other data or settings, or damaged, is an error naming it."""
        path = self.path(held_out)
        if not path.is_file():
            return None
        try:
            with np.load(path, allow_pickle=False) as z:
                header = json.loads(str(z["header"]))
                arrays = {k: z[k] for k in z.files if k != "header"}
        except (OSError, ValueError, KeyError, EOFError, zipfile.BadZipFile) as exc:
            raise DataError(f"{path} is not a readable fold file ({exc}); remove it to "
                            "run that fold again.") from None
        if header.get("key") != self.key(held_out):
            raise DataError(f"{path} was made with other data or settings (or another cttm "
                            "version) than this run; remove it, or choose another --out.")
        _, test = _split(self.recordings, self.annotations, held_out)
        spec = StreamingSpec.from_dict(header["spec"])
        rule = TriggerPolicy.from_dict(header["policy"])
        runs = []
        for i, (rec, ann) in enumerate(test):
            p = arrays.get(f"p_give_{i}")
            n = arrays.get(f"n_samples_{i}")
            if (header.get("n_runs") != len(test) or p is None or n is None
                    or p.shape != (rec.n_samples,) or n.shape != (rec.n_samples,)):
                raise DataError(f"{path} does not hold the traces of subject {held_out}'s "
                                f"{len(test)} recordings; remove it to run that fold again.")
            runs.append(Run(Trace(rec.times_s, p, n), spec, rec, ann))
        seconds = header.get("seconds")
        if not isinstance(seconds, int | float):
            raise DataError(f"{path} lacks the fold's seconds; remove it to run that fold "
                            "again.")
        return held_out, spec, rule, runs, float(seconds)


def _json_safe(value: Any) -> Any:
    if isinstance(value, float) and not math.isfinite(value):
        return None
    if isinstance(value, dict):
        return {k: _json_safe(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_json_safe(v) for v in value]
    if isinstance(value, np.generic):
        return _json_safe(value.item())
    return value


def write_online(results: dict[str, dict[str, dict[str, Any]]], out: str | Path, *,
                 dataset: str, seed: int,
                 floors: Sequence[dict[str, Any]] | None = None) -> dict[str, Path]:
    """Write results.json (``online`` section), the summary, sweep and request tables and
    the operating-curve plot.

    `results` maps method → mode → the block of `evaluate_online`; `floors` are the rows
    of `cttm.stream.trigger.floor_points` on the same held-out recordings. An existing
    results.json keeps its other sections; its ``online`` section is replaced by this
    run's, never merged with an earlier run's methods.
    """
    import pandas as pd

    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    path = out / "results.json"
    data: dict[str, Any] = {}
    if path.is_file():
        try:
            data = json.loads(path.read_text(encoding="utf-8"))
        except json.JSONDecodeError:
            raise DataError(f"{path} exists but is not valid JSON; pass another --out.") \
                from None
    methods = {name: {mode: {k: v for k, v in block.items() if k not in ("requests",
                                                                          "scores")}
                      for mode, block in modes.items()}
               for name, modes in results.items()}
    data["online"] = {"dataset": dataset, "seed": seed, "methods": methods,
                      "floors": list(floors or [])}
    path.write_text(json.dumps(_json_safe(data), indent=2, allow_nan=False), encoding="utf-8")
    rows = []
    for name, modes in methods.items():
        for mode, block in modes.items():
            d, ci = block["at_default"], block["at_default"]["ci"]
            rows.append({
                "method": name, "mode": mode, "threshold": block["threshold_choice"],
                "thresholds_per_fold": ",".join(f"{t:g}" for t in d["thresholds_per_fold"]),
                "requests": d["n_requests"], "detection_rate": d["detection_rate"],
                "detection_ci": _ci_text(ci["detection_rate"]),
                "median_lead_s": d["median_lead_time_s"],
                "median_lead_ci": _ci_text(ci["median_lead_time_s"]),
                "false_per_min": d["false_per_min"],
                "false_per_min_ci": _ci_text(ci["false_per_min"]),
                "median_startup_s": d["median_startup_s"],
                "median_first_give_s": d["median_first_give_s"],
                "seconds": block["seconds"], "fold_seconds": block["fold_seconds"],
                "folds_reused": block["folds_reused"]})
    pd.DataFrame(rows).to_csv(out / "online_summary.tsv", sep="\t", index=False)
    sweep_rows = [{"method": n, "mode": m, **row} for n, modes in methods.items()
                  for m, b in modes.items() for row in b["sweep"]]
    pd.DataFrame(sweep_rows).to_csv(out / "online_sweep.tsv", sep="\t", index=False)
    request_rows = [{"method": n, "mode": m, **row} for n, modes in results.items()
                    for m, b in modes.items() for row in b["requests"]]
    pd.DataFrame(request_rows).to_csv(out / "online_requests.tsv", sep="\t", index=False)
    plot = plot_tradeoff(methods, out / "online_tradeoff.png", title=dataset,
                         floors=floors or [])
    return {"results": path, "summary": out / "online_summary.tsv",
            "sweep": out / "online_sweep.tsv", "requests": out / "online_requests.tsv",
            "plot": plot}


def _ci_text(ci: Sequence[float]) -> str:
    lo, hi = ci
    return "" if not (math.isfinite(lo) and math.isfinite(hi)) else f"[{lo:.3g}, {hi:.3g}]"


def plot_tradeoff(methods: dict[str, dict[str, dict[str, Any]]], out: Path, *,
                  title: str = "", floors: Sequence[dict[str, Any]] = ()) -> Path:
    """The operating curve: detection rate (left) and median lead time (right axis)
    against false give decisions per minute, one curve per method and mode over the
    threshold sweep of the held-out runs, the nested choice (★, with its bootstrap
    interval), and the floors that need no model (grey)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    n_modes = max(1, len({m for modes in methods.values() for m in modes}))
    mode_names = sorted({m for modes in methods.values() for m in modes},
                        key=lambda m: (m != "window", m))
    fig, axes = plt.subplots(1, n_modes, figsize=(6.5 * n_modes, 4.6), squeeze=False,
                             constrained_layout=True)
    for ax, mode in zip(axes[0], mode_names, strict=True):
        lead_ax = ax.twinx()
        for k, (name, modes) in enumerate(methods.items()):
            if mode not in modes:
                continue
            block = modes[mode]
            colour = f"C{k}"
            rows = [r for r in block["sweep"] if math.isfinite(r["false_per_min"])]
            fp = [r["false_per_min"] for r in rows]
            ax.plot(fp, [r["detection_rate"] for r in rows], marker="o", ms=3,
                    color=colour, label=f"{name}: detection")
            lead_ax.plot(fp, [r["median_lead_time_s"] for r in rows], ls="--", lw=1,
                         color=colour, alpha=0.7, label=f"{name}: median lead")
            d = block["at_default"]
            ci = d["ci"]
            x, y = d["false_per_min"], d["detection_rate"]
            if math.isfinite(x) and math.isfinite(y):
                xerr = _err(x, ci["false_per_min"])
                yerr = _err(y, ci["detection_rate"])
                ax.errorbar([x], [y], xerr=xerr, yerr=yerr, marker="*", ms=13,
                            color=colour, mec="black", capsize=2, lw=1, zorder=5)
        fl = [r for r in floors if math.isfinite(r["false_per_min"])]
        periodic = [r for r in fl if "period_s" in r]
        if periodic:
            ax.plot([r["false_per_min"] for r in periodic],
                    [r["detection_rate"] for r in periodic], color="0.55", ls=":",
                    marker="s", ms=3, label="floor: fire every k s")
            for r in periodic:
                ax.annotate(f"{r['period_s']:g}s", (r["false_per_min"], r["detection_rate"]),
                            fontsize=7, color="0.4")
            lead_ax.plot([r["false_per_min"] for r in periodic],
                         [r["median_lead_time_s"] for r in periodic], color="0.55", ls="-.",
                         lw=1, label="floor every k s: median lead")
        for r in fl:
            if r["floor"] == "onsets":
                ax.plot([r["false_per_min"]], [r["detection_rate"]], marker="D",
                        color="0.3", ls="none", label="floor: fire at every action onset")
            if r["floor"] == "never":
                ax.plot([r["false_per_min"]], [r["detection_rate"]], marker="X",
                        color="0.3", ls="none", label="floor: never fire")
        ax.set_xscale("symlog", linthresh=1.0)
        goals = {b["goal"]["max_false_per_min"] for modes in methods.values()
                 for md, b in modes.items() if md == mode and b.get("goal")}
        for bound in goals:  # the operating goal the thresholds were chosen for
            ax.axvline(bound, color="0.75", lw=0.8, zorder=0)
        ax.set_ylim(-0.02, 1.02)
        ax.set_xlabel("false give decisions per minute outside requests")
        ax.set_ylabel("detection rate (requests with a give decision)")
        lead_ax.set_ylabel("median lead time (s): request end − first give")
        lead_ax.set_ylim(bottom=0)
        ax.set_title(f"{'continuous (window)' if mode == 'window' else mode} mode",
                     fontsize=10)
        h1, l1 = ax.get_legend_handles_labels()
        h2, l2 = lead_ax.get_legend_handles_labels()
        ax.legend(h1 + h2, l1 + l2, fontsize=7, loc="lower right")
    fig.suptitle(f"Operating curves on held-out subjects — {title}\n(★ threshold chosen "
                 "on the training subjects, 95 % subject-bootstrap bars)", fontsize=10)
    fig.savefig(out, dpi=120)
    plt.close(fig)
    return out


def _err(value: float, ci: Sequence[float]) -> list[list[float]] | None:
    lo, hi = ci
    if not (math.isfinite(lo) and math.isfinite(hi)):
        return None
    return [[max(0.0, value - lo)], [max(0.0, hi - value)]]
