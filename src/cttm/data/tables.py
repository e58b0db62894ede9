"""The on-disk dataset layout: `dataset.toml` + per trial signals (Parquet or CSV) and a
BIDS-style `events.tsv`.

Layout::

    DATASET/
      dataset.toml                  name, sample_rate_hz, channels, units, subjects, trials
      sub-<subject>/trial-<trial>/
        signals.parquet             a `time` column (s) then one float column per channel
                                    (or signals.csv with the same columns)
        events.tsv                  onset (s), duration (s), trial_type (give|keep),
                                    then any extra per-event columns

`dataset.toml` lists each trial as a `[[trials]]` table with `subject`, `trial` and `path`
(relative to the dataset folder), and optionally `video` (a video of the trial, relative to
the dataset folder) with `video_offset_s` (recording time = video time + offset), which the
observer study (`cttm.study`) shows. Signals are float64 and round-trip exactly; every bad
file fails with its path and the row at fault.
"""

from __future__ import annotations

import math
import os
import posixpath
import tomllib
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path, PurePosixPath, PureWindowsPath
from typing import Any

import numpy as np
import pandas as pd

from cttm.config import MAX_EVENT_SAMPLES
from cttm.data.events import EventSet
from cttm.data.segment import Annotations, Recording, SegmentReport, segment_many
from cttm.exceptions import ConfigError, DataError, DatasetFormatError

__all__ = ["TABLE_SUFFIXES", "LoadedDataset", "load_dataset", "read_events_table",
           "read_events_tsv", "read_signals", "read_toml", "save_dataset", "signals_columns"]

# Times in a signals file may differ from the nominal grid by this fraction of a period
# (float text round-off); a larger deviation is a wrong sample rate or a gap.
_GRID_TOLERANCE = 1e-3
# A finite value this large squares past float64's range (≈1.8e308) in the z-score's
# variance once a few thousand frames are summed, which would zero its channel in every
# event; no physical signal in any unit comes near it, so it is refused as corrupt.
MAX_ABS_SIGNAL = 1e150


@dataclass(frozen=True, eq=False)
class LoadedDataset:
    """A dataset read from disk: its trials, their annotations and the segmented events."""

    name: str
    path: Path
    recordings: tuple[Recording, ...]
    annotations: tuple[Annotations, ...]
    units: tuple[str, ...]
    max_samples: int | None = MAX_EVENT_SAMPLES
    nan_policy: str = "raise"

    def segment(self) -> tuple[EventSet, SegmentReport]:
        return segment_many(list(zip(self.recordings, self.annotations, strict=True)),
                            max_samples=self.max_samples, nan_policy=self.nan_policy)

    @property
    def events(self) -> EventSet:
        return self.segment()[0]


def _toml_str(value: str) -> str:
    return '"' + str(value).replace("\\", "\\\\").replace('"', '\\"') + '"'


