"""Read Lab Streaming Layer recordings (XDF files) into a Recording and an annotation table.

Streams are chosen by name or type (never by position: stream order differs between
files). Numeric streams are resampled onto one common grid (20 Hz by default, docs/methods.md
§1) by causal sample-and-hold; string marker streams become an annotation table. Gaps and
clock resets are reported in an `XdfReport`, never filled silently.

Accepted marker grammar (one marker string per sample; case-insensitive; whitespace
around parts ignored). ``LABEL`` is any key of the `label_map` (default ``give`` and
``keep``) and is mapped through it to "give" or "keep":

- ``LABEL_start`` ... ``LABEL_end`` (also ``LABEL-start`` / ``LABEL start``): one event
  from the start marker's time to the end marker's time. An end without a start, a start
  without an end, or a start before the previous event ended is an error naming the time.
- ``LABEL:DURATION_S`` (e.g. ``give:1.5``): one event of that duration in seconds.
- ``LABEL`` alone: one event of `marker_duration_s` seconds (an error if that is None).

Markers that match none of these forms (e.g. ``sync``, ``trial 3``) are not events; they
are listed in ``XdfReport.markers`` with their times (for sync markers) and counted in
``XdfReport.n_other_markers``.

A file cut short (a crashed recorder, an interrupted copy) still parses up to the cut, so
it is checked: a chunk pyxdf reports as corrupt, a stream without the footer its recorder
writes on close, or fewer samples than the footer counts make it "truncated", an error by
default (``on_truncated="warn"`` reads what is there and says so in the report).
"""

from __future__ import annotations

import logging
import math
import re
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from cttm.data.labels import DEFAULT_LABEL_MAP
from cttm.data.segment import Annotations, Recording
from cttm.exceptions import ConfigError, DataError, DatasetFormatError, OptionalDependencyError

__all__ = [
    "DEFAULT_LABEL_MAP",
    "Gap",
    "StreamInfo",
    "XdfReport",
    "list_streams",
    "markers_to_annotations",
    "read_xdf",
    "sample_and_hold",
]

# A sample within this many seconds after a grid instant counts as at that instant: the
# timestamps of an XDF file are float64 seconds since boot and a 20 Hz grid built by
# addition is off by ~1e-12 s.
_TIME_TOLERANCE_S = 1e-9
_MARKER_RE = re.compile(
    r"^\s*(?P<label>.+?)(?:\s*[_\- ]\s*(?P<edge>start|end)|\s*:\s*(?P<duration>[-+0-9.eE]+))?"
    r"\s*$",
    re.IGNORECASE,
)


def _pyxdf() -> Any:
    try:
        import pyxdf
    except ImportError:
        raise OptionalDependencyError(
            "Reading XDF needs pyxdf: pip install 'cttm[xdf]'"
        ) from None
    return pyxdf


@dataclass(frozen=True)
class StreamInfo:
    """One stream of an XDF file as its header describes it."""

    name: str
    type: str
    channel_count: int
    channel_format: str
    nominal_srate_hz: float
    n_samples: int
    channel_labels: tuple[str, ...]

    @property
    def is_marker(self) -> bool:
        return self.channel_format == "string"

    def __str__(self) -> str:
        rate = f"{self.nominal_srate_hz:g} Hz" if self.nominal_srate_hz else "irregular"
        return (f"'{self.name}' (type '{self.type}', {self.channel_count} {self.channel_format}"
                f" channels, {rate}, {self.n_samples} samples)")


@dataclass(frozen=True)
class Gap:
    """An interval of a stream with no samples longer than `gap_factor` nominal periods.

    Times are recording times in seconds; over a gap the resampled signal holds the last
    value before it (what sample-and-hold gives).
    """

    stream: str
    start_s: float
    end_s: float

    @property
    def duration_s(self) -> float:
        return self.end_s - self.start_s


