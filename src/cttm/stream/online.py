"""Online evaluation: a streaming model run over continuous held-out recordings.

What a robot builder needs (docs/architecture.md, "Streaming"): per request (give event),
whether a give decision fell inside it (detected) and how early — the lead time, request
end − first give decision inside it — and how often give is decided outside any request
(false decisions per minute of the time outside requests). Protocol: leave one subject
out, like the offline evaluation; each fold builds its streaming model on the other
subjects only (`cttm.stream.training`).

Two ways to get P(give) over a recording, which agree:

- `stream_recording`: the `StreamingPredictor` fed sample by sample, onsets and ends from
  the annotations (the offline streaming evaluation of a file; the live loop gives the
  same decisions);
- `probability_trace`: the same prefixes predicted in batches (one model call per n in
  event mode, one per recording in window mode) — what the threshold sweep uses. For CTTM
  the two are bit-identical; for models whose batch arithmetic rounds differently by batch
  size (prefix-lr's matrix product) they agree to a few ulp.

Decisions come from one rule, `TriggerPolicy.fires`, applied to the trace at each
threshold (`decisions_from_trace`).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from cttm.data.segment import Annotations, Recording
from cttm.stream.predictor import Decision, StreamingPredictor, StreamingSpec, TriggerPolicy
from cttm.stream.training import request_mask

__all__ = [
    "EventWindow",
    "Trace",
    "decisions_from_trace",
    "event_windows",
    "probability_trace",
    "score_decisions",
    "stream_recording",
]


@dataclass(frozen=True)
class EventWindow:
    """An annotated event as sample indices: [start, stop) of the recording, its label."""

    start: int
    stop: int
    label: str
    onset_s: float
    end_s: float


def event_windows(recording: Recording, annotations: Annotations) -> list[EventWindow]:
    """Every annotated event (give and keep), as segmentation places it on the samples."""
    out = []
    for onset, duration, label in zip(annotations.onset_s, annotations.duration_s,
                                      annotations.label, strict=True):
        start = max(0, recording.sample_index(float(onset)))
        stop = min(recording.n_samples, recording.sample_index(float(onset) + float(duration)))
        if stop > start:
            out.append(EventWindow(start, stop, str(label), float(onset),
                                   float(onset) + float(duration)))
    return out


@dataclass(frozen=True, eq=False)
class Trace:
    """P(give) per sample of a recording and, in event mode, samples since onset (0: none)."""

    times_s: np.ndarray
    p_give: np.ndarray
    n_samples: np.ndarray


def stream_recording(model: Any, spec: StreamingSpec, recording: Recording,
                     annotations: Annotations | None = None, *,
                     event_ends: list[Decision] | None = None) -> tuple[Trace, list[Decision]]:
    """Feed a recording to a `StreamingPredictor` sample by sample (event onsets and ends
    from `annotations` in event mode); returns the P(give) trace and the give decisions.
    `event_ends`, a list, receives the keep / none of each event that ended without a
    give (`StreamingPredictor.take_event_ends`), as `cttm live` pushes them."""
    predictor = StreamingPredictor(model, spec)
    times = recording.times_s
    starts: dict[int, list[float]] = {}
    ends: dict[int, list[float]] = {}
    if spec.mode == "event" and annotations is not None:
        for ev in event_windows(recording, annotations):
            starts.setdefault(ev.start, []).append(ev.onset_s)
            ends.setdefault(ev.stop, []).append(ev.end_s)
    p = np.full(recording.n_samples, np.nan)
    n = np.zeros(recording.n_samples, dtype=np.int64)
    decisions: list[Decision] = []
    for i in range(recording.n_samples):
        for t in ends.get(i, []):
            predictor.end(t)
        for t in starts.get(i, []):
            decisions += predictor.onset(t)
        decisions += predictor.update(recording.signals[i:i + 1], times[i:i + 1])
        if event_ends is not None:
            event_ends += predictor.take_event_ends()
        p[i] = predictor.probabilities[0]
        if np.isfinite(p[i]) and spec.mode == "event":
            n[i] = predictor.n_event_samples
    return Trace(times, p, n), decisions


def probability_trace(model: Any, spec: StreamingSpec, recording: Recording,
                      annotations: Annotations | None = None) -> Trace:
    """P(give) of every prefix the streaming predictor would predict, in batches.

    Event mode: for each event (annotated onset to end, at most `spec.max_samples`), the
    prefix of n samples at τ(n); window mode: the window ending at each hop. Samples with
    non-finite values are never predicted on (as the predictor).
    """
    X = recording.signals
    T = recording.n_samples
    p = np.full(T, np.nan)
    n_since = np.zeros(T, dtype=np.int64)
    finite = np.isfinite(X).all(axis=1)
    if spec.mode == "window":
        W = int(spec.window_samples or 0)
        ends = np.arange(W - 1, T, spec.hop_samples)
        ends = np.array([e for e in ends if finite[e - W + 1:e + 1].all()], dtype=np.int64)
        if ends.size:
            proba = model.predict_proba([X[e - W + 1:e + 1] for e in ends], tau=1.0)
            p[ends] = proba[:, 1]
        return Trace(recording.times_s, p, n_since)
    assert annotations is not None
    events = event_windows(recording, annotations)
    for n in range(1, spec.max_samples + 1):
        todo = [ev for ev in events if ev.start + n <= ev.stop
                and finite[ev.start:ev.start + n].all()]
        if not todo:
            continue
        proba = model.predict_proba([X[ev.start:ev.start + n] for ev in todo],
                                    tau=spec.tau_at(n))
        for ev, value in zip(todo, proba[:, 1], strict=True):
            p[ev.start + n - 1] = value
            n_since[ev.start + n - 1] = n
    return Trace(recording.times_s, p, n_since)


def decisions_from_trace(trace: Trace, spec: StreamingSpec,
                         policy: TriggerPolicy | None = None) -> list[Decision]:
    """The give decisions the policy makes on a trace (the predictor's rule)."""
    rule = policy or spec.policy
    out: list[Decision] = []
    last = -math.inf
    armed = True  # hysteresis, as `StreamingPredictor` keeps it
    decided_event = -1
    for i in np.flatnonzero(np.isfinite(trace.p_give)):
        t = float(trace.times_s[i])
        p = float(trace.p_give[i])
        if spec.mode == "event":
            n = int(trace.n_samples[i])
            start = i - n + 1
            if start == decided_event:
                continue  # one decision per event
            if rule.fires(p, n_samples=n, time_s=t, last_decision_s=-math.inf):
                out.append(Decision(t, 1, p, n, float(trace.times_s[start])))
                decided_event = start
        else:
            n = int(spec.window_samples or 0)
            if not armed and rule.rearms(p):
                armed = True
            if rule.fires(p, n_samples=n, time_s=t, last_decision_s=last, armed=armed):
                out.append(Decision(t, 1, p, n, None))
                last = t
                armed = False
    return out


def score_decisions(decisions: Sequence[Decision], recording: Recording,
                    annotations: Annotations) -> dict[str, Any]:
    """Per request detected / lead time; false decisions and the time outside requests."""
    inside = request_mask(recording, annotations)
    rate = recording.sample_rate_hz
    index = {round((d.time_s - recording.start_time_s) * rate): d for d in decisions}
    requests = [ev for ev in event_windows(recording, annotations) if ev.label == "give"]
    leads = []
    for ev in requests:
        hits = sorted(i for i in index if ev.start <= i < ev.stop)
        leads.append(ev.end_s - index[hits[0]].time_s if hits else math.nan)
    false = sum(1 for i in index if not (0 <= i < inside.size and inside[i]))
    outside_s = float(np.count_nonzero(~inside)) / rate
    return {"n_requests": len(requests), "lead_times_s": leads, "n_false": false,
            "outside_s": outside_s}