def save_dataset(
    path: str | Path,
    recordings: Sequence[Recording],
    annotations: Sequence[Annotations],
    *,
    name: str = "dataset",
    units: Sequence[str] | None = None,
    signal_format: str = "parquet",
    progress: Callable[[int, int], None] | None = None,
    videos: Sequence[tuple[str | Path, float] | None] | None = None,
) -> Path:
    """Write recordings and annotations in the dataset layout; returns the folder.

    `videos` gives, per recording, None or (video file, offset s: recording time = video
    time + offset); the manifest names each file relative to the folder.
    """
    if signal_format not in ("parquet", "csv"):
        raise ConfigError(f"signal_format must be 'parquet' or 'csv'. Got {signal_format!r}.")
    if len(recordings) != len(annotations) or not recordings:
        raise DataError("save_dataset needs one annotation table per recording (and at least one).")
    root = Path(path)
    root.mkdir(parents=True, exist_ok=True)
    first = recordings[0]
    for rec in recordings[1:]:
        if rec.channel_names != first.channel_names or rec.sample_rate_hz != first.sample_rate_hz:
            raise DataError(f"{rec.name} differs from {first.name} in channels or sample rate.")
    units = tuple(units) if units is not None else ("",) * len(first.channel_names)
    if len(units) != len(first.channel_names):
        raise DataError(f"{len(units)} units given for {len(first.channel_names)} channels.")
    if videos is not None and len(videos) != len(recordings):
        raise DataError(f"{len(videos)} videos given for {len(recordings)} recordings (None "
                        "where a recording has none).")
    subjects = sorted({r.subject for r in recordings})
    lines = [
        f"name = {_toml_str(name)}",
        f"sample_rate_hz = {float(first.sample_rate_hz)!r}",
        "channels = [" + ", ".join(_toml_str(c) for c in first.channel_names) + "]",
        "units = [" + ", ".join(_toml_str(u) for u in units) + "]",
        "subjects = [" + ", ".join(_toml_str(s) for s in subjects) + "]",
        "",
    ]
    for i, (rec, ann) in enumerate(zip(recordings, annotations, strict=True)):
        rel = Path(f"sub-{rec.subject}") / f"trial-{rec.trial}"
        folder = root / rel
        folder.mkdir(parents=True, exist_ok=True)
        frame = pd.DataFrame(rec.signals, columns=list(rec.channel_names))
        frame.insert(0, "time", rec.times_s)
        if signal_format == "parquet":
            frame.to_parquet(folder / "signals.parquet", index=False)
        else:
            # 17 significant digits make float64 round-trip exactly through text.
            frame.to_csv(folder / "signals.csv", index=False, float_format="%.17g")
        ann.to_frame().to_csv(folder / "events.tsv", sep="\t", index=False,
                              float_format="%.17g")
        lines += [
            "[[trials]]",
            f"subject = {_toml_str(rec.subject)}",
            f"trial = {_toml_str(str(rec.trial))}",
            f"path = {_toml_str(rel.as_posix())}",
        ]
        if videos is not None and videos[i] is not None:
            video, offset = videos[i]
            where = Path(os.path.relpath(Path(video).resolve(), root.resolve())).as_posix()
            lines += [f"video = {_toml_str(where)}",
                      f"video_offset_s = {float(offset)!r}"]
        lines += [""]
        if progress is not None:
            progress(i + 1, len(recordings))
    (root / "dataset.toml").write_text("\n".join(lines), encoding="utf-8")
    return root


def read_signals(path: Path, channels: Sequence[str], sample_rate_hz: float) -> tuple[
        np.ndarray, float]:
    """Read one signals file; returns (signals (T, M), start time s). Errors name file and row."""
    if path.suffix == ".parquet":
        try:
            frame = pd.read_parquet(path)
        except Exception as exc:  # pyarrow raises several types for a corrupt file
            raise DatasetFormatError(f"{path}: not a readable Parquet file ({exc}).") from None
    else:
        try:
            frame = pd.read_csv(path, dtype=str, keep_default_na=False)
        except Exception as exc:
            raise DatasetFormatError(f"{path}: not a readable CSV file ({exc}).") from None
    columns = [str(c) for c in frame.columns]
    if not columns or columns[0] != "time":
        raise DatasetFormatError(f"{path}: the first column must be 'time'. Got {columns[:1]}.")
    missing = [c for c in channels if c not in columns]
    extra = [c for c in columns[1:] if c not in channels]
    if missing or extra:
        raise DatasetFormatError(
            f"{path}: columns do not match dataset.toml's channels "
            f"(missing {missing}, unexpected {extra})."
        )
    values = np.empty((len(frame), len(channels) + 1))
    for j, col in enumerate(["time", *channels]):
        series = frame[col]
        if pd.api.types.is_numeric_dtype(series):
            values[:, j] = series.to_numpy(dtype=np.float64)
            continue
        if not (pd.api.types.is_string_dtype(series) or series.dtype == object):
            raise DatasetFormatError(
                f"{path}: column '{col}' holds {series.dtype} values, not numbers."
            )
        numeric = pd.to_numeric(series, errors="coerce").to_numpy(dtype=np.float64)
        raw = series.astype(str).str.strip().str.lower()
        # Explicit "nan"/"inf" text is data (validated later); anything else unparsable is not.
        bad = np.isnan(numeric) & ~raw.isin(["nan", "inf", "-inf", "+inf"]).to_numpy()
        if bad.any():
            row = int(np.flatnonzero(bad)[0])
            shown = series.iloc[row]
            what = "is empty" if str(shown).strip() == "" else f"cannot parse {shown!r} as a number"
            raise DatasetFormatError(f"{path}: row {row + 2}, column '{col}': {what}.")
        values[:, j] = numeric
    if len(frame) == 0:
        raise DatasetFormatError(f"{path}: holds no samples.")
    huge = np.isfinite(values[:, 1:]) & (np.abs(values[:, 1:]) >= MAX_ABS_SIGNAL)
    if huge.any():
        row, j = (int(v) for v in np.argwhere(huge)[0])
        raise DatasetFormatError(
            f"{path}: row {row + 2}, column '{channels[j]}': value {values[row, j + 1]:.6g} is "
            f"too large (|x| >= {MAX_ABS_SIGNAL:g} overflows the z-score's float64 statistics); "
            "is the file corrupt or in the wrong unit?"
        )
    times = values[:, 0]
    if not np.all(np.isfinite(times)):
        row = int(np.flatnonzero(~np.isfinite(times))[0])
        raise DatasetFormatError(f"{path}: row {row + 2}: time is not a finite number.")
    if times[0] < 0:
        raise DatasetFormatError(f"{path}: row 2: negative time {times[0]}.")
    steps = np.diff(times)
    if np.any(steps <= 0):
        row = int(np.flatnonzero(steps <= 0)[0]) + 1
        raise DatasetFormatError(
            f"{path}: row {row + 2}: time {times[row]} does not increase (previous "
            f"{times[row - 1]}); times must be strictly increasing."
        )
    period = 1.0 / sample_rate_hz
    deviation = np.abs(times - (times[0] + np.arange(times.size) * period))
    if np.any(deviation > _GRID_TOLERANCE * period + 1e-9):
        row = int(np.flatnonzero(deviation > _GRID_TOLERANCE * period + 1e-9)[0])
        measured = 1.0 / float(np.median(steps)) if steps.size else float("nan")
        raise DatasetFormatError(
            f"{path}: row {row + 2}: time {times[row]} is off the {sample_rate_hz:g} Hz grid "
            f"(median rate in the file {measured:.4g} Hz). Is the sample rate in dataset.toml "
            "right, or is there a gap?"
        )
    return values[:, 1:], float(times[0])