@dataclass(frozen=True)
class XdfReport:
    """What reading an XDF file did that a user should know.

    Attributes
    ----------
    path : str
    streams : tuple of StreamInfo
        Every stream in the file (selected or not).
    selected : tuple of str
        Names of the selected streams.
    time_origin_s : float
        LSL time (s) of recording time 0; recording time = LSL time − time_origin_s.
    grid_start_s, grid_end_s : float
        Recording times of the first and last grid sample.
    gaps : tuple of Gap
    clock_resets : tuple of (stream, recording time s, step s)
        Places where a stream's timestamps went backwards (after clock synchronisation).
    n_dropped : int
        Samples dropped because their timestamp was not later than an earlier one
        (``on_clock_reset="drop"``).
    markers : DataFrame
        Every marker of the selected marker streams: stream, time_s (recording time), value.
    n_other_markers : int
        Markers that are not events under the marker grammar.
    messages : tuple of str
    """

    path: str
    streams: tuple[StreamInfo, ...]
    selected: tuple[str, ...]
    time_origin_s: float
    grid_start_s: float
    grid_end_s: float
    gaps: tuple[Gap, ...] = ()
    clock_resets: tuple[tuple[str, float, float], ...] = ()
    n_dropped: int = 0
    markers: pd.DataFrame = field(default_factory=pd.DataFrame)
    n_other_markers: int = 0
    messages: tuple[str, ...] = ()
    truncated: tuple[str, ...] = ()

    def marker_times_s(self, value: str) -> np.ndarray:
        """Recording times (s) of every marker whose text equals `value` (e.g. a sync marker)."""
        if not len(self.markers):
            return np.array([], dtype=np.float64)
        hit = self.markers["value"].astype(str).str.strip() == value
        return self.markers.loc[hit, "time_s"].to_numpy(dtype=np.float64)


def sample_and_hold(times_s: np.ndarray, values: np.ndarray, grid_s: np.ndarray) -> np.ndarray:
    """Causal resampling: the value at grid time g is the last sample with time ≤ g.

    Parameters
    ----------
    times_s : ndarray of shape (N,)
        Sample times, non-decreasing.
    values : ndarray of shape (N, C)
    grid_s : ndarray of shape (G,)
        Grid times; each must be ≥ times_s[0] (so every grid point has a past sample).

    Returns
    -------
    ndarray of shape (G, C)
        Only samples at or before each grid time are used, so the resampled prefix up to
        any time never changes when later samples change.

    Examples
    --------
    >>> sample_and_hold(np.array([0.0, 0.3]), np.array([[1.0], [2.0]]),
    ...                 np.array([0.0, 0.2, 0.3, 0.5])).ravel().tolist()
    [1.0, 1.0, 2.0, 2.0]
    """
    times = np.asarray(times_s, dtype=np.float64)
    vals = np.asarray(values, dtype=np.float64).reshape(times.shape[0], -1)
    grid = np.asarray(grid_s, dtype=np.float64)
    if times.size == 0:
        raise DataError("sample_and_hold needs at least one sample.")
    if np.any(np.diff(times) < 0):
        raise DataError("sample_and_hold needs non-decreasing sample times.")
    idx = np.searchsorted(times, grid + _TIME_TOLERANCE_S, side="right") - 1
    if idx.size and idx.min() < 0:
        first = float(grid[int(np.argmin(idx))])
        raise DataError(
            f"Grid time {first:.6f} s precedes the first sample ({times[0]:.6f} s); "
            "sample-and-hold has no value to hold there."
        )
    return vals[idx]


def _text(info: Mapping[str, Any], key: str, default: str = "") -> str:
    value = info.get(key, [default])
    if isinstance(value, list):
        value = value[0] if value else default
    return default if value is None else str(value)


def _labels(info: Mapping[str, Any], count: int) -> tuple[str, ...]:
    try:
        desc = info["desc"][0]
        channels = desc["channels"][0]["channel"]
        labels = [_text(ch, "label") for ch in channels]
    except (KeyError, IndexError, TypeError):
        return ()
    if len(labels) != count or any(not lab for lab in labels):
        return ()
    return tuple(labels)


def _stream_info(stream: Mapping[str, Any]) -> StreamInfo:
    info = stream["info"]
    count = int(_text(info, "channel_count", "0") or 0)
    try:
        rate = float(_text(info, "nominal_srate", "0") or 0.0)
    except ValueError:
        rate = 0.0
    return StreamInfo(
        name=_text(info, "name"),
        type=_text(info, "type"),
        channel_count=count,
        channel_format=_text(info, "channel_format"),
        nominal_srate_hz=rate,
        n_samples=len(stream.get("time_stamps", [])),
        channel_labels=_labels(info, count),
    )


class _LogCapture(logging.Handler):
    """Collects pyxdf's log records during one load (so they reach the report, not stderr)."""

    def __init__(self) -> None:
        super().__init__(logging.WARNING)
        self.records: list[logging.LogRecord] = []

    def emit(self, record: logging.LogRecord) -> None:
        self.records.append(record)


