"""`evaluate_online`: leave-one-subject-out streaming evaluation on continuous recordings.

Each fold builds the streaming model on the other subjects' recordings only (event mode:
their segmented events; window mode: windows cut from their recordings), runs it over the
held-out subject's whole recordings (`cttm.stream.online.probability_trace`), and scores
the decisions of the trigger policy at every threshold of a sweep:

- detection rate: requests (give events) with at least one give decision inside them;
- lead time: request end − the first give decision inside it (detected requests only;
  median and mean, seconds);
- false decisions per minute: give decisions outside every request, per minute of
  recording time outside requests.

Results go into ``results.json`` (section ``online``, this run's only; added to an existing
file of ``cttm evaluate``), ``online_sweep.tsv``, ``online_requests.tsv`` (each request at
the default threshold) and the trade-off plot ``online_tradeoff.png``.
"""

from __future__ import annotations

import dataclasses
import json
import math
import time
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from cttm.config import MAX_EVENT_SAMPLES
from cttm.data.segment import Annotations, Recording, segment_many
from cttm.data.specs import load_recordings
from cttm.exceptions import ConfigError, DataError
from cttm.stream.online import (
    Trace,
    decisions_from_trace,
    event_windows,
    probability_trace,
    score_decisions,
)
from cttm.stream.predictor import StreamingSpec, TriggerPolicy
from cttm.stream.training import fit_event_model, fit_window_model

__all__ = ["DEFAULT_THRESHOLDS", "evaluate_online", "load_recordings", "write_online"]

DEFAULT_THRESHOLDS = tuple(round(0.05 * k, 2) for k in range(1, 20))


def _summary(scores: Sequence[dict[str, Any]]) -> dict[str, Any]:
    leads = [v for s in scores for v in s["lead_times_s"]]
    n_requests = sum(s["n_requests"] for s in scores)
    detected = [v for v in leads if not math.isnan(v)]
    outside_min = sum(s["outside_s"] for s in scores) / 60.0
    n_false = sum(s["n_false"] for s in scores)
    return {
        "n_requests": n_requests,
        "n_detected": len(detected),
        "detection_rate": len(detected) / n_requests if n_requests else math.nan,
        "median_lead_time_s": float(np.median(detected)) if detected else math.nan,
        "mean_lead_time_s": float(np.mean(detected)) if detected else math.nan,
        "n_false": n_false,
        "minutes_outside_requests": outside_min,
        "false_per_min": n_false / outside_min if outside_min > 0 else math.nan,
    }


def evaluate_online(
    recordings: Sequence[Recording],
    annotations: Sequence[Annotations],
    make_estimator: Callable[[], Any],
    *,
    mode: str = "event",
    method: str = "",
    policy: TriggerPolicy | None = None,
    thresholds: Sequence[float] = DEFAULT_THRESHOLDS,
    window_samples: int = 20,
    hop_samples: int = 1,
    train_hop_samples: int = 5,
    max_samples: int = MAX_EVENT_SAMPLES,
    progress: Callable[[int, int], None] | None = None,
) -> dict[str, Any]:
    """Leave-one-subject-out online evaluation of one method (module docstring).

    Parameters
    ----------
    make_estimator : callable
        Returns a fresh, unfitted estimator (one per fold).
    mode : {"event", "window"}
    policy : TriggerPolicy
        The default policy; the sweep varies its threshold.

    Returns
    -------
    dict
        The ``online`` section of results.json for this method (plus ``requests``: one row
        per request at the default threshold).
    """
    policy = policy or TriggerPolicy()
    if mode not in ("event", "window"):
        raise ConfigError(f"The 'mode' parameter must be 'event' or 'window'. Got {mode!r}.")
    sweep_t = sorted({round(float(t), 6) for t in thresholds} | {policy.threshold})
    subjects = sorted({r.subject for r in recordings})
    if len(subjects) < 2:
        raise DataError("Leave-one-subject-out needs recordings of at least 2 subjects.")
    t0 = time.perf_counter()
    runs: list[tuple[Trace, StreamingSpec, Recording, Annotations]] = []
    specs = []
    for f, held_out in enumerate(subjects):
        train = [(r, a) for r, a in zip(recordings, annotations, strict=True)
                 if r.subject != held_out]
        test = [(r, a) for r, a in zip(recordings, annotations, strict=True)
                if r.subject == held_out]
        est = make_estimator()
        if mode == "event":
            events, _ = segment_many(train, max_samples=max_samples)
            model, spec = fit_event_model(
                est, list(events.X), events.y, events.groups,
                channel_names=events.channel_names, sample_rate_hz=events.sample_rate_hz,
                policy=policy, max_samples=max_samples, method=method)
        else:
            model, spec, _ = fit_window_model(
                est, [r for r, _ in train], [a for _, a in train],
                window_samples=window_samples, hop_samples=hop_samples,
                train_hop_samples=train_hop_samples, policy=policy, method=method)
        specs.append(spec)
        for rec, ann in test:
            runs.append((probability_trace(model, spec, rec, ann), spec, rec, ann))
        if progress is not None:
            progress(f + 1, len(subjects))
    sweep = []
    for threshold in sweep_t:
        rule = dataclasses.replace(policy, threshold=threshold)
        scores = [score_decisions(decisions_from_trace(tr, spec, rule), rec, ann)
                  for tr, spec, rec, ann in runs]
        sweep.append({"threshold": threshold, **_summary(scores)})
    requests = []
    for tr, spec, rec, ann in runs:
        score = score_decisions(decisions_from_trace(tr, spec, policy), rec, ann)
        give = [ev for ev in event_windows(rec, ann) if ev.label == "give"]
        for ev, lead in zip(give, score["lead_times_s"], strict=True):
            requests.append({"subject": rec.subject, "trial": str(rec.trial),
                             "onset_s": ev.onset_s, "end_s": ev.end_s,
                             "detected": not math.isnan(lead), "lead_time_s": lead})
    at_default = next(row for row in sweep if row["threshold"] == round(policy.threshold, 6))
    minutes = sum(r.n_samples / r.sample_rate_hz for _, _, r, _ in runs) / 60.0
    return {
        "method": method, "mode": mode, "policy": policy.to_dict(),
        "window_samples": window_samples if mode == "window" else None,
        "hop_samples": hop_samples if mode == "window" else None,
        "tau_for_n_fold1": list(specs[0].tau_for_n) if specs[0].tau_for_n else None,
        "protocol": "leave-one-subject-out on continuous recordings",
        "n_folds": len(subjects), "n_recordings": len(runs), "minutes": minutes,
        "at_default": at_default, "sweep": sweep, "requests": requests,
        "seconds": time.perf_counter() - t0,
    }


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


