"""Turn events: the ragged event matrices X_k with labels, subjects and trial ids (§III)."""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import pandas as pd

from cttm._prefix import prefix_length
from cttm._types import LABEL_NAMES
from cttm._validation import check_events, check_labels, check_taus
from cttm.exceptions import DataError

__all__ = ["EventSet", "prefix_length"]


@dataclass(frozen=True, eq=False)
class EventSet:
    """A ragged set of turn events E_k with their labels (§III).

    Parameters
    ----------
    X : tuple of ndarray of shape (L_k, M)
        Event matrices X_k, time-major, at `sample_rate_hz`.
    y : ndarray of shape (K,)
        Labels y_k: 1 = turn-giving, 0 = turn-keeping.
    subjects : ndarray of shape (K,)
        Subject id of each event (the groups of leave-one-subject-out).
    trials : ndarray of shape (K,)
        Trial id of each event within its subject.
    onsets_s : ndarray of shape (K,)
        Onset of each event in its recording, in seconds.
    channel_names : tuple of str of length M
    sample_rate_hz : float
    metadata : DataFrame, optional
        One row per event with any further columns (e.g. the simulator's ground truth).
    """

    X: tuple[np.ndarray, ...]
    y: np.ndarray
    subjects: np.ndarray
    trials: np.ndarray
    onsets_s: np.ndarray
    channel_names: tuple[str, ...]
    sample_rate_hz: float
    metadata: pd.DataFrame = field(default_factory=pd.DataFrame)

    def __post_init__(self) -> None:
        X = check_events(list(self.X), name="EventSet.X", describe=self._describe_raw)
        object.__setattr__(self, "X", tuple(X))
        n = len(X)
        object.__setattr__(self, "y", check_labels(self.y, n, name="EventSet.y"))
        for name in ("subjects", "trials", "onsets_s"):
            arr = np.asarray(getattr(self, name))
            if arr.ndim != 1 or arr.shape[0] != n:
                raise DataError(
                    f"EventSet.{name} must have one entry per event ({n}). Got shape {arr.shape}."
                )
            object.__setattr__(self, name, arr)
        names = tuple(str(c) for c in self.channel_names)
        if len(names) != X[0].shape[1]:
            raise DataError(
                f"EventSet has {X[0].shape[1]} channels but {len(names)} channel names."
            )
        if len(set(names)) != len(names):
            dup = sorted({c for c in names if names.count(c) > 1})
            raise DataError(f"Channel names must be unique. Got duplicates {dup}.")
        object.__setattr__(self, "channel_names", names)
        if not (np.isfinite(self.sample_rate_hz) and self.sample_rate_hz > 0):
            raise DataError(f"sample_rate_hz must be positive. Got {self.sample_rate_hz}.")
        meta = self.metadata if self.metadata is not None else pd.DataFrame()
        if len(meta.columns) and len(meta) != n:
            raise DataError(f"EventSet.metadata must have {n} rows. Got {len(meta)}.")
        if not len(meta.columns):
            meta = pd.DataFrame(index=range(n))
        object.__setattr__(self, "metadata", meta.reset_index(drop=True))

    def _describe_raw(self, k: int) -> str:
        try:
            return f"Event {k} (subject '{self.subjects[k]}', trial {self.trials[k]})"
        except (IndexError, TypeError):
            return f"Event {k}"

    # -- sizes -------------------------------------------------------------------------
    def __len__(self) -> int:
        return len(self.X)

    @property
    def n_channels(self) -> int:
        return self.X[0].shape[1]

    @property
    def lengths(self) -> np.ndarray:
        """L_k of every event, shape (K,)."""
        return np.array([x.shape[0] for x in self.X], dtype=np.int64)

    @property
    def groups(self) -> np.ndarray:
        """Subject ids, under scikit-learn's name for them."""
        return self.subjects

    def describe(self, k: int) -> str:
        """How error messages name event `k`: "Event 17 (subject 'P03', trial 2)"."""
        return self._describe_raw(k)

    # -- views -------------------------------------------------------------------------
    def subset(self, indices: Iterable[int] | np.ndarray) -> EventSet:
        """The events at `indices` (integer positions or a boolean mask), in that order."""
        idx = np.asarray(indices)
        if idx.dtype == bool:
            if idx.shape != (len(self),):
                raise DataError(f"A boolean mask must have {len(self)} entries. Got {idx.shape}.")
            idx = np.flatnonzero(idx)
        idx = idx.astype(np.int64)
        if idx.size == 0:
            raise DataError("The selection holds no events.")
        if idx.min() < -len(self) or idx.max() >= len(self):
            raise DataError(f"Event index out of range for {len(self)} events.")
        return EventSet(
            X=tuple(self.X[i] for i in idx),
            y=self.y[idx],
            subjects=self.subjects[idx],
            trials=self.trials[idx],
            onsets_s=self.onsets_s[idx],
            channel_names=self.channel_names,
            sample_rate_hz=self.sample_rate_hz,
            metadata=self.metadata.iloc[idx].reset_index(drop=True),
        )

    def select_subjects(self, subjects: Sequence[Any]) -> EventSet:
        """The events of the given subjects; an unknown subject id is an error."""
        wanted = list(subjects)
        known = set(self.subjects.tolist())
        unknown = [s for s in wanted if s not in known]
        if unknown:
            raise DataError(f"Unknown subject(s) {unknown}; this set holds {sorted(known)}.")
        return self.subset(np.isin(self.subjects, wanted))

    def truncate(self, tau: float) -> EventSet:
        """Partial observations X_k^τ: the first max(1, ceil(τ·L_k)) samples of each event."""
        (tau_checked,) = check_taus([tau])
        X = tuple(x[: prefix_length(x.shape[0], tau_checked)] for x in self.X)
        return EventSet(
            X=X,
            y=self.y,
            subjects=self.subjects,
            trials=self.trials,
            onsets_s=self.onsets_s,
            channel_names=self.channel_names,
            sample_rate_hz=self.sample_rate_hz,
            metadata=self.metadata,
        )

    # -- summaries ---------------------------------------------------------------------
    def counts(self) -> dict[str, int]:
        return {LABEL_NAMES[c]: int(np.sum(self.y == c)) for c in (1, 0)}

    def summary(self) -> pd.DataFrame:
        """Per subject: give and keep counts, and event-length statistics in samples."""
        frame = pd.DataFrame(
            {"subject": self.subjects, "label": self.y, "length": self.lengths}
        )
        rows = []
        for subject, part in frame.groupby("subject", sort=True):
            rows.append(
                {
                    "subject": subject,
                    "trials": int(np.unique(self.trials[self.subjects == subject]).size),
                    "give": int((part.label == 1).sum()),
                    "keep": int((part.label == 0).sum()),
                    "length_mean": float(part.length.mean()),
                    "length_min": int(part.length.min()),
                    "length_max": int(part.length.max()),
                }
            )
        rows.append(
            {
                "subject": "all",
                "trials": len(set(zip(self.subjects.tolist(), self.trials.tolist(),
                                          strict=True))),
                "give": int((frame.label == 1).sum()),
                "keep": int((frame.label == 0).sum()),
                "length_mean": float(frame.length.mean()),
                "length_min": int(frame.length.min()),
                "length_max": int(frame.length.max()),
            }
        )
        return pd.DataFrame(rows)