def _load(path: Path, *, synchronize_clocks: bool, dejitter_timestamps: bool,
          handle_clock_resets: bool) -> tuple[list[dict], list[str], list[str]]:
    """pyxdf's streams, the signs of a truncated file, and pyxdf's other warnings."""
    pyxdf = _pyxdf()
    if not path.is_file():
        raise DatasetFormatError(f"{path}: file not found.")
    capture = _LogCapture()
    logger = logging.getLogger("pyxdf")
    logger.addHandler(capture)
    try:
        streams, _ = pyxdf.load_xdf(
            str(path),
            synchronize_clocks=synchronize_clocks,
            dejitter_timestamps=dejitter_timestamps,
            handle_clock_resets=handle_clock_resets,
        )
    except Exception as exc:  # pyxdf raises several types for a malformed file
        raise DatasetFormatError(f"{path}: not a readable XDF file ({exc}).") from None
    finally:
        logger.removeHandler(capture)
    problems = [" ".join(r.getMessage().split()) for r in capture.records
                if r.levelno >= logging.ERROR]
    notes = [" ".join(r.getMessage().split()) for r in capture.records
             if r.levelno < logging.ERROR]
    for stream in streams:
        name = _text(stream.get("info", {}), "name") or "?"
        footer = stream.get("footer")
        if not isinstance(footer, Mapping):
            problems.append(f"stream '{name}' has no footer (its recorder writes one when "
                            "the recording stops)")
            continue
        try:
            counted = int(_text(footer.get("info", {}), "sample_count", "-1"))
        except (TypeError, ValueError, AttributeError):
            continue
        loaded = len(stream.get("time_stamps", []))
        if 0 <= loaded < counted:
            problems.append(f"stream '{name}' holds {loaded} of the {counted} samples its "
                            "footer counts")
    return streams, problems, notes


def _truncation(path: Path, problems: Sequence[str], policy: str) -> str | None:
    if not problems:
        return None
    text = (f"{path}: the file looks truncated or corrupt ({'; '.join(problems[:3])}"
            f"{'; ...' if len(problems) > 3 else ''})")
    if policy == "raise":
        raise DatasetFormatError(text + ". Pass on_truncated='warn' to read what is there.")
    return text + "; read what is there."


def list_streams(path: str | Path) -> tuple[StreamInfo, ...]:
    """Every stream of an XDF file (name, type, channels, rate, sample count)."""
    streams, _, _ = _load(Path(path), synchronize_clocks=False, dejitter_timestamps=False,
                          handle_clock_resets=False)
    return tuple(_stream_info(s) for s in streams)


def _select(infos: Sequence[StreamInfo], wanted: Sequence[str] | None, path: Path) -> list[int]:
    available = "; ".join(str(i) for i in infos) or "none"
    if wanted is None:
        chosen = [i for i, info in enumerate(infos) if info.n_samples > 0]
        if not chosen:
            raise DataError(f"{path}: no stream holds samples. Streams: {available}.")
        return chosen
    chosen: list[int] = []
    for token in wanted:
        by_name = [i for i, info in enumerate(infos) if info.name == token]
        hits = by_name or [i for i, info in enumerate(infos) if info.type == token]
        if not by_name and any(infos[i].n_samples for i in hits):
            # a type names a family of streams; its empty members carry nothing to read.
            hits = [i for i in hits if infos[i].n_samples]
        if not hits:
            raise DataError(
                f"{path}: no stream named or typed '{token}'. Available streams: {available}."
            )
        if by_name and len(by_name) > 1:
            raise DataError(f"{path}: {len(by_name)} streams are named '{token}'; the name "
                            "is ambiguous. Available streams: " + available + ".")
        for i in hits:
            if i not in chosen:
                chosen.append(i)
    return chosen


def _drop_resets(name: str, times: np.ndarray, values: np.ndarray, origin_s: float,
                 policy: str, path: Path) -> tuple[np.ndarray, np.ndarray, list, int]:
    """Find timestamps that go backwards; raise, or drop samples not later than the past max.

    Dropping uses only past samples (the running maximum), so it stays causal.
    """
    steps = np.diff(times)
    back = np.flatnonzero(steps < 0)
    resets = [(name, float(times[i + 1] - origin_s), float(steps[i])) for i in back]
    if not resets:
        return times, values, [], 0
    if policy == "raise":
        name_, t, step = resets[0]
        raise DataError(
            f"{path}: stream '{name_}' has {len(resets)} clock reset(s): timestamps go back "
            f"by {-step:.3f} s at recording time {t:.3f} s. Pass on_clock_reset='drop' to drop "
            "samples that are not later than an earlier one (reported), or check the "
            "recording's clock synchronisation."
        )
    running = np.maximum.accumulate(times)
    keep = np.ones(times.shape[0], dtype=bool)
    keep[1:] = times[1:] > running[:-1]
    return times[keep], values[keep], resets, int((~keep).sum())


