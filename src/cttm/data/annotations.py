"""Annotation files → give/keep annotation tables, and inter-annotator agreement.

Reads Praat TextGrid interval tiers (via pympi-ling) and BIDS ``events.tsv`` files, maps
annotation values to "give"/"keep" through an explicit mapping, shifts them from the
annotation clock (e.g. video time) to recording time, and computes Cohen's κ between two
annotators on a 20 Hz grid. ELAN ``.eaf`` files are read by `cttm.data.elan`; both readers
share the mapping step of `cttm.data.labels`. `read_annotations` picks the reader by suffix.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from cttm.config import TIME_TOLERANCE_S
from cttm.data.elan import read_eaf
from cttm.data.labels import DEFAULT_LABEL_MAP, annotations_from_values, import_pympi
from cttm.data.segment import Annotations
from cttm.data.tables import read_events_tsv
from cttm.exceptions import ConfigError, DataError, DatasetFormatError

__all__ = [
    "DEFAULT_LABEL_MAP",
    "NONE_LABEL",
    "agreement",
    "annotations_from_values",
    "label_grid",
    "list_textgrid_tiers",
    "read_annotation_tsv",
    "read_annotations",
    "read_textgrid",
    "shift_annotations",
]

NONE_LABEL = "none"
# A grid instant this close to an event boundary counts as on it (cf. segment.py).


def shift_annotations(annotations: Annotations, offset_s: float) -> Annotations:
    """The same events with `offset_s` added to every onset (an error if one goes below 0)."""
    onset = annotations.onset_s + offset_s
    if len(onset) and onset.min() < -TIME_TOLERANCE_S:
        i = int(np.argmin(onset))
        raise DataError(
            f"{annotations.source}: the {annotations.label[i]} event at "
            f"{annotations.onset_s[i]:.3f} s falls at {onset[i]:.3f} s after the offset "
            f"{offset_s:+.3f} s, before the recording starts. Is the clock offset right?"
        )
    return Annotations(onset_s=np.maximum(onset, 0.0), duration_s=annotations.duration_s,
                       label=annotations.label, extra=annotations.extra,
                       source=annotations.source, first_row=annotations.first_row)


def _load_textgrid(path: Path) -> Any:
    pympi = import_pympi()
    if not path.is_file():
        raise DatasetFormatError(f"{path}: file not found.")
    try:
        return pympi.Praat.TextGrid(str(path))
    except Exception as exc:  # pympi raises bare Exceptions for malformed files
        raise DatasetFormatError(f"{path}: not a readable TextGrid ({exc}).") from None


def list_textgrid_tiers(path: str | Path) -> tuple[str, ...]:
    """Names of the tiers of a Praat TextGrid, in file order."""
    return tuple(t.name for t in _load_textgrid(Path(path)).get_tiers())


def read_textgrid(
    path: str | Path,
    tier: str,
    *,
    label_map: Mapping[str, str] | None = None,
    ignore_unknown: bool = False,
    offset_s: float = 0.0,
) -> Annotations:
    """Read one interval tier of a Praat TextGrid (empty intervals dropped).

    Parameters
    ----------
    path : str or Path
    tier : str
        Tier name; an unknown name is an error listing the tiers.
    label_map, ignore_unknown, offset_s
        As in `annotations_from_values`.
    """
    path = Path(path)
    grid = _load_textgrid(path)
    tiers = {t.name: t for t in grid.get_tiers()}
    if tier not in tiers:
        raise DataError(f"{path}: no tier named '{tier}'. Tiers: {sorted(tiers)}.")
    chosen = tiers[tier]
    if chosen.tier_type != "IntervalTier":
        raise DataError(f"{path}: tier '{tier}' is a {chosen.tier_type}; turn events need an "
                        "IntervalTier (onset and end).")
    intervals = list(chosen.get_intervals(sort=True))
    return annotations_from_values(
        [i[0] for i in intervals], [i[1] for i in intervals], [i[2] for i in intervals],
        label_map=label_map, ignore_unknown=ignore_unknown, offset_s=offset_s,
        source=f"{path} (tier '{tier}')",
    )


def read_annotation_tsv(
    path: str | Path,
    *,
    label_map: Mapping[str, str] | None = None,
    ignore_unknown: bool = False,
    offset_s: float = 0.0,
    label_column: str = "trial_type",
) -> Annotations:
    """Read a BIDS events.tsv (onset, duration, and a label column), mapping its labels.

    With the default mapping and label column this is `cttm.data.tables.read_events_tsv`
    (extra columns kept); otherwise the label column's values go through `label_map`.
    """
    path = Path(path)
    if label_map is None and label_column == "trial_type" and not ignore_unknown:
        return shift_annotations(read_events_tsv(path), offset_s) if offset_s else \
            read_events_tsv(path)
    try:
        frame = pd.read_csv(path, sep="\t", dtype=str, keep_default_na=False)
    except FileNotFoundError:
        raise DatasetFormatError(f"{path}: file not found.") from None
    except Exception as exc:
        raise DatasetFormatError(f"{path}: not a readable TSV file ({exc}).") from None
    missing = [c for c in ("onset", "duration", label_column) if c not in frame.columns]
    if missing:
        raise DatasetFormatError(f"{path}: missing column(s) {missing}.")
    numbers = {}
    for col in ("onset", "duration"):
        numeric = pd.to_numeric(frame[col], errors="coerce")
        if numeric.isna().any():
            row = int(np.flatnonzero(numeric.isna().to_numpy())[0])
            raise DatasetFormatError(f"{path}: row {row + 2}, column '{col}': cannot parse "
                                     f"{frame[col].iloc[row]!r} as seconds.")
        numbers[col] = numeric.to_numpy(dtype=np.float64)
    return annotations_from_values(
        numbers["onset"], numbers["onset"] + numbers["duration"], frame[label_column].tolist(),
        label_map=label_map, ignore_unknown=ignore_unknown, offset_s=offset_s,
        source=str(path),
    )


def read_annotations(
    path: str | Path,
    *,
    tier: str | None = None,
    label_map: Mapping[str, str] | None = None,
    ignore_unknown: bool = False,
    offset_s: float = 0.0,
) -> Annotations:
    """Read an annotation file by its suffix: ``.eaf`` (ELAN), ``.TextGrid``, ``.tsv``.

    ELAN and TextGrid files need `tier`; ``offset_s`` maps annotation time to recording
    time (recording = annotation + offset_s).
    """
    path = Path(path)
    suffix = path.suffix.lower()
    if suffix in (".eaf", ".textgrid") and tier is None:
        raise ConfigError(f"{path}: name the annotation tier to read (tier=...).")
    if suffix == ".eaf":
        return read_eaf(path, tier, label_map=label_map, ignore_unknown=ignore_unknown,
                        offset_s=offset_s)
    if suffix == ".textgrid":
        return read_textgrid(path, tier, label_map=label_map, ignore_unknown=ignore_unknown,
                             offset_s=offset_s)
    if suffix == ".tsv":
        return read_annotation_tsv(path, label_map=label_map, ignore_unknown=ignore_unknown,
                                   offset_s=offset_s)
    raise DataError(f"{path}: unknown annotation format '{path.suffix}'; expected .eaf, "
                    ".TextGrid or .tsv.")


def label_grid(annotations: Annotations, duration_s: float, rate_hz: float = 20.0
               ) -> np.ndarray:
    """Per-sample class on a grid t_i = i / rate_hz over [0, duration_s): give/keep/none.

    A sample belongs to an event when onset ≤ t_i < onset + duration (the segmentation
    rule). Overlapping events are an error naming both.

    Examples
    --------
    >>> from cttm.data.segment import Annotations
    >>> a = Annotations(np.array([0.1]), np.array([0.1]), np.array(["give"]))
    >>> label_grid(a, 0.3, rate_hz=20).tolist()
    ['none', 'none', 'give', 'give', 'none', 'none']
    """
    if not (math.isfinite(duration_s) and duration_s > 0):
        raise ConfigError(f"The 'duration_s' parameter must be positive. Got {duration_s}.")
    if not (math.isfinite(rate_hz) and rate_hz > 0):
        raise ConfigError(f"The 'rate_hz' parameter must be positive. Got {rate_hz}.")
    n = math.ceil(duration_s * rate_hz - 1e-9)
    out = np.full(n, NONE_LABEL, dtype=object)
    owner = np.full(n, -1, dtype=np.int64)
    for i in np.argsort(annotations.onset_s, kind="stable"):
        start = math.ceil((annotations.onset_s[i] - TIME_TOLERANCE_S) * rate_hz)
        stop = math.ceil((annotations.onset_s[i] + annotations.duration_s[i]
                          - TIME_TOLERANCE_S) * rate_hz)
        start, stop = max(start, 0), min(stop, n)
        if stop <= start:
            continue
        clash = owner[start:stop][owner[start:stop] >= 0]
        if clash.size:
            j = int(clash[0])
            raise DataError(
                f"{annotations.source}: the {annotations.label[i]} event at "
                f"{annotations.onset_s[i]:.3f} s overlaps the {annotations.label[j]} event at "
                f"{annotations.onset_s[j]:.3f} s."
            )
        out[start:stop] = annotations.label[i]
        owner[start:stop] = i
    return out.astype(str)


def agreement(a: Annotations, b: Annotations, duration_s: float, rate: float = 20.0) -> float:
    """Cohen's κ between two annotators' tiers on a `rate` Hz grid (classes give/keep/none).

    Parameters
    ----------
    a, b : Annotations
        The two annotators' events, in the same (recording) time.
    duration_s : float
        Length of the annotated span, from time 0 (s).
    rate : float
        Grid rate in Hz (20 Hz: the recordings' rate, docs/methods.md §1; the paper reports
        κ = 0.95 between its two annotators).

    Returns
    -------
    float
        κ = (p_o − p_e) / (1 − p_e) from `sklearn.metrics.cohen_kappa_score`; 1.0 when the
        two grids are identical (κ is otherwise undefined when both use one class only).

    Examples
    --------
    >>> a = Annotations(np.array([0.0, 1.0]), np.array([0.5, 0.5]), np.array(["give", "keep"]))
    >>> round(agreement(a, a, 2.0), 3)
    1.0
    """
    from sklearn.metrics import cohen_kappa_score

    grid_a = label_grid(a, duration_s, rate)
    grid_b = label_grid(b, duration_s, rate)
    if np.array_equal(grid_a, grid_b):
        return 1.0
    return float(cohen_kappa_score(grid_a, grid_b, labels=["give", "keep", NONE_LABEL]))
