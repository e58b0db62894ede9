"""Convert a manifest of recorded sessions (XDF + annotation file + ids + clock offset) into
the dataset folder layout of `cttm.data.tables`, checking each session on the way.

A manifest is TOML or CSV. TOML::

    name = "or-study"            # dataset name (default: the manifest's file stem)
    sample_rate_hz = 20.0        # common grid rate (default 20)
    streams = ["EMG", "IMU"]     # default stream names/types for every session
    tier = "turns"               # default ELAN/TextGrid tier
    marker_duration_s = 1.0      # duration of bare give/keep XDF markers (optional)
    [label_map]                  # annotation value -> give/keep (default identity)
    request = "give"
    operate = "keep"

    [[sessions]]
    xdf = "S01/run1.xdf"         # paths relative to the manifest
    annotations = "S01/run1.eaf" # optional: without it, the XDF's marker streams are used
    subject = "S01"
    trial = 1
    offset_s = -2.5              # recording time = annotation time + offset_s (default 0)
    streams = ["EMG"]            # optional per-session override
    tier = "coder1"              # optional per-session override
    video = "S01/run1.mp4"       # optional: the session's video, for `cttm study`
    video_offset_s = 0.0         # recording time = video time + video_offset_s (default 0)

CSV: one row per session with columns ``xdf, annotations, subject, trial, offset_s,
streams`` (``streams`` separated by ``;``) and optionally ``tier``, ``video`` and
``video_offset_s``; empty cells take the defaults. A session's video is named in the
dataset folder's manifest (`cttm.data.tables`) for the observer study to show.

Errors name the session (row) and say what is wrong: unknown streams, no labelled events,
events outside the recording, or a clock offset that puts every event outside it
(mismatched clocks).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from cttm.config import TIME_TOLERANCE_S
from cttm.data.annotations import read_annotations, shift_annotations
from cttm.data.segment import Annotations, Recording
from cttm.data.tables import read_toml, save_dataset
from cttm.data.xdf import read_xdf
from cttm.exceptions import CTTMError, DataError, DatasetFormatError

__all__ = ["ImportSummary", "Manifest", "Session", "import_manifest", "read_manifest"]



@dataclass(frozen=True)
class Session:
    """One row of a manifest; paths already resolved against the manifest's folder."""

    xdf: Path
    subject: str
    trial: Any
    annotations: Path | None = None
    offset_s: float = 0.0
    streams: tuple[str, ...] | None = None
    tier: str | None = None
    where: str = "session"
    video: Path | None = None
    video_offset_s: float = 0.0


@dataclass(frozen=True)
class Manifest:
    """A parsed manifest: dataset-wide settings and the sessions."""

    path: Path
    name: str
    sessions: tuple[Session, ...]
    sample_rate_hz: float = 20.0
    label_map: Mapping[str, str] | None = None
    marker_duration_s: float | None = None


@dataclass(frozen=True, eq=False)
class ImportSummary:
    """What `import_manifest` wrote: the folder and one row per session."""

    path: Path
    name: str
    channel_names: tuple[str, ...]
    sample_rate_hz: float
    sessions: pd.DataFrame  # subject, trial, duration_s, give, keep, gaps
    messages: tuple[str, ...] = field(default_factory=tuple)

    @property
    def n_events(self) -> int:
        return int(self.sessions["give"].sum() + self.sessions["keep"].sum())


def _cell(value: Any) -> str | None:
    if value is None or (isinstance(value, float) and math.isnan(value)):
        return None
    text = str(value).strip()
    return text or None


