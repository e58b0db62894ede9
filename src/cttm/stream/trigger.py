"""Choosing a streaming model's trigger without its test subjects, and what it is worth.

Continuous use (window mode, no onsets) and event mode both turn P(give) into give
decisions through a `TriggerPolicy`. Its threshold is chosen here for a stated operating
goal — at most ``max_false_per_min`` give decisions per minute outside requests — on
out-of-sample traces of the *training* subjects only: the training subjects are split into
grouped inner folds (`INNER_FOLDS`, as the offline nested early decisions), a model is
fitted on each inner training part and run over the recordings of the inner held-out
subjects, and the threshold grid is scored on those pooled traces
(`choose_threshold`). The held-out subject of an outer fold never enters (docs/methods.md
§10).

Also here: the trivial floors of the operating curve (`floor_points`: fire at every
action onset, fire every k seconds, never fire) and the per-subject bootstrap of the
online metrics (`bootstrap_online`).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from cttm.data.segment import Annotations, Recording
from cttm.exceptions import ConfigError, DataError
from cttm.stream.online import (
    Trace,
    decisions_from_trace,
    event_windows,
    score_decisions,
)
from cttm.stream.predictor import Decision, StreamingSpec, TriggerPolicy

__all__ = [
    "CONTINUOUS_HOLDOFF_S",
    "CONTINUOUS_REARM_FRACTION",
    "INNER_FOLDS",
    "THRESHOLD_GRID",
    "OperatingGoal",
    "Run",
    "bootstrap_online",
    "choose_threshold",
    "continuous_policy",
    "floor_points",
    "inner_runs",
    "mode_policy",
    "pooled_summary",
    "score_runs",
    "sweep_runs",
]

# The thresholds the choice is made among: a coarse grid, finer near 1 where a
# well-separated P(give) puts its useful operating points.
THRESHOLD_GRID = tuple(sorted({round(0.05 * k, 2) for k in range(1, 20)}
                              | {0.96, 0.97, 0.98, 0.99, 0.995, 0.999}))
INNER_FOLDS = 3  # grouped inner folds of the training subjects, as the offline nested choice
# Continuous mode's policy (docs/methods.md §10): a refractory period that a request and
# the hand-over it starts fill, and re-arming only after P(give) has halved.
CONTINUOUS_HOLDOFF_S = 3.0
CONTINUOUS_REARM_FRACTION = 0.5


@dataclass(frozen=True, kw_only=True)
class OperatingGoal:
    """What the threshold is chosen for: the most requests detected with at most
    `max_false_per_min` give decisions per minute outside requests (ties: the longer
    median lead time, then the lower threshold). When no threshold of the grid meets the
    bound, the one with the fewest false decisions (ties: the higher detection rate)."""

    max_false_per_min: float = 1.0

    def __post_init__(self) -> None:
        v = self.max_false_per_min
        if not (isinstance(v, int | float) and math.isfinite(v) and v >= 0):
            raise ConfigError(f"The 'max_false_per_min' parameter must be a number >= 0. Got "
                              f"{v!r}.")


@dataclass(frozen=True, eq=False)
class Run:
    """One recording's P(give) trace with the spec that made it and its annotations."""

    trace: Trace
    spec: StreamingSpec
    recording: Recording
    annotations: Annotations


def continuous_policy(threshold: float = 0.5, *, min_samples: int = 2) -> TriggerPolicy:
    """Continuous mode's policy at `threshold`: refractory period and hysteresis."""
    return TriggerPolicy(threshold=threshold, min_samples=min_samples,
                         holdoff_s=CONTINUOUS_HOLDOFF_S,
                         rearm_fraction=CONTINUOUS_REARM_FRACTION)


def mode_policy(mode: str, *, threshold: float | None = None, min_samples: int | None = None,
                holdoff_s: float | None = None,
                rearm_fraction: float | None = None) -> TriggerPolicy:
    """The policy of a mode, with the settings given (None: the mode's default).

    Window mode (continuous use): `continuous_policy`; event mode: `TriggerPolicy`'s
    defaults (one decision per event, so no hold-off or hysteresis is needed). A
    threshold of None is 0.5 here; the caller chooses it (`choose_threshold`).
    `rearm_fraction` < 0 turns hysteresis off.
    """
    base = continuous_policy() if mode == "window" else TriggerPolicy()
    given: dict[str, Any] = {k: v for k, v in (("threshold", threshold),
                                               ("min_samples", min_samples),
                                               ("holdoff_s", holdoff_s)) if v is not None}
    if rearm_fraction is not None:
        given["rearm_fraction"] = None if rearm_fraction < 0 else float(rearm_fraction)
    return dataclasses.replace(base, **given)


