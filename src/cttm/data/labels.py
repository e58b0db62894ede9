"""Annotation values → give/keep annotation tables: the mapping step of every reader.

Each annotation reader (`cttm.data.annotations` for TextGrid and events.tsv files,
`cttm.data.elan` for ELAN files) turns its intervals into (onset, end, value) triples and
hands them to `annotations_from_values`, which maps the values to "give"/"keep" and the
times from the annotation clock to recording time. `import_pympi` loads the optional
pympi-ling package both file readers use.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
import pandas as pd

from cttm.config import TIME_TOLERANCE_S
from cttm.data.segment import Annotations
from cttm.exceptions import ConfigError, DataError, OptionalDependencyError

__all__ = ["DEFAULT_LABEL_MAP", "annotations_from_values", "import_pympi"]

DEFAULT_LABEL_MAP: Mapping[str, str] = {"give": "give", "keep": "keep"}
# A time this close below 0 counts as 0 (cf. segment.py).


def import_pympi() -> Any:
    """The pympi-ling module, or an OptionalDependencyError with the install hint."""
    try:
        import pympi
    except ImportError:
        raise OptionalDependencyError(
            "Reading ELAN and TextGrid annotations needs pympi-ling: pip install 'cttm[elan]'"
        ) from None
    return pympi


def annotations_from_values(
    onsets_s: Sequence[float],
    ends_s: Sequence[float],
    values: Sequence[str],
    *,
    label_map: Mapping[str, str] | None = None,
    ignore_unknown: bool = False,
    offset_s: float = 0.0,
    source: str = "annotations",
) -> Annotations:
    """Map raw annotation values to give/keep and annotation times to recording times.

    Parameters
    ----------
    onsets_s, ends_s : sequence of float
        Interval bounds on the annotation clock (s).
    values : sequence of str
        Annotation text; empty (whitespace-only) values are dropped.
    label_map : mapping of str to {"give", "keep"}, optional
        Annotation value → label, matched exactly after stripping whitespace. Default:
        "give" → "give", "keep" → "keep".
    ignore_unknown : bool
        Drop values not in `label_map` instead of raising an error naming the value and
        its time.
    offset_s : float
        Recording time = annotation time + offset_s.
    source : str
        Named in error messages.

    Returns
    -------
    Annotations
        Sorted by onset; ``extra["value"]`` keeps the raw annotation text.

    Examples
    --------
    >>> ann = annotations_from_values([1.0, 2.0], [1.5, 3.0], ["req", "op"],
    ...                               label_map={"req": "give", "op": "keep"}, offset_s=0.5)
    >>> ann.onset_s.tolist(), ann.duration_s.tolist(), ann.label.tolist()
    ([1.5, 2.5], [0.5, 1.0], ['give', 'keep'])
    """
    mapping = dict(label_map) if label_map is not None else dict(DEFAULT_LABEL_MAP)
    bad = sorted({str(v) for v in mapping.values() if v not in ("give", "keep")})
    if bad:
        raise ConfigError(f"label_map values must be 'give' or 'keep'. Got {bad}.")
    if not math.isfinite(offset_s):
        raise ConfigError(f"The 'offset_s' parameter must be a finite number. Got {offset_s}.")
    rows = []
    for start, end, raw in zip(onsets_s, ends_s, values, strict=True):
        value = "" if raw is None else str(raw).strip()
        if not value:
            continue
        start, end = float(start), float(end)
        if value not in mapping:
            if ignore_unknown:
                continue
            known = ", ".join(repr(k) for k in mapping)
            raise DataError(
                f"{source}: unknown annotation value {value!r} at {start:.3f} s; the label "
                f"map knows {known}. Pass a label_map, or ignore_unknown=True to drop it."
            )
        if not (math.isfinite(start) and math.isfinite(end)) or end < start:
            raise DataError(f"{source}: the '{value}' interval {start}–{end} s is invalid.")
        onset = start + offset_s
        if onset < -TIME_TOLERANCE_S:
            raise DataError(
                f"{source}: the '{value}' annotation at {start:.3f} s falls at recording time "
                f"{onset:.3f} s (offset {offset_s:+.3f} s), before the recording starts. Is "
                "the clock offset right?"
            )
        rows.append((max(onset, 0.0), end - start, mapping[value], value))
    rows.sort(key=lambda r: r[0])
    return Annotations(
        onset_s=np.array([r[0] for r in rows], dtype=np.float64),
        duration_s=np.array([r[1] for r in rows], dtype=np.float64),
        label=np.array([r[2] for r in rows], dtype=str),
        extra=pd.DataFrame({"value": [r[3] for r in rows]}),
        source=source,
    )