def _session(entry: Any, root: Path, defaults: Mapping[str, Any], where: str) -> Session:
    if not isinstance(entry, Mapping):
        raise DatasetFormatError(f"{where}: each session must be a table with xdf, subject, "
                                 f"... ([[sessions]]). Got {entry!r}.")
    xdf = _cell(entry.get("xdf"))
    if xdf is None:
        raise DatasetFormatError(f"{where}: no 'xdf' file given.")
    subject = _cell(entry.get("subject"))
    if subject is None:
        raise DatasetFormatError(f"{where}: no 'subject' given.")
    trial_text = _cell(entry.get("trial")) or "1"
    trial: Any = int(trial_text) if trial_text.lstrip("-").isdigit() else trial_text
    offset_text = _cell(entry.get("offset_s"))
    try:
        offset = float(offset_text) if offset_text is not None else 0.0
    except ValueError:
        raise DatasetFormatError(f"{where}: offset_s {offset_text!r} is not a number of "
                                 "seconds.") from None
    if not math.isfinite(offset):
        raise DatasetFormatError(f"{where}: offset_s must be finite. Got {offset}.")
    streams = entry.get("streams", defaults.get("streams"))
    if isinstance(streams, str):
        streams = [s.strip() for s in streams.split(";") if s.strip()] or None
    elif isinstance(streams, list):
        streams = [str(s) for s in streams]
    elif streams is not None and not (isinstance(streams, float) and math.isnan(streams)):
        raise DatasetFormatError(f"{where}: streams must be a list of stream names or types. "
                                 f"Got {streams!r}.")
    else:
        streams = defaults.get("streams")
    annotations = _cell(entry.get("annotations"))
    video = _cell(entry.get("video"))
    if video is not None and not (root / video).is_file():
        raise DatasetFormatError(f"{where}: video {video!r} not found ({root / video}).")
    video_offset_text = _cell(entry.get("video_offset_s"))
    try:
        video_offset = float(video_offset_text) if video_offset_text is not None else 0.0
    except ValueError:
        raise DatasetFormatError(f"{where}: video_offset_s {video_offset_text!r} is not a "
                                 "number of seconds.") from None
    if not math.isfinite(video_offset):
        raise DatasetFormatError(f"{where}: video_offset_s must be finite. Got "
                                 f"{video_offset}.")
    return Session(
        xdf=root / xdf,
        subject=subject,
        trial=trial,
        annotations=root / annotations if annotations else None,
        offset_s=offset,
        streams=tuple(streams) if streams else None,
        tier=_cell(entry.get("tier")) or _cell(defaults.get("tier")),
        where=where,
        video=root / video if video else None,
        video_offset_s=video_offset,
    )


def read_manifest(path: str | Path) -> Manifest:
    """Parse a TOML or CSV manifest (module docstring); relative paths resolve to its folder."""
    path = Path(path)
    if not path.is_file():
        raise DatasetFormatError(f"{path}: manifest not found.")
    root = path.parent
    if path.suffix.lower() == ".toml":
        meta = read_toml(path)
        rows = meta.get("sessions")
        if not isinstance(rows, list) or not rows:
            raise DatasetFormatError(f"{path}: no [[sessions]] listed.")
        defaults = meta
        wheres = [f"{path} [[sessions]] #{i + 1}" for i in range(len(rows))]
    elif path.suffix.lower() == ".csv":
        try:
            frame = pd.read_csv(path, dtype=str, keep_default_na=False)
        except Exception as exc:
            raise DatasetFormatError(f"{path}: not a readable CSV file ({exc}).") from None
        missing = [c for c in ("xdf", "subject") if c not in frame.columns]
        if missing:
            raise DatasetFormatError(f"{path}: missing column(s) {missing}; a manifest needs "
                                     "xdf, annotations, subject, trial, offset_s, streams.")
        if frame.empty:
            raise DatasetFormatError(f"{path}: lists no sessions.")
        rows = frame.to_dict("records")
        meta, defaults = {}, {}
        wheres = [f"{path} row {i + 2}" for i in range(len(rows))]
    else:
        raise DatasetFormatError(f"{path}: a manifest is .toml or .csv.")
    sessions = tuple(_session(r, root, defaults, w) for r, w in zip(rows, wheres, strict=True))
    seen: dict[Path, str] = {}
    for s in sessions:
        # One recording under two sessions (say, two subjects) would put the same events in
        # two leave-one-subject-out groups: a leak.
        key = Path(s.xdf).resolve()
        if key in seen:
            raise DatasetFormatError(f"{s.where}: xdf {str(s.xdf)!r} is already listed by "
                                     f"{seen[key]}; each recording may appear once.")
        seen[key] = s.where
    rate = _number(meta, "sample_rate_hz", 20.0, path)
    if not rate > 0:
        raise DatasetFormatError(f"{path}: sample_rate_hz must be positive. Got {rate}.")
    label_map = meta.get("label_map")
    if label_map is not None and not isinstance(label_map, dict):
        raise DatasetFormatError(f"{path}: label_map must be a table of value = label.")
    duration = _number(meta, "marker_duration_s", None, path)
    if duration is not None and not duration > 0:
        raise DatasetFormatError(f"{path}: marker_duration_s must be positive. Got {duration}.")
    return Manifest(path=path, name=str(meta.get("name", path.stem)), sessions=sessions,
                    sample_rate_hz=rate, label_map=label_map, marker_duration_s=duration)


def _number(meta: Mapping[str, Any], key: str, default: float | None, path: Path) -> Any:
    value = meta.get(key, default)
    if value is None:
        return None
    if isinstance(value, bool) or not isinstance(value, int | float) or \
            not math.isfinite(value):
        raise DatasetFormatError(f"{path}: {key} must be a finite number. Got {value!r}.")
    return float(value)