def score_runs(runs: Sequence[Run], policy: TriggerPolicy) -> list[dict[str, Any]]:
    """`score_decisions` of each run under `policy`, with its subject, the time of its
    first possible decision and of its first give (seconds after its first sample)."""
    out = []
    for run in runs:
        decisions = decisions_from_trace(run.trace, run.spec, policy)
        score = score_decisions(decisions, run.recording, run.annotations)
        start = float(run.recording.times_s[0])
        ready = _first_ready(run.trace, run.spec, policy)
        score.update(subject=str(run.recording.subject),
                     startup_s=ready - start if math.isfinite(ready) else math.nan,
                     first_give_s=decisions[0].time_s - start if decisions else math.nan)
        out.append(score)
    return out


def _first_ready(trace: Trace, spec: StreamingSpec, policy: TriggerPolicy) -> float:
    """The first time the policy could decide: a prediction with enough samples."""
    ok = np.isfinite(trace.p_give)
    if spec.mode == "event":
        ok &= trace.n_samples >= policy.min_samples
    idx = np.flatnonzero(ok)
    return float(trace.times_s[idx[0]]) if idx.size else math.nan


def pooled_summary(scores: Sequence[dict[str, Any]]) -> dict[str, Any]:
    """Detection rate, lead times, false decisions per minute, start-up, pooled."""
    leads = [v for s in scores for v in s["lead_times_s"]]
    n_requests = sum(s["n_requests"] for s in scores)
    detected = [v for v in leads if not math.isnan(v)]
    outside_min = sum(s["outside_s"] for s in scores) / 60.0
    n_false = sum(s["n_false"] for s in scores)
    startup = [s["startup_s"] for s in scores if math.isfinite(s.get("startup_s", math.nan))]
    first = [s["first_give_s"] for s in scores
             if math.isfinite(s.get("first_give_s", math.nan))]
    return {
        "n_requests": n_requests,
        "n_detected": len(detected),
        "detection_rate": len(detected) / n_requests if n_requests else math.nan,
        "median_lead_time_s": float(np.median(detected)) if detected else math.nan,
        "mean_lead_time_s": float(np.mean(detected)) if detected else math.nan,
        "n_false": n_false,
        "minutes_outside_requests": outside_min,
        "false_per_min": n_false / outside_min if outside_min > 0 else math.nan,
        "median_startup_s": float(np.median(startup)) if startup else math.nan,
        "median_first_give_s": float(np.median(first)) if first else math.nan,
    }


def sweep_runs(runs: Sequence[Run], policy: TriggerPolicy,
               thresholds: Sequence[float] = THRESHOLD_GRID) -> list[dict[str, Any]]:
    """The pooled summary of `runs` at each threshold (the rest of `policy` kept)."""
    rows = []
    for t in sorted({float(x) for x in thresholds}):
        rule = dataclasses.replace(policy, threshold=t, selection=None)
        rows.append({"threshold": t, **pooled_summary(score_runs(runs, rule))})
    return rows


def choose_threshold(rows: Sequence[dict[str, Any]], goal: OperatingGoal) -> dict[str, Any]:
    """The sweep row `goal` picks (`OperatingGoal`); rows from `sweep_runs`."""
    if not rows:
        raise DataError("No threshold to choose from: the sweep is empty.")

    def num(v: float, missing: float) -> float:
        return v if math.isfinite(v) else missing

    ok = [r for r in rows if num(r["false_per_min"], math.inf) <= goal.max_false_per_min]
    if ok:
        return min(ok, key=lambda r: (-num(r["detection_rate"], -1.0),
                                      -num(r["median_lead_time_s"], -math.inf),
                                      r["threshold"]))
    return min(rows, key=lambda r: (num(r["false_per_min"], math.inf),
                                    -num(r["detection_rate"], -1.0), -r["threshold"]))


def inner_runs(recordings: Sequence[Recording], annotations: Sequence[Annotations],
               fit: Callable[[list[Recording], list[Annotations]], tuple[Any, StreamingSpec]],
               trace: Callable[[Any, StreamingSpec, Recording, Annotations], Trace], *,
               n_folds: int = INNER_FOLDS) -> list[Run]:
    """Out-of-sample runs of every training recording: grouped inner folds by subject.

    `fit(recordings, annotations)` builds a streaming model on the inner training part,
    `trace(model, spec, recording, annotations)` runs it over an inner held-out
    recording. Folds are `sklearn.model_selection.GroupKFold` over the subjects (at most
    `n_folds`, at least 2 subjects needed).
    """
    from sklearn.model_selection import GroupKFold

    subjects = np.array([str(r.subject) for r in recordings])
    n_groups = np.unique(subjects).size
    if n_groups < 2:
        raise DataError("Choosing a threshold on held-out training subjects needs recordings "
                        "of at least 2 training subjects.")
    out: list[Run] = []
    folds = GroupKFold(n_splits=min(int(n_folds), n_groups))
    for train, test in folds.split(np.zeros(len(recordings)), groups=subjects):
        model, spec = fit([recordings[i] for i in train], [annotations[i] for i in train])
        for i in test:
            out.append(Run(trace(model, spec, recordings[i], annotations[i]), spec,
                           recordings[i], annotations[i]))
    return out


