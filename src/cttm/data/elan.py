"""Read turn annotations from one tier of an ELAN ``.eaf`` file (via pympi-ling).

ELAN stores times in milliseconds on the video's clock; `read_eaf` converts them to
seconds and moves them to recording time, either by an explicit offset
(recording = video + offset_s) or by a sync event seen on both clocks: an annotation on a
sync tier (video time) and the recording time of the same event (e.g. a sync marker in
the XDF file, `XdfReport.marker_times_s`).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from cttm.data.labels import annotations_from_values, import_pympi
from cttm.data.segment import Annotations
from cttm.exceptions import ConfigError, DataError, DatasetFormatError

__all__ = ["list_tiers", "read_eaf", "sync_offset_s"]


def _load(path: Path) -> Any:
    pympi = import_pympi()
    if not path.is_file():
        raise DatasetFormatError(f"{path}: file not found.")
    try:
        return pympi.Elan.Eaf(str(path))
    except Exception as exc:  # pympi raises several types for a malformed file
        raise DatasetFormatError(f"{path}: not a readable ELAN file ({exc}).") from None


def _tier_data(eaf: Any, tier: str, path: Path) -> list[tuple]:
    names = list(eaf.get_tier_names())
    if tier not in names:
        raise DataError(f"{path}: no tier named '{tier}'. Tiers: {sorted(names)}.")
    try:
        return sorted(eaf.get_annotation_data_for_tier(tier), key=lambda a: a[0])
    except Exception as exc:  # reference tiers whose parents are broken, ...
        raise DatasetFormatError(f"{path}: cannot read tier '{tier}' ({exc}).") from None


def list_tiers(path: str | Path) -> tuple[str, ...]:
    """Names of the tiers of an ELAN file."""
    return tuple(_load(Path(path)).get_tier_names())


def sync_offset_s(path: str | Path, sync_tier: str, sync_time_s: float, *,
                  sync_value: str | None = None) -> float:
    """Offset (s) from video to recording time given by a sync event.

    Parameters
    ----------
    path : str or Path
        The ELAN file.
    sync_tier : str
        Tier holding the sync event; its first annotation (or the first whose value is
        `sync_value`) gives the event's video time (its start).
    sync_time_s : float
        Recording time (s) of the same event.

    Returns
    -------
    float
        offset_s such that recording time = video time + offset_s.
    """
    path = Path(path)
    data = _tier_data(_load(path), sync_tier, path)
    if sync_value is not None:
        data = [a for a in data if str(a[2]).strip() == sync_value]
    if not data:
        what = f" with value {sync_value!r}" if sync_value is not None else ""
        raise DataError(f"{path}: the sync tier '{sync_tier}' holds no annotation{what}.")
    return float(sync_time_s) - data[0][0] / 1000.0


def read_eaf(
    path: str | Path,
    tier: str,
    *,
    label_map: Mapping[str, str] | None = None,
    ignore_unknown: bool = False,
    offset_s: float = 0.0,
    sync_tier: str | None = None,
    sync_time_s: float | None = None,
    sync_value: str | None = None,
) -> Annotations:
    """Read one tier of an ELAN file as give/keep events in recording time.

    Parameters
    ----------
    path : str or Path
    tier : str
        Tier to read; an unknown name is an error listing the tiers.
    label_map : mapping of str to {"give", "keep"}, optional
        Annotation value → label (default: "give"/"keep" as themselves).
    ignore_unknown : bool
        Drop annotation values not in `label_map` instead of raising.
    offset_s : float
        Recording time = video time + offset_s. Not allowed together with a sync tier.
    sync_tier, sync_time_s, sync_value
        Derive the offset from a sync event instead (`sync_offset_s`).

    Returns
    -------
    Annotations
        Times in seconds (ELAN's milliseconds / 1000); ``extra["value"]`` keeps the text.
    """
    path = Path(path)
    if (sync_tier is None) != (sync_time_s is None):
        raise ConfigError("A sync needs both sync_tier (video side) and sync_time_s (recording "
                        "time of the same event).")
    if sync_tier is not None:
        if offset_s:
            raise ConfigError("Give either offset_s or a sync tier, not both.")
        offset_s = sync_offset_s(path, sync_tier, float(sync_time_s), sync_value=sync_value)
    if not math.isfinite(offset_s):
        raise ConfigError(f"The 'offset_s' parameter must be a finite number. Got {offset_s}.")
    data = _tier_data(_load(path), tier, path)
    return annotations_from_values(
        [a[0] / 1000.0 for a in data], [a[1] / 1000.0 for a in data], [a[2] for a in data],
        label_map=label_map, ignore_unknown=ignore_unknown, offset_s=offset_s,
        source=f"{path} (tier '{tier}')",
    )