def _find_gaps(name: str, times: np.ndarray, nominal_hz: float, factor: float,
               origin_s: float) -> list[Gap]:
    if nominal_hz <= 0 or times.size < 2:
        return []
    steps = np.diff(times)
    idx = np.flatnonzero(steps > factor / nominal_hz)
    return [Gap(name, float(times[i] - origin_s), float(times[i + 1] - origin_s)) for i in idx]


def _parse_duration(text: str, value: str, time_s: float, where: str) -> float:
    try:
        duration = float(text)
    except ValueError:
        raise DataError(f"{where}: marker '{value}' at {time_s:.3f} s has an unreadable "
                        f"duration {text!r}.") from None
    if not (math.isfinite(duration) and duration > 0):
        raise DataError(f"{where}: marker '{value}' at {time_s:.3f} s has a non-positive "
                        f"duration {duration}.")
    return duration


def markers_to_annotations(
    times_s: Sequence[float],
    values: Sequence[str],
    *,
    label_map: Mapping[str, str] | None = None,
    marker_duration_s: float | None = None,
    source: str = "markers",
) -> tuple[Annotations, int]:
    """Turn (time, marker string) pairs into an annotation table (module docstring grammar).

    Parameters
    ----------
    times_s : sequence of float
        Recording times of the markers (s), any order; they are sorted stably.
    values : sequence of str
    label_map : mapping of str to {"give", "keep"}, optional
        Marker label → annotation label; keys are matched case-insensitively.
    marker_duration_s : float, optional
        Duration of an event given by a bare ``LABEL`` marker.
    source : str
        Named in error messages.

    Returns
    -------
    annotations : Annotations
    n_other : int
        Markers that are not events.

    Examples
    --------
    >>> ann, other = markers_to_annotations([1.0, 2.5, 3.0, 4.0],
    ...                                     ["give_start", "give_end", "sync", "keep:0.5"])
    >>> ann.onset_s.tolist(), ann.duration_s.tolist(), ann.label.tolist(), other
    ([1.0, 4.0], [1.5, 0.5], ['give', 'keep'], 1)
    """
    mapping = {str(k).strip().lower(): str(v) for k, v in (label_map or DEFAULT_LABEL_MAP).items()}
    bad = sorted({v for v in mapping.values() if v not in ("give", "keep")})
    if bad:
        raise ConfigError(f"label_map values must be 'give' or 'keep'. Got {bad}.")
    times = np.asarray(times_s, dtype=np.float64)
    order = np.argsort(times, kind="stable")
    onsets: list[float] = []
    durations: list[float] = []
    labels: list[str] = []
    open_event: tuple[str, float, str] | None = None  # (label key, start time, marker text)
    n_other = 0
    for i in order:
        t, value = float(times[i]), str(values[i])
        match = _MARKER_RE.match(value)
        key = match.group("label").strip().lower() if match else ""
        if key not in mapping:
            # "give:x" with a bad number still names a label: try the whole text too.
            n_other += 1
            continue
        edge = (match.group("edge") or "").lower()
        if edge == "start":
            if open_event is not None:
                raise DataError(f"{source}: marker '{value}' at {t:.3f} s starts an event "
                                f"while '{open_event[2]}' from {open_event[1]:.3f} s is still "
                                "open (no matching _end marker).")
            open_event = (key, t, value)
            continue
        if edge == "end":
            if open_event is None or open_event[0] != key:
                raise DataError(f"{source}: marker '{value}' at {t:.3f} s ends an event that "
                                "was not started (no matching _start marker).")
            onsets.append(open_event[1])
            durations.append(t - open_event[1])
            labels.append(mapping[key])
            open_event = None
            continue
        if open_event is not None:
            raise DataError(f"{source}: marker '{value}' at {t:.3f} s falls inside the open "
                            f"event '{open_event[2]}' from {open_event[1]:.3f} s.")
        if match.group("duration") is not None:
            duration = _parse_duration(match.group("duration"), value, t, source)
        elif marker_duration_s is not None:
            duration = float(marker_duration_s)
        else:
            raise DataError(f"{source}: marker '{value}' at {t:.3f} s gives no duration; write "
                            f"'{key}:1.5' or '{key}_start' ... '{key}_end', or pass "
                            "marker_duration_s.")
        onsets.append(t)
        durations.append(duration)
        labels.append(mapping[key])
    if open_event is not None:
        raise DataError(f"{source}: marker '{open_event[2]}' at {open_event[1]:.3f} s has no "
                        "matching _end marker.")
    for onset, label in zip(onsets, labels, strict=True):
        if onset < 0:
            raise DataError(f"{source}: the {label} event at {onset:.3f} s starts before the "
                            "recording (time 0).")
    ann = Annotations(onset_s=np.array(onsets, dtype=np.float64),
                      duration_s=np.array(durations, dtype=np.float64),
                      label=np.array(labels, dtype=str), source=source)
    return ann, n_other