def read_events_tsv(path: Path) -> Annotations:
    """Read a BIDS-style events.tsv (onset, duration, trial_type, extra columns)."""
    try:
        frame = pd.read_csv(path, sep="\t", dtype=str, keep_default_na=False)
    except FileNotFoundError:
        raise DatasetFormatError(f"{path}: file not found.") from None
    except Exception as exc:
        raise DatasetFormatError(f"{path}: not a readable TSV file ({exc}).") from None
    missing = [c for c in ("onset", "duration", "trial_type") if c not in frame.columns]
    if missing:
        raise DatasetFormatError(
            f"{path}: missing column(s) {missing}; events.tsv needs onset, duration, trial_type."
        )
    for col in ("onset", "duration"):
        numeric = pd.to_numeric(frame[col], errors="coerce")
        if numeric.isna().any():
            row = int(np.flatnonzero(numeric.isna().to_numpy())[0])
            raise DatasetFormatError(
                f"{path}: row {row + 2}, column '{col}': cannot parse {frame[col].iloc[row]!r} "
                "as seconds."
            )
        frame[col] = numeric.astype(np.float64)
    bad = ~frame["trial_type"].isin(["give", "keep"])
    if bad.any():
        row = int(np.flatnonzero(bad.to_numpy())[0])
        raise DatasetFormatError(
            f"{path}: row {row + 2}: unknown trial_type {frame['trial_type'].iloc[row]!r}; "
            "expected 'give' or 'keep'."
        )
    for col in frame.columns:
        if col in ("onset", "duration", "trial_type"):
            continue
        numeric = pd.to_numeric(frame[col], errors="coerce")
        if not numeric.isna().any():
            as_int = numeric.astype(np.int64) if np.all(numeric == np.round(numeric)) and \
                frame[col].str.fullmatch(r"-?\d+").all() else numeric
            frame[col] = as_int
    try:
        return Annotations.from_frame(frame, source=str(path), first_row=2)
    except DataError as exc:
        raise DatasetFormatError(str(exc)) from None


_TOML_TYPES = {bool: "true/false", int: "an integer", float: "a number", str: "a string",
               list: "a list", dict: "a table"}


def _field(meta: dict[str, Any], key: str, kind: type | tuple[type, ...], where: Path) -> Any:
    if key not in meta:
        raise DatasetFormatError(f"{where}: missing key '{key}'.")
    value = meta[key]
    kinds = kind if isinstance(kind, tuple) else (kind,)
    # TOML's true/false arrive as bool, a subclass of int: never a number here.
    if not isinstance(value, kinds) or (isinstance(value, bool) and bool not in kinds):
        wanted = " or ".join(_TOML_TYPES.get(k, k.__name__) for k in kinds)
        raise DatasetFormatError(f"{where}: '{key}' must be {wanted}. Got {value!r} "
                                 f"({type(value).__name__}).")
    return value