def _check_events(session: Session, recording: Recording, ann: Annotations,
                  offset_s: float) -> Annotations:
    """Move annotations to recording time; mismatched clocks and outside events are errors."""
    where = f"{session.where} (subject '{session.subject}', trial {session.trial})"
    if len(ann) == 0:
        raise DataError(f"{where}: no give/keep events found (missing labels? check the tier, "
                        "the label_map, or the XDF marker stream).")
    start = recording.start_time_s
    end = start + recording.duration_s
    onset = ann.onset_s + offset_s
    stop = onset + ann.duration_s
    outside = (onset < start - TIME_TOLERANCE_S) | (stop > end + TIME_TOLERANCE_S)
    if outside.all():
        raise DataError(
            f"{where}: all {len(ann)} events ({onset.min():.3f}–{stop.max():.3f} s in recording "
            f"time with offset_s = {offset_s:+.3f}) lie outside the recording "
            f"({start:.3f}–{end:.3f} s): the clocks do not match. Check offset_s (recording = "
            "annotation time + offset_s; seconds, not milliseconds) or use a sync marker."
        )
    if outside.any():
        i = int(np.flatnonzero(outside)[0])
        raise DataError(
            f"{where}: {int(outside.sum())} of {len(ann)} events lie outside the recording "
            f"({start:.3f}–{end:.3f} s), the first a {ann.label[i]} event at {onset[i]:.3f}–"
            f"{stop[i]:.3f} s."
        )
    return shift_annotations(ann, offset_s) if offset_s else ann


def import_manifest(
    manifest: str | Path | Manifest,
    out: str | Path,
    *,
    signal_format: str = "parquet",
    progress: Callable[[int, int], None] | None = None,
    on_truncated: str = "raise",
) -> ImportSummary:
    """Read every session of a manifest and write the dataset folder `out`.

    Parameters
    ----------
    manifest : path or Manifest
    out : path
        Dataset folder to write (`cttm.data.tables.save_dataset` layout).
    signal_format : {"parquet", "csv"}
    progress : callable(done, total), optional
    on_truncated : {"raise", "warn"}
        A truncated XDF file is an error, or is imported up to its cut (a message says so);
        see `cttm.data.xdf.read_xdf`.

    Returns
    -------
    ImportSummary
    """
    man = manifest if isinstance(manifest, Manifest) else read_manifest(manifest)
    recordings, tables, rows, messages = [], [], [], []
    for k, session in enumerate(man.sessions):
        try:
            rec, markers, report = read_xdf(
                session.xdf, session.streams, sample_rate_hz=man.sample_rate_hz,
                subject=session.subject, trial=session.trial, label_map=man.label_map,
                marker_duration_s=man.marker_duration_s, on_truncated=on_truncated,
            )
            if session.annotations is not None:
                ann = read_annotations(session.annotations, tier=session.tier,
                                       label_map=man.label_map)
                offset = session.offset_s
            elif markers is not None:
                ann, offset = markers, session.offset_s
            else:
                raise DataError("no annotation file given and no marker stream selected, so "
                                "there are no labels; add 'annotations' or select the marker "
                                "stream.")
            ann = _check_events(session, rec, ann, offset)
        except CTTMError as exc:
            text = str(exc)
            prefix = "" if text.startswith(session.where) else f"{session.where}: "
            raise type(exc)(prefix + text) from None
        if recordings and rec.channel_names != recordings[0].channel_names:
            first = recordings[0].channel_names
            raise DataError(
                f"{session.where}: channels differ from the first session's (missing "
                f"{sorted(set(first) - set(rec.channel_names))}, extra "
                f"{sorted(set(rec.channel_names) - set(first))}); select the same streams."
            )
        recordings.append(rec)
        tables.append(ann)
        messages += [f"{session.where}: {m}" for m in report.messages]
        rows.append({"subject": rec.subject, "trial": rec.trial,
                     "duration_s": round(rec.duration_s, 3),
                     "give": int(np.sum(ann.label == "give")),
                     "keep": int(np.sum(ann.label == "keep")), "gaps": len(report.gaps)})
        if progress is not None:
            progress(k + 1, len(man.sessions))
    keys = [(r.subject, str(r.trial)) for r in recordings]
    dup = sorted({k for k in keys if keys.count(k) > 1})
    if dup:
        raise DataError(f"{man.path}: subject/trial pairs listed twice: {dup}.")
    videos = [None if s.video is None else (s.video, s.video_offset_s) for s in man.sessions]
    path = save_dataset(out, recordings, tables, name=man.name, signal_format=signal_format,
                        videos=videos if any(v is not None for v in videos) else None)
    return ImportSummary(path=path, name=man.name, channel_names=recordings[0].channel_names,
                         sample_rate_hz=man.sample_rate_hz, sessions=pd.DataFrame(rows),
                         messages=tuple(messages))

