"""Recordings (one trial's continuous signals), annotation tables, and their segmentation
into turn events (§III, docs/methods.md §1)."""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import pandas as pd

from cttm.config import MAX_EVENT_SAMPLES, TIME_TOLERANCE_S
from cttm.data.events import EventSet
from cttm.exceptions import ConfigError, DataError

__all__ = [
    "Annotations",
    "Recording",
    "SegmentReport",
    "interpolate_nans",
    "segment",
    "concatenate_events",
    "segment_many",
]

LABELS = {"give": 1, "keep": 0}
# Annotation times within this tolerance of a sample instant count as that instant, so
# that 0.35 s at 20 Hz is sample 7 and not 8 through floating-point error.


@dataclass(frozen=True, eq=False)
class Recording:
    """One trial: M synchronised channels sampled at a fixed rate.

    Parameters
    ----------
    signals : ndarray of shape (T, M)
        Continuous signals s(t) of the trial, time-major (§III).
    channel_names : tuple of str of length M
    sample_rate_hz : float
    subject : str
    trial : int or str
    start_time_s : float
        Time of sample 0 in seconds; sample i lies at start_time_s + i / sample_rate_hz.
    """

    signals: np.ndarray
    channel_names: tuple[str, ...]
    sample_rate_hz: float
    subject: str
    trial: Any
    start_time_s: float = 0.0

    def __post_init__(self) -> None:
        try:
            sig = np.asarray(self.signals, dtype=np.float64)
        except (TypeError, ValueError):
            raise DataError(f"{self.name} holds non-numeric signal values.") from None
        if sig.ndim != 2 or sig.shape[0] == 0:
            raise DataError(f"{self.name} signals must have shape (T > 0, M). Got {sig.shape}.")
        names = tuple(str(c) for c in self.channel_names)
        if len(names) != sig.shape[1]:
            raise DataError(
                f"{self.name} has {sig.shape[1]} signal columns but {len(names)} channel names."
            )
        if len(set(names)) != len(names):
            dup = sorted({c for c in names if names.count(c) > 1})
            raise DataError(f"{self.name} has duplicate channel names {dup}.")
        rate = self.sample_rate_hz
        if isinstance(rate, bool) or not isinstance(rate, int | float | np.integer | np.floating) \
                or not (math.isfinite(rate) and rate > 0):
            raise DataError(f"{self.name} sample rate must be positive (a number of Hz). Got "
                            f"{rate!r}.")
        if sig.shape[1] == 0:
            raise DataError(f"{self.name} has no channels; a recording needs at least one.")
        if not (math.isfinite(self.start_time_s) and self.start_time_s >= 0):
            raise DataError(
                f"{self.name} start time must be a non-negative number. Got {self.start_time_s}."
            )
        sig.setflags(write=False)
        object.__setattr__(self, "signals", sig)
        object.__setattr__(self, "sample_rate_hz", float(rate))
        object.__setattr__(self, "channel_names", names)
        object.__setattr__(self, "subject", str(self.subject))

    @property
    def name(self) -> str:
        return f"Recording (subject '{self.subject}', trial {self.trial})"

    @property
    def n_samples(self) -> int:
        return self.signals.shape[0]

    @property
    def duration_s(self) -> float:
        return self.n_samples / self.sample_rate_hz

    @property
    def times_s(self) -> np.ndarray:
        return self.start_time_s + np.arange(self.n_samples) / self.sample_rate_hz

    def sample_index(self, time_s: float) -> int:
        """Index of the first sample at or after `time_s`."""
        return math.ceil((time_s - self.start_time_s) * self.sample_rate_hz - TIME_TOLERANCE_S
                         * self.sample_rate_hz)


