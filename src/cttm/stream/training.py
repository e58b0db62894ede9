"""Build streaming models: an ordinary estimator, fitted on training data, plus its
`StreamingSpec` (docs/architecture.md, "Streaming").

event mode
    The estimator is fitted on the training events exactly as offline (one readout per
    τ); the spec records τ(n), the readout used for a prefix of n samples since onset,
    chosen through the training events' lengths (`cttm.stream.predictor.tau_schedule`).
window mode
    Windows of W samples are cut every `train_hop` samples from the continuous training
    recordings; a window is labelled give when its last sample lies inside a request (a
    give event), keep otherwise (operating, delivering, resting). The estimator is fitted
    on them at τ = 1 only: live, every window is a whole observation.

Only training subjects' data ever reach `fit`; nothing here refits at prediction time.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from cttm.config import MAX_EVENT_SAMPLES, PAPER_TAUS
from cttm.data.segment import Annotations, Recording
from cttm.exceptions import ConfigError, DataError
from cttm.stream.predictor import StreamingSpec, TriggerPolicy, tau_schedule

__all__ = ["WindowSet", "fit_event_model", "fit_window_model", "request_mask",
           "window_training_set"]


@dataclass(frozen=True, eq=False)
class WindowSet:
    """Training windows: X (n, W, M) as a list, labels, subjects (groups), end indices."""

    X: list[np.ndarray]
    y: np.ndarray
    groups: np.ndarray
    end_index: np.ndarray


def request_mask(recording: Recording, annotations: Annotations) -> np.ndarray:
    """Per sample of the recording: True inside a request (a give event, whole length)."""
    inside = np.zeros(recording.n_samples, dtype=bool)
    for onset, duration, label in zip(annotations.onset_s, annotations.duration_s,
                                      annotations.label, strict=True):
        if str(label) != "give":
            continue
        start = max(0, recording.sample_index(float(onset)))
        stop = min(recording.n_samples, recording.sample_index(float(onset) + float(duration)))
        inside[start:stop] = True
    return inside


def window_training_set(recordings: Sequence[Recording], annotations: Sequence[Annotations],
                        *, window_samples: int, hop_samples: int) -> WindowSet:
    """Windows cut from continuous recordings, labelled by where they end (module doc)."""
    if not (isinstance(window_samples, int) and 1 <= window_samples <= MAX_EVENT_SAMPLES):
        raise ConfigError(f"The 'window_samples' parameter must be an int in "
                          f"[1, {MAX_EVENT_SAMPLES}]. Got "
                          f"{window_samples!r}.")
    if not (isinstance(hop_samples, int) and hop_samples >= 1):
        raise ConfigError(f"The 'hop_samples' parameter must be an int >= 1. Got "
                          f"{hop_samples!r}.")
    X, y, groups, ends = [], [], [], []
    for rec, ann in zip(recordings, annotations, strict=True):
        inside = request_mask(rec, ann)
        for end in range(window_samples - 1, rec.n_samples, hop_samples):
            X.append(rec.signals[end - window_samples + 1:end + 1])
            y.append(int(inside[end]))
            groups.append(rec.subject)
            ends.append(end)
    if not X:
        raise DataError(f"No recording is at least {window_samples} samples long.")
    labels = np.asarray(y, dtype=np.int64)
    if np.unique(labels).size < 2:
        raise DataError("The training windows hold only one class; the recordings need "
                        "requests (give events) and time outside them.")
    return WindowSet(X, labels, np.asarray(groups), np.asarray(ends, dtype=np.int64))


def _fitted_taus(model: Any) -> tuple[float, ...]:
    """The τ with a readout of their own; a model serving any τ (no ``taus_``, e.g. DTW)
    is used at the paper's grid 0.1 … 1.0."""
    taus = getattr(model, "taus_", None)
    if taus is None:
        return tuple(float(t) for t in PAPER_TAUS)
    return tuple(float(t) for t in np.asarray(taus).reshape(-1))


def _name_channels(estimator: Any, channel_names: Sequence[str]) -> None:
    """Give the estimator the channel names, so that the fitted model records them."""
    params = estimator.get_params(deep=False)
    if "channel_names" in params and params["channel_names"] is None:
        estimator.set_params(channel_names=list(channel_names))


def fit_event_model(estimator: Any, X: Sequence[np.ndarray], y: Any, groups: Any, *,
                    channel_names: Sequence[str], sample_rate_hz: float,
                    policy: TriggerPolicy | None = None, max_samples: int | None = None,
                    method: str = "") -> tuple[Any, StreamingSpec]:
    """Fit `estimator` on training events; the spec maps n since onset to its readouts."""
    events = [np.asarray(x) for x in X]
    _name_channels(estimator, channel_names)
    estimator.fit(events, np.asarray(y), groups=np.asarray(groups))
    lengths = [x.shape[0] for x in events]
    cap = int(max(lengths) if max_samples is None else max_samples)
    taus = _fitted_taus(estimator)
    spec = StreamingSpec(mode="event", channel_names=tuple(channel_names),
                         sample_rate_hz=float(sample_rate_hz),
                         policy=policy or TriggerPolicy(), max_samples=cap, taus=taus,
                         tau_for_n=tau_schedule(lengths, taus, cap), method=method)
    return estimator, spec


def fit_window_model(estimator: Any, recordings: Sequence[Recording],
                     annotations: Sequence[Annotations], *, window_samples: int = 20,
                     hop_samples: int = 1, train_hop_samples: int = 5,
                     policy: TriggerPolicy | None = None,
                     method: str = "") -> tuple[Any, StreamingSpec, WindowSet]:
    """Fit `estimator` at τ = 1 on windows of the training recordings (module docstring)."""
    windows = window_training_set(recordings, annotations, window_samples=window_samples,
                                  hop_samples=train_hop_samples)
    if "taus" in estimator.get_params(deep=False):
        estimator.set_params(taus=(1.0,))
    _name_channels(estimator, recordings[0].channel_names)
    estimator.fit(windows.X, windows.y, groups=windows.groups)
    first = recordings[0]
    spec = StreamingSpec(mode="window", channel_names=tuple(first.channel_names),
                         sample_rate_hz=float(first.sample_rate_hz),
                         policy=policy or TriggerPolicy(), max_samples=MAX_EVENT_SAMPLES,
                         taus=_fitted_taus(estimator), window_samples=window_samples,
                         hop_samples=hop_samples, method=method)
    return estimator, spec, windows