def read_toml(path: Path) -> dict[str, Any]:
    """A TOML file as a dict; unreadable bytes and bad syntax are DatasetFormatErrors."""
    try:
        text = path.read_bytes().decode("utf-8")
    except UnicodeDecodeError as exc:
        raise DatasetFormatError(f"{path}: not UTF-8 text (byte 0x{exc.object[exc.start]:02x} "
                                 f"at offset {exc.start}); TOML files are UTF-8.") from None
    except OSError as exc:
        raise DatasetFormatError(f"{path}: cannot be read ({exc.strerror}).") from None
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise DatasetFormatError(f"{path}: invalid TOML ({exc}).") from None


def _trial_folder(text: str, where: Path) -> str:
    """A trial's path, normalised; it must be relative and stay inside the dataset folder."""
    if not text.strip():
        raise DatasetFormatError(f"{where}: 'path' is empty.")
    if PurePosixPath(text).is_absolute() or PureWindowsPath(text).is_absolute() or \
            PureWindowsPath(text).drive:
        raise DatasetFormatError(f"{where}: path {text!r} is absolute; trial paths are "
                                 "relative to the dataset folder.")
    normal = posixpath.normpath(text.replace("\\", "/"))
    if normal == ".." or normal.startswith("../") or normal == ".":
        raise DatasetFormatError(f"{where}: path {text!r} leaves the dataset folder; trial "
                                 "paths must lie inside it.")
    return normal


def load_dataset(
    path: str | Path,
    *,
    max_samples: int | None = MAX_EVENT_SAMPLES,
    nan_policy: str = "raise",
    progress: Callable[[int, int], None] | None = None,
) -> LoadedDataset:
    """Read a dataset folder written by `save_dataset` (or by hand in the same layout)."""
    root = Path(path)
    meta_path = root / "dataset.toml"
    if not meta_path.is_file():
        raise DatasetFormatError(
            f"{root}: no dataset.toml found; is this a cttm dataset folder?"
        )
    meta = read_toml(meta_path)
    name = str(meta.get("name", root.name))
    rate = float(_field(meta, "sample_rate_hz", (int, float), meta_path))
    if not (math.isfinite(rate) and rate > 0):
        raise DatasetFormatError(f"{meta_path}: sample_rate_hz must be positive. Got {rate}.")
    channel_list = _field(meta, "channels", list, meta_path)
    if not channel_list:
        raise DatasetFormatError(f"{meta_path}: 'channels' is empty; list the signal columns "
                                 "(every column of signals.* after 'time').")
    bad = [c for c in channel_list if not isinstance(c, str) or not c.strip()]
    if bad:
        raise DatasetFormatError(f"{meta_path}: 'channels' must hold non-empty names (strings). "
                                 f"Got {bad[0]!r}.")
    channels = [str(c) for c in channel_list]
    dup = sorted({c for c in channels if channels.count(c) > 1})
    if dup:
        raise DatasetFormatError(f"{meta_path}: 'channels' lists {dup} more than once.")
    unit_list = meta.get("units", [""] * len(channels))
    if not isinstance(unit_list, list):
        raise DatasetFormatError(f"{meta_path}: 'units' must be a list of strings. Got "
                                 f"{unit_list!r}.")
    units = tuple(str(u) for u in unit_list)
    if len(units) != len(channels):
        raise DatasetFormatError(
            f"{meta_path}: {len(units)} units for {len(channels)} channels."
        )
    trials = _field(meta, "trials", list, meta_path)
    if not trials:
        raise DatasetFormatError(f"{meta_path}: lists no trials.")
    recordings, annotations = [], []
    seen_paths: dict[str, int] = {}
    seen_ids: dict[tuple[str, str], int] = {}
    for i, entry in enumerate(trials):
        where = Path(f"{meta_path} [[trials]] #{i + 1}")
        if not isinstance(entry, dict):
            raise DatasetFormatError(f"{where}: each trial must be a table with subject, trial "
                                     f"and path ([[trials]]). Got {entry!r}.")
        subject = str(_field(entry, "subject", (str, int), where))
        trial = str(_field(entry, "trial", (str, int), where))
        rel = _trial_folder(str(_field(entry, "path", str, where)), where)
        # One recording in two entries (say, under two subjects) would put the same events
        # in two leave-one-subject-out groups: a leak.
        if rel in seen_paths:
            raise DatasetFormatError(f"{where}: path {rel!r} is already listed by [[trials]] "
                                     f"#{seen_paths[rel] + 1}; each trial folder may appear once.")
        if (subject, trial) in seen_ids:
            raise DatasetFormatError(f"{where}: subject '{subject}', trial {trial} is already "
                                     f"listed by [[trials]] #{seen_ids[subject, trial] + 1}.")
        seen_paths[rel] = i
        seen_ids[subject, trial] = i
        folder = root / rel
        candidates = [folder / "signals.parquet", folder / "signals.csv"]
        found = [c for c in candidates if c.is_file()]
        if not found:
            raise DatasetFormatError(
                f"{folder}: no signals.parquet or signals.csv for subject '{subject}', "
                f"trial {trial}."
            )
        signals, start = read_signals(found[0], channels, rate)
        events_path = folder / "events.tsv"
        if not events_path.is_file():
            raise DatasetFormatError(f"{events_path}: file not found.")
        ann = read_events_tsv(events_path)
        trial_id: Any = int(trial) if trial.isdigit() else trial
        rec = Recording(signals=signals, channel_names=tuple(channels), sample_rate_hz=rate,
                        subject=subject, trial=trial_id, start_time_s=start)
        end = start + rec.duration_s
        outside = (ann.onset_s < start - 1e-6) | (ann.onset_s + ann.duration_s > end + 1e-6)
        if outside.any():
            row = int(np.flatnonzero(outside)[0])
            raise DatasetFormatError(
                f"{events_path}: row {row + 2}: event {ann.onset_s[row]:.3f}–"
                f"{ann.onset_s[row] + ann.duration_s[row]:.3f} s lies outside the recording "
                f"({start:.3f}–{end:.3f} s in {found[0].name})."
            )
        recordings.append(rec)
        annotations.append(ann)
        if progress is not None:
            progress(i + 1, len(trials))
    return LoadedDataset(name=name, path=root, recordings=tuple(recordings),
                         annotations=tuple(annotations), units=units,
                         max_samples=max_samples, nan_policy=nan_policy)