@dataclass(frozen=True, eq=False)
class Annotations:
    """An annotation table: one row per turn event with onset (s), duration (s) and label.

    `label` holds "give" or "keep" (BIDS `trial_type`); `extra` holds any further
    per-event columns, carried through to `EventSet.metadata`. `first_row` is the row
    number of event 0 in messages: 1 for a table in memory, the line number (2, under a
    header line) for a table read from a file, so every message names the file's own line.
    """

    onset_s: np.ndarray
    duration_s: np.ndarray
    label: np.ndarray
    extra: pd.DataFrame = field(default_factory=pd.DataFrame)
    source: str = "annotations"
    first_row: int = 1

    def row_name(self, i: int) -> str:
        """Where event `i` is in its source: "row 5"."""
        return f"row {i + self.first_row}"

    def __post_init__(self) -> None:
        onset = np.asarray(self.onset_s, dtype=np.float64)
        duration = np.asarray(self.duration_s, dtype=np.float64)
        label = np.asarray(self.label).astype(str)
        n = onset.shape[0]
        if onset.ndim != 1 or duration.shape != (n,) or label.shape != (n,):
            raise DataError(f"{self.source}: onset, duration and label must be equal-length 1-D.")
        for i in range(n):
            where = f"{self.source}: {self.row_name(i)}"
            if not math.isfinite(onset[i]) or onset[i] < 0:
                raise DataError(
                    f"{where} has an invalid onset {float(onset[i])}; onsets must be "
                    "non-negative seconds."
                )
            if not math.isfinite(duration[i]) or duration[i] < 0:
                raise DataError(
                    f"{where} has an invalid duration {float(duration[i])}; durations must be "
                    "non-negative seconds."
                )
            if label[i] not in LABELS:
                raise DataError(
                    f"{where} has unknown label '{label[i]}'; expected 'give' or 'keep'."
                )
        extra = self.extra if self.extra is not None else pd.DataFrame()
        if len(extra.columns) and len(extra) != n:
            raise DataError(f"{self.source}: extra columns must have {n} rows.")
        object.__setattr__(self, "onset_s", onset)
        object.__setattr__(self, "duration_s", duration)
        object.__setattr__(self, "label", label)
        object.__setattr__(self, "extra", extra.reset_index(drop=True))

    def __len__(self) -> int:
        return self.onset_s.shape[0]

    def to_frame(self) -> pd.DataFrame:
        """BIDS-style table: onset, duration, trial_type, then the extra columns."""
        frame = pd.DataFrame(
            {"onset": self.onset_s, "duration": self.duration_s, "trial_type": self.label}
        )
        if len(self.extra.columns):
            frame = pd.concat([frame, self.extra], axis=1)
        return frame

    @classmethod
    def from_frame(cls, frame: pd.DataFrame, *, source: str = "annotations",
                   first_row: int = 1) -> Annotations:
        missing = [c for c in ("onset", "duration", "trial_type") if c not in frame.columns]
        if missing:
            raise DataError(f"{source}: missing column(s) {missing}.")
        extra = frame.drop(columns=["onset", "duration", "trial_type"])
        return cls(
            onset_s=frame["onset"].to_numpy(),
            duration_s=frame["duration"].to_numpy(),
            label=frame["trial_type"].to_numpy(),
            extra=extra,
            source=source,
            first_row=first_row,
        )


@dataclass(frozen=True)
class SegmentReport:
    """What segmentation did that a user should know: truncations and filled values."""

    n_truncated: int = 0
    n_interpolated: int = 0
    messages: tuple[str, ...] = ()


def interpolate_nans(recording: Recording) -> tuple[Recording, int]:
    """Fill non-finite values linearly in time, per channel; return the count filled.

    Leading or trailing gaps take the nearest finite value. A channel with no finite
    value at all cannot be filled and is an error naming it.
    """
    sig = np.array(recording.signals, dtype=np.float64)
    bad = ~np.isfinite(sig)
    n_bad = int(bad.sum())
    if n_bad == 0:
        return recording, 0
    t = np.arange(sig.shape[0])
    for m in np.flatnonzero(bad.any(axis=0)):
        good = ~bad[:, m]
        if not good.any():
            raise DataError(
                f"{recording.name}: channel '{recording.channel_names[m]}' has no finite "
                "value to interpolate from."
            )
        sig[bad[:, m], m] = np.interp(t[bad[:, m]], t[good], sig[good, m])
    filled = Recording(
        signals=sig,
        channel_names=recording.channel_names,
        sample_rate_hz=recording.sample_rate_hz,
        subject=recording.subject,
        trial=recording.trial,
        start_time_s=recording.start_time_s,
    )
    return filled, n_bad


def _check_finite(recording: Recording) -> None:
    bad = ~np.isfinite(recording.signals)
    if bad.any():
        i, m = np.argwhere(bad)[0]
        raise DataError(
            f"{recording.name}: channel '{recording.channel_names[m]}' has a non-finite value "
            f"({recording.signals[i, m]}) at sample {i} (t = {recording.times_s[i]:.3f} s); "
            f"{int(bad.sum())} such values in all. Pass nan_policy='interpolate' to fill them "
            "linearly."
        )