def floor_points(recordings: Sequence[Recording], annotations: Sequence[Annotations], *,
                 periods_s: Sequence[float] = (1.0, 2.0, 3.0, 5.0, 10.0, 20.0)) -> list[
                     dict[str, Any]]:
    """Operating points that need no model, scored as the models are.

    ``onsets``: a give decision at the first sample of every annotated action (request or
    operating) — an onset detector that cannot tell them apart; ``every k s``: a give
    decision every k seconds from each recording's first sample; ``never``: none.
    """
    rows = []

    def score(name: str, make: Callable[[Recording, Annotations], list[Decision]],
              **extra: Any) -> None:
        scores = [score_decisions(make(r, a), r, a) for r, a in
                  zip(recordings, annotations, strict=True)]
        for s, r in zip(scores, recordings, strict=True):
            s["subject"] = str(r.subject)
        rows.append({"floor": name, **extra, **pooled_summary(scores)})

    def onsets(rec: Recording, ann: Annotations) -> list[Decision]:
        times = rec.times_s
        return [Decision(float(times[ev.start]), 1, 1.0, 1, None)
                for ev in event_windows(rec, ann)]

    score("onsets", onsets)
    for k in periods_s:
        if not (math.isfinite(k) and k > 0):
            raise ConfigError(f"Floor periods must be positive seconds. Got {k!r}.")

        def every(rec: Recording, ann: Annotations, k: float = float(k)) -> list[Decision]:
            times = rec.times_s
            step = max(1, round(k * rec.sample_rate_hz))
            return [Decision(float(times[i]), 1, 1.0, 1, None)
                    for i in range(0, rec.n_samples, step)]

        score(f"every {k:g} s", every, period_s=float(k))
    score("never", lambda rec, ann: [])
    return rows


def bootstrap_online(scores: Sequence[dict[str, Any]], *, n_boot: int = 2000,
                     seed: int = 0) -> dict[str, list[float]]:
    """95 % subject-bootstrap intervals of the pooled online metrics.

    A replicate draws the tested subjects with replacement (`plan_bootstrap`) and pools
    their recordings' scores, a subject counted as often as drawn. Returns
    ``{metric: [low, high]}`` for detection rate, median lead time, false decisions per
    minute and median start-up.
    """
    from cttm.evaluation.bootstrap import plan_bootstrap

    subjects = np.array([s["subject"] for s in scores])
    plan = plan_bootstrap(subjects, n_boot=n_boot, seed=seed)
    if plan.unit != "subject":
        nan2 = [math.nan, math.nan]
        return {k: nan2 for k in ("detection_rate", "median_lead_time_s", "false_per_min",
                                  "median_startup_s")}
    G = plan.units.size
    per = {u: [s for s in scores if s["subject"] == u] for u in plan.units}
    n_req = np.array([sum(s["n_requests"] for s in per[u]) for u in plan.units], float)
    leads = [np.array([v for s in per[u] for v in s["lead_times_s"]
                       if not math.isnan(v)]) for u in plan.units]
    n_det = np.array([x.size for x in leads], float)
    n_false = np.array([sum(s["n_false"] for s in per[u]) for u in plan.units], float)
    outside = np.array([sum(s["outside_s"] for s in per[u]) for u in plan.units], float)
    start = [np.array([s["startup_s"] for s in per[u] if math.isfinite(s["startup_s"])])
             for u in plan.units]
    W = plan.weights
    with np.errstate(invalid="ignore", divide="ignore"):
        det = (W @ n_det) / (W @ n_req)
        fpm = (W @ n_false) / ((W @ outside) / 60.0)
    med_lead = np.array([_weighted_median(leads, w) for w in W])
    med_start = np.array([_weighted_median(start, w) for w in W])
    assert W.shape[1] == G

    def ci(v: np.ndarray) -> list[float]:
        v = v[np.isfinite(v)]
        if v.size == 0:
            return [math.nan, math.nan]
        return [float(np.percentile(v, 2.5)), float(np.percentile(v, 97.5))]

    return {"detection_rate": ci(det), "median_lead_time_s": ci(med_lead),
            "false_per_min": ci(fpm), "median_startup_s": ci(med_start)}


def _weighted_median(values: list[np.ndarray], weights: np.ndarray) -> float:
    """Median of the pooled values, each unit's repeated `weights[g]` times."""
    pooled = np.concatenate([np.repeat(v, int(w)) for v, w in zip(values, weights,
                                                                  strict=True) if w > 0])
    return float(np.median(pooled)) if pooled.size else math.nan