# The suffixes of signal and event tables (`read_signals`, `read_events_table`).
TABLE_SUFFIXES = (".csv", ".tsv", ".parquet")


def read_events_table(path: Path) -> tuple[np.ndarray, np.ndarray, np.ndarray | None]:
    """onset, duration (s) and, when a trial_type column holds give/keep, the labels."""
    if not path.is_file():
        raise DatasetFormatError(f"{path}: no such events table.")
    try:
        if path.suffix == ".parquet":
            frame = pd.read_parquet(path)
        else:
            frame = pd.read_csv(path, sep="\t" if path.suffix == ".tsv" else ",", dtype=str,
                                keep_default_na=False)
    except Exception as exc:  # pandas/pyarrow raise many types for unreadable files
        raise DatasetFormatError(f"{path}: not a readable events table ({exc}).") from None
    missing = [c for c in ("onset", "duration") if c not in frame.columns]
    if missing:
        raise DatasetFormatError(f"{path}: missing column(s) {missing}; an events table needs "
                                 "onset and duration in seconds (trial_type is optional).")
    if len(frame) == 0:
        raise DatasetFormatError(f"{path}: holds no events.")
    values = {}
    for col in ("onset", "duration"):
        numeric = pd.to_numeric(frame[col], errors="coerce").to_numpy(dtype=np.float64)
        bad = ~np.isfinite(numeric) | (numeric < 0)
        if bad.any():
            row = int(np.flatnonzero(bad)[0])
            raise DatasetFormatError(f"{path}: row {row + 2}, column '{col}': "
                                     f"{frame[col].iloc[row]!r} is not a non-negative number "
                                     "of seconds.")
        values[col] = numeric
    labels = None
    if "trial_type" in frame.columns:
        kinds = frame["trial_type"].astype(str).str.strip()
        if kinds.isin(["give", "keep"]).all():
            labels = (kinds == "give").to_numpy().astype(np.int64)
    return values["onset"], values["duration"], labels


def signals_columns(path: Path) -> list[str]:
    """The channel columns of a signals table (its first column must be ``time``)."""
    try:
        if path.suffix == ".parquet":
            import pyarrow.parquet as pq

            columns = list(pq.read_schema(path).names)
        else:
            columns = list(pd.read_csv(path, sep="\t" if path.suffix == ".tsv" else ",",
                                       nrows=0).columns)
    except Exception as exc:  # pandas/pyarrow raise many types for unreadable files
        raise DatasetFormatError(f"{path}: not a readable signals table ({exc}).") from None
    if not columns or columns[0] != "time":
        raise DatasetFormatError(f"{path}: the first column must be 'time' (seconds). Got "
                                 f"{columns[:1]}.")
    return [str(c) for c in columns[1:]]