def segment(
    recording: Recording,
    annotations: Annotations,
    *,
    max_samples: int | None = MAX_EVENT_SAMPLES,
    nan_policy: str = "raise",
) -> tuple[EventSet, SegmentReport]:
    """Cut a recording into turn events as its annotations give them (§III).

    An event [onset, onset + duration) holds the samples whose times lie in that window;
    events longer than `max_samples` keep their first `max_samples` (docs/methods.md §1:
    L_k < 40). Zero-length events, overlapping annotations and events outside the
    recording are errors naming the trial and time.

    Returns
    -------
    events : EventSet
    report : SegmentReport
    """
    if nan_policy not in ("raise", "interpolate"):
        raise ConfigError(
            f"The 'nan_policy' parameter must be 'raise' or 'interpolate'. Got {nan_policy!r}."
        )
    n_filled = 0
    if nan_policy == "interpolate":
        recording, n_filled = interpolate_nans(recording)
    else:
        _check_finite(recording)
    if len(annotations) == 0:
        raise DataError(f"{annotations.source}: holds no events ({recording.name}).")
    order = np.argsort(annotations.onset_s, kind="stable")
    onsets = annotations.onset_s[order]
    ends = onsets + annotations.duration_s[order]
    end_of_recording = recording.start_time_s + recording.duration_s
    X, y, kept_onsets, rows = [], [], [], []
    n_truncated = 0
    for j, i in enumerate(order):
        onset, end = onsets[j], ends[j]
        where = (f"{annotations.source}, {annotations.row_name(i)}: {annotations.label[i]} "
                 f"event at {onset:.3f} s of {recording.name}")
        if j > 0 and onset < ends[j - 1] - TIME_TOLERANCE_S:
            raise DataError(
                f"{where} overlaps the previous event ({annotations.row_name(order[j - 1])}, "
                f"{onsets[j - 1]:.3f}–{ends[j - 1]:.3f} s)."
            )
        if onset < recording.start_time_s - TIME_TOLERANCE_S or end > end_of_recording + \
                TIME_TOLERANCE_S:
            raise DataError(
                f"{where} (to {end:.3f} s) lies outside the recording "
                f"({recording.start_time_s:.3f}–{end_of_recording:.3f} s)."
            )
        start_idx = max(0, recording.sample_index(onset))
        stop_idx = min(recording.n_samples, recording.sample_index(end))
        if stop_idx <= start_idx:
            raise DataError(
                f"{where} holds no samples (duration {annotations.duration_s[i]:.3f} s at "
                f"{recording.sample_rate_hz:g} Hz)."
            )
        if max_samples is not None and stop_idx - start_idx > max_samples:
            stop_idx = start_idx + max_samples
            n_truncated += 1
        X.append(recording.signals[start_idx:stop_idx].copy())
        y.append(LABELS[annotations.label[i]])
        kept_onsets.append(onset)
        rows.append(i)
    metadata = annotations.extra.iloc[rows].reset_index(drop=True) if len(
        annotations.extra.columns) else pd.DataFrame(index=range(len(rows)))
    metadata = metadata.assign(duration_s=annotations.duration_s[rows])
    events = EventSet(
        X=tuple(X),
        y=np.array(y, dtype=np.int64),
        subjects=np.array([recording.subject] * len(X)),
        trials=np.array([recording.trial] * len(X)),
        onsets_s=np.array(kept_onsets),
        channel_names=recording.channel_names,
        sample_rate_hz=recording.sample_rate_hz,
        metadata=metadata,
    )
    messages = []
    if n_truncated:
        messages.append(f"{recording.name}: {n_truncated} events cut to their first "
                        f"{max_samples} samples.")
    if n_filled:
        messages.append(f"{recording.name}: {n_filled} non-finite values filled by linear "
                        "interpolation.")
    return events, SegmentReport(n_truncated, n_filled, tuple(messages))


def segment_many(
    pairs: Sequence[tuple[Recording, Annotations]],
    *,
    max_samples: int | None = MAX_EVENT_SAMPLES,
    nan_policy: str = "raise",
) -> tuple[EventSet, SegmentReport]:
    """Segment several trials and concatenate their events; all must share channels and rate."""
    if not pairs:
        raise DataError("No recordings to segment.")
    first = pairs[0][0]
    parts, reports = [], []
    for rec, ann in pairs:
        if rec.channel_names != first.channel_names:
            missing = sorted(set(first.channel_names) - set(rec.channel_names))
            extra = sorted(set(rec.channel_names) - set(first.channel_names))
            raise DataError(
                f"{rec.name} has channels that differ from {first.name}"
                f" (missing {missing}, extra {extra}, or a different order)."
            )
        if rec.sample_rate_hz != first.sample_rate_hz:
            raise DataError(
                f"{rec.name} is sampled at {rec.sample_rate_hz:g} Hz but {first.name} at "
                f"{first.sample_rate_hz:g} Hz; resample to one rate first."
            )
        events, report = segment(rec, ann, max_samples=max_samples, nan_policy=nan_policy)
        parts.append(events)
        reports.append(report)
    return concatenate_events(parts), SegmentReport(
        sum(r.n_truncated for r in reports),
        sum(r.n_interpolated for r in reports),
        tuple(m for r in reports for m in r.messages),
    )


def concatenate_events(parts: Sequence[EventSet]) -> EventSet:
    """One EventSet from several with the same channels and rate, in the given order."""
    first = parts[0]
    return EventSet(
        X=tuple(x for p in parts for x in p.X),
        y=np.concatenate([p.y for p in parts]),
        subjects=np.concatenate([p.subjects.astype(str) for p in parts]),
        trials=np.concatenate([p.trials for p in parts]),
        onsets_s=np.concatenate([p.onsets_s for p in parts]),
        channel_names=first.channel_names,
        sample_rate_hz=first.sample_rate_hz,
        metadata=pd.concat([p.metadata for p in parts], ignore_index=True),
    )