def write_online(results: dict[str, dict[str, Any]], out: str | Path, *,
                 dataset: str, seed: int) -> dict[str, Path]:
    """Write results.json (``online`` section), the sweep and request tables, the plot.

    An existing results.json keeps its other sections; its ``online`` section is replaced
    by this run's, never merged with an earlier run's methods.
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
    methods = {name: {k: v for k, v in block.items() if k != "requests"}
               for name, block in results.items()}
    data["online"] = {"dataset": dataset, "seed": seed, "methods": methods}
    path.write_text(json.dumps(_json_safe(data), indent=2, allow_nan=False), encoding="utf-8")
    sweep_rows = [{"method": n, **row} for n, b in methods.items() for row in b["sweep"]]
    pd.DataFrame(sweep_rows).to_csv(out / "online_sweep.tsv", sep="\t", index=False)
    request_rows = [{"method": n, **row} for n, b in results.items() for row in b["requests"]]
    pd.DataFrame(request_rows).to_csv(out / "online_requests.tsv", sep="\t", index=False)
    plot = plot_tradeoff(methods, out / "online_tradeoff.png", title=dataset)
    return {"results": path, "sweep": out / "online_sweep.tsv",
            "requests": out / "online_requests.tsv", "plot": plot}


def plot_tradeoff(methods: dict[str, dict[str, Any]], out: Path, *, title: str = "") -> Path:
    """Median lead time and detection rate against false decisions per minute."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(10, 4), constrained_layout=True)
    for name, block in methods.items():
        rows = block["sweep"]
        fp = [r["false_per_min"] for r in rows]
        lead = [r["median_lead_time_s"] for r in rows]
        det = [r["detection_rate"] for r in rows]
        line, = ax1.plot(fp, lead, marker="o", ms=3, label=f"{name} ({block['mode']})")
        ax2.plot(fp, det, marker="o", ms=3, color=line.get_color(), label=name)
        d = block["at_default"]
        ax1.plot([d["false_per_min"]], [d["median_lead_time_s"]], marker="*", ms=12,
                 color=line.get_color())
        ax2.plot([d["false_per_min"]], [d["detection_rate"]], marker="*", ms=12,
                 color=line.get_color())
        for r in rows[::4]:
            ax1.annotate(f"{r['threshold']:g}", (r["false_per_min"], r["median_lead_time_s"]),
                         fontsize=7, alpha=0.7)
    ax1.set_xlabel("false give decisions per minute (outside requests)")
    ax1.set_ylabel("median lead time (s): request end − first give")
    ax2.set_xlabel("false give decisions per minute (outside requests)")
    ax2.set_ylabel("detection rate (requests with a give decision)")
    ax1.legend(fontsize=8)
    fig.suptitle(f"Online trade-off over the threshold sweep (★ default) — {title}",
                 fontsize=10)
    fig.savefig(out, dpi=120)
    plt.close(fig)
    return out