def read_xdf(
    path: str | Path,
    streams: Sequence[str] | None = None,
    *,
    sample_rate_hz: float = 20.0,
    subject: str = "1",
    trial: Any = 1,
    label_map: Mapping[str, str] | None = None,
    marker_duration_s: float | None = None,
    gap_factor: float = 2.0,
    on_clock_reset: str = "raise",
    synchronize_clocks: bool = True,
    dejitter_timestamps: bool = False,
    time_origin_s: float | None = None,
    on_truncated: str = "raise",
) -> tuple[Recording, Annotations | None, XdfReport]:
    """Read an XDF file: selected numeric streams → Recording, marker streams → Annotations.

    Parameters
    ----------
    path : str or Path
    streams : sequence of str, optional
        Stream names or types to read (a name wins over a type). Default: every stream
        holding samples. An unknown name is an error listing the available streams.
    sample_rate_hz : float
        Rate of the common grid (20 Hz, docs/methods.md §1).
    subject, trial
        Ids stored in the Recording.
    label_map : mapping, optional
        Marker label → "give"/"keep" (module docstring grammar); default identity.
    marker_duration_s : float, optional
        Duration of a bare ``give``/``keep`` marker.
    gap_factor : float
        A step between samples longer than `gap_factor` nominal periods is reported as a
        gap (streams with an irregular rate are not checked).
    on_clock_reset : {"raise", "drop"}
        What to do when timestamps still go backwards after clock synchronisation.
    synchronize_clocks : bool
        Apply the file's clock offsets (pyxdf). pyxdf fits the offsets over the whole
        recording, so it uses later clock measurements to place earlier samples; it moves
        timestamps only, never values, and offline that is what a correct time base needs.
    dejitter_timestamps : bool
        pyxdf's dejittering replaces each timestamp by a least-squares line fitted over
        the whole stream segment, so a sample's time depends on samples after it: an
        early prefix would change when later samples change. Off by default to keep the
        resampling strictly causal; turn it on for very jittery network timestamps.
    time_origin_s : float, optional
        LSL time of recording time 0. Default: the grid start (the latest first-sample
        time of the selected numeric streams), so the recording starts at 0 s.
    on_truncated : {"raise", "warn"}
        A file cut short (module docstring) is an error, or is read up to the cut with
        the reason in ``report.truncated`` and ``report.messages``.

    Returns
    -------
    recording : Recording
        Channels ``<stream>.<label>`` (labels from the stream's metadata, else
        ``<stream>.ch<i>``), sampled by causal sample-and-hold on a grid from the latest
        first-sample time to the earliest last-sample time of the selected streams.
    annotations : Annotations or None
        Events from the selected string streams (None when none is selected), in
        recording time.
    report : XdfReport
    """
    path = Path(path)
    if not (math.isfinite(sample_rate_hz) and sample_rate_hz > 0):
        raise ConfigError(f"The 'sample_rate_hz' parameter must be positive. Got {sample_rate_hz}.")
    if on_clock_reset not in ("raise", "drop"):
        raise ConfigError("The 'on_clock_reset' parameter must be 'raise' or 'drop'. "
                        f"Got {on_clock_reset!r}.")
    if not gap_factor > 1:
        raise ConfigError(f"The 'gap_factor' parameter must be > 1. Got {gap_factor}.")
    if on_truncated not in ("raise", "warn"):
        raise ConfigError("The 'on_truncated' parameter must be 'raise' or 'warn'. "
                          f"Got {on_truncated!r}.")
    if isinstance(streams, str):
        streams = [streams]
    raw, problems, notes = _load(path, synchronize_clocks=synchronize_clocks,
                                 dejitter_timestamps=dejitter_timestamps,
                                 handle_clock_resets=True)
    truncated = _truncation(path, problems, on_truncated)
    infos = [_stream_info(s) for s in raw]
    chosen = _select(infos, streams, path)
    numeric = [i for i in chosen if not infos[i].is_marker]
    markers = [i for i in chosen if infos[i].is_marker]
    if not numeric:
        raise DataError(f"{path}: none of the selected streams is numeric; a recording needs "
                        "at least one. Streams: " + "; ".join(str(i) for i in infos) + ".")
    for i in numeric:
        if infos[i].n_samples == 0:
            raise DataError(f"{path}: stream {infos[i]} holds no samples.")

    per_stream = []
    for i in numeric:
        times = np.asarray(raw[i]["time_stamps"], dtype=np.float64)
        values = np.asarray(raw[i]["time_series"], dtype=np.float64).reshape(times.size, -1)
        per_stream.append((i, times, values))
    grid_start = max(float(np.min(t)) for _, t, _ in per_stream)
    grid_end = min(float(np.max(t)) for _, t, _ in per_stream)
    origin = grid_start if time_origin_s is None else float(time_origin_s)
    if grid_start - origin < -_TIME_TOLERANCE_S:
        raise DataError(f"{path}: time_origin_s = {origin} lies after the grid start "
                        f"({grid_start}); recording times would be negative.")
    if grid_end < grid_start:
        raise DataError(f"{path}: the selected streams do not overlap in time (one ends at "
                        f"{grid_end - origin:.3f} s before another starts at "
                        f"{grid_start - origin:.3f} s).")
    n_grid = math.floor((grid_end - grid_start) * sample_rate_hz + 1e-6) + 1
    grid = grid_start + np.arange(n_grid) / sample_rate_hz

    columns, names, gaps, resets, n_dropped = [], [], [], [], 0
    messages = [truncated] if truncated else []
    for i, times, values in per_stream:
        info = infos[i]
        times, values, found, dropped = _drop_resets(info.name, times, values, origin,
                                                     on_clock_reset, path)
        resets += found
        n_dropped += dropped
        gaps += _find_gaps(info.name, times, info.nominal_srate_hz, gap_factor, origin)
        columns.append(sample_and_hold(times, values, grid))
        labels = info.channel_labels or tuple(f"ch{c}" for c in range(values.shape[1]))
        names += [f"{info.name}.{label}" for label in labels]
    if gaps:
        longest = max(gaps, key=lambda g: g.duration_s)
        messages.append(f"{len(gaps)} gap(s) longer than {gap_factor:g} sample periods; the "
                        f"longest in '{longest.stream}' from {longest.start_s:.3f} to "
                        f"{longest.end_s:.3f} s holds its last value.")
    if resets:
        messages.append(f"{len(resets)} clock reset(s); {n_dropped} sample(s) dropped.")
    messages += [f"pyxdf: {n}" for n in dict.fromkeys(notes)]

    recording = Recording(signals=np.hstack(columns), channel_names=tuple(names),
                          sample_rate_hz=float(sample_rate_hz), subject=subject, trial=trial,
                          start_time_s=max(0.0, grid_start - origin))

    annotations = None
    marker_rows = []
    n_other = 0
    if markers:
        all_t, all_v = [], []
        for i in markers:
            times = np.asarray(raw[i]["time_stamps"], dtype=np.float64) - origin
            for t, row in zip(times, raw[i]["time_series"], strict=True):
                value = str(row[0]) if len(row) else ""
                marker_rows.append({"stream": infos[i].name, "time_s": float(t), "value": value})
                all_t.append(float(t))
                all_v.append(value)
        annotations, n_other = markers_to_annotations(
            all_t, all_v, label_map=label_map, marker_duration_s=marker_duration_s,
            source=f"{path} (markers of {', '.join(infos[i].name for i in markers)})")
    report = XdfReport(
        path=str(path),
        streams=tuple(infos),
        selected=tuple(infos[i].name for i in chosen),
        time_origin_s=origin,
        grid_start_s=float(grid_start - origin),
        grid_end_s=float(grid[-1] - origin),
        gaps=tuple(gaps),
        clock_resets=tuple(resets),
        n_dropped=n_dropped,
        markers=pd.DataFrame(marker_rows, columns=["stream", "time_s", "value"]),
        n_other_markers=n_other,
        messages=tuple(messages),
        truncated=tuple(problems),
    )
    return recording, annotations, report
