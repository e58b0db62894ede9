"""Play a recording as live LSL streams with its timing: a robot without sensors.

Two sources (docs/architecture.md, "Streaming"):

- an XDF file: every stream with its own name, type, channel labels, format, rate and
  timestamps (after the file's clock synchronisation, as `cttm.data.xdf.read_xdf` reads
  it), marker streams included;
- one trial of a dataset (a dataset folder, or ``synthetic`` for the simulator): channels
  ``<stream>.<label>`` become one stream per ``<stream>`` (``Epoc``, ``Myo``, ``Kinect``
  for the simulator), at the recording's rate in float64, and its annotations a Markers
  stream ``cttm-events`` carrying ``give_start`` / ``give_end`` / ``keep_start`` /
  ``keep_end`` at each event's onset and end (the XDF marker grammar).

Timestamps (``stamps="replay"``, the default) are the LSL clock when each sample is due:
the recording's time base shifted to the start and divided by `speed`, so no sample is ever
stamped in the future, and a stream announces its rate times `speed` (at ``--speed 4`` a
20 Hz stream is an 80 Hz stream, which `cttm live` refuses for a 20 Hz model rather than
mistake it). ``stamps="recording"`` keeps the recording's timing at any speed instead
(samples then carry future times when `speed` > 1): a consumer that works on timestamps
(`cttm.stream.grid`) sees the same data as in real time, faster, which is what tests and
faster-than-real-time runs of the whole loop need. With `loop`, each pass is stamped one
recording length (plus one sample period) later. `gaps` lists where a regular stream has
no samples for longer than `GAP_PERIODS` sample periods (an XDF file's dropout), which
`cttm replay` announces before playing.
"""

from __future__ import annotations

import math
import threading
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from cttm.data.segment import Annotations, Recording
from cttm.exceptions import ConfigError, DataError, DatasetFormatError, OptionalDependencyError
from cttm.stream.lsl import OutletSpec, local_clock, make_outlet

__all__ = [
    "EVENT_STREAM",
    "GAP_PERIODS",
    "STAMPS",
    "gaps",
    "ReplayStream",
    "Replayer",
    "load_trial",
    "streams_from_recording",
    "streams_from_xdf",
]

EVENT_STREAM = "cttm-events"
STAMPS = ("replay", "recording")
GAP_PERIODS = 2.0  # a regular stream's silence longer than this many periods is a gap


@dataclass(frozen=True, eq=False)
class ReplayStream:
    """One stream to play: its header and its samples.

    times_s : ndarray of shape (N,)
        Sample times in the recording's time base (seconds).
    values : ndarray of shape (N, C), or a list of N strings for a marker stream.
    """

    name: str
    type: str
    channel_labels: tuple[str, ...]
    nominal_srate_hz: float
    channel_format: str
    times_s: np.ndarray
    values: np.ndarray | list[str]

    @property
    def is_marker(self) -> bool:
        return self.channel_format == "string"

    def spec(self, rate_factor: float = 1.0) -> OutletSpec:
        """The outlet's header; `rate_factor` scales the nominal rate (replay speed)."""
        return OutletSpec(self.name, self.type, self.channel_labels,
                          self.nominal_srate_hz * rate_factor, self.channel_format,
                          source_id=f"cttm-replay-{self.name}")


def gaps(stream: ReplayStream, *, periods: float = GAP_PERIODS) -> list[tuple[float, float]]:
    """(start_s, length_s) of every gap of a regular stream: consecutive samples more than
    `periods` sample periods apart (start = the last sample before it, recording time).
    Marker and irregular streams have none.

    >>> s = ReplayStream("A", "T", ("x",), 10.0, "double64", np.array([0, .1, .2, 1.5, 1.6]),
    ...                  np.zeros((5, 1)))
    >>> gaps(s)
    [(0.2, 1.3)]
    """
    if stream.is_marker or not stream.nominal_srate_hz > 0 or stream.times_s.size < 2:
        return []
    step = np.diff(stream.times_s)
    at = np.flatnonzero(step > periods / stream.nominal_srate_hz)
    return [(round(float(stream.times_s[i]), 9), round(float(step[i]), 9)) for i in at]


def streams_from_recording(recording: Recording, annotations: Annotations | None = None, *,
                           event_stream: str = EVENT_STREAM) -> list[ReplayStream]:
    """A dataset trial as streams: one per channel prefix, and its events as markers."""
    groups: dict[str, list[int]] = {}
    labels: dict[str, list[str]] = {}
    for i, name in enumerate(recording.channel_names):
        stream, sep, label = name.partition(".")
        if not sep:
            stream, label = "signals", name
        groups.setdefault(stream, []).append(i)
        labels.setdefault(stream, []).append(label)
    times = recording.times_s
    out = [
        ReplayStream(stream, stream, tuple(labels[stream]), recording.sample_rate_hz,
                     "double64", times, recording.signals[:, cols])
        for stream, cols in groups.items()
    ]
    if annotations is not None and len(annotations.onset_s):
        marks: list[tuple[float, int, str]] = []
        for onset, duration, label in zip(annotations.onset_s, annotations.duration_s,
                                          annotations.label, strict=True):
            # An end and the next event's start share a time: the end goes first.
            marks.append((float(onset) + float(duration), 0, f"{label}_end"))
            marks.append((float(onset), 1, f"{label}_start"))
        marks.sort()
        out.append(ReplayStream(event_stream, "Markers", ("event",), 0.0, "string",
                                np.array([m[0] for m in marks]), [m[2] for m in marks]))
    return out


def streams_from_xdf(path: str | Path) -> list[ReplayStream]:
    """Every stream of an XDF file, with the timestamps `read_xdf` would use."""
    from cttm.data.xdf import list_streams

    path = Path(path)
    infos = list_streams(path)  # the headers, parsed as the XDF reader parses them
    try:
        import pyxdf
    except ImportError:
        raise OptionalDependencyError("Reading XDF needs pyxdf: pip install 'cttm[xdf]'") \
            from None
    try:
        # The options `read_xdf` uses, so that replayed times are the times it reads.
        raw, _ = pyxdf.load_xdf(str(path), synchronize_clocks=True, dejitter_timestamps=False,
                                handle_clock_resets=True)
    except Exception as exc:  # pyxdf raises several types for a malformed file
        raise DatasetFormatError(f"{path}: not a readable XDF file ({exc}).") from None
    out = []
    for info, stream in zip(infos, raw, strict=True):
        times = np.asarray(stream["time_stamps"], dtype=np.float64)
        if times.size == 0:
            continue
        labels = info.channel_labels or tuple(f"ch{c}" for c in range(info.channel_count))
        if info.is_marker:
            values: np.ndarray | list[str] = [str(row[0]) if len(row) else ""
                                              for row in stream["time_series"]]
        else:
            values = np.asarray(stream["time_series"], dtype=np.float64).reshape(times.size, -1)
        out.append(ReplayStream(info.name, info.type, labels, info.nominal_srate_hz,
                                info.channel_format, times, values))
    if not out:
        raise DataError(f"{path}: no stream holds samples; nothing to replay.")
    return out


def load_trial(source: str, *, subject: str | None = None, trial: int | str | None = None,
               seed: int = 0) -> tuple[Recording, Annotations]:
    """One trial of ``synthetic`` (the simulator, `seed`) or of a dataset folder.

    Without `subject`/`trial`, the first subject's first trial.
    """
    from cttm.data.specs import parse_spec

    spec = parse_spec(source)
    if spec.kind not in ("synthetic", "folder"):
        raise ConfigError(f"Replay plays an XDF file or one trial of 'synthetic' or a dataset "
                          f"folder. Got {source!r}.")
    if spec.kind == "synthetic":
        from cttm.data.synthetic import SimulatorConfig, simulate

        sub = subject or "P01"
        try:
            index = int(sub.lstrip("Pp"))
        except ValueError:
            raise ConfigError(f"Simulated subjects are named P01, P02, ...; got {sub!r}.") \
                from None
        number = 1 if trial is None else int(trial)
        if index < 1 or number < 1:
            raise ConfigError(f"No simulated subject {sub!r} trial {number}.")
        # The simulator spawns one seed per subject and trial, so a smaller simulation
        # holds the same first subjects and trials.
        ds = simulate(SimulatorConfig(n_subjects=index, n_trials=number), seed=seed)
        recordings, annotations = ds.recordings, ds.annotations
    else:
        from cttm.data.tables import load_dataset

        loaded = load_dataset(spec.path)
        recordings, annotations = loaded.recordings, loaded.annotations
    wanted_subject = subject if subject is not None else recordings[0].subject
    candidates = [(r, a) for r, a in zip(recordings, annotations, strict=True)
                  if r.subject == str(wanted_subject)]
    if not candidates:
        known = sorted({r.subject for r in recordings})
        raise DataError(f"{source}: no subject {wanted_subject!r}; subjects are {known}.")
    if trial is None:
        return candidates[0]
    for rec, ann in candidates:
        if str(rec.trial) == str(trial):
            return rec, ann
    known_trials = [str(r.trial) for r, _ in candidates]
    raise DataError(f"{source}: subject {wanted_subject!r} has no trial {trial!r}; trials are "
                    f"{known_trials}.")


class Replayer:
    """Push `streams` to LSL outlets with their timing.

    Parameters
    ----------
    streams : sequence of ReplayStream
    speed : float
        Playback rate (1 = real time); timestamps keep the recording's timing.
    loop : bool
        Start again at the end (until `stop` or `duration_s`).
    stamps : {"replay", "recording"}
        Stamp each sample with the LSL time it is due (default; rates announced times
        `speed`) or keep the recording's timing at any speed (module docstring).
    """

    def __init__(self, streams: Sequence[ReplayStream], *, speed: float = 1.0,
                 loop: bool = False, stamps: str = "replay") -> None:
        if not streams:
            raise DataError("Nothing to replay: no streams.")
        if not (math.isfinite(speed) and speed > 0):
            raise ConfigError(f"The 'speed' parameter must be a positive number. Got {speed}.")
        if stamps not in STAMPS:
            raise ConfigError(f"The 'stamps' parameter must be 'replay' or 'recording'. Got "
                              f"{stamps!r}.")
        self.stamps = stamps
        self.streams = list(streams)
        self.speed = float(speed)
        self.loop = bool(loop)
        self._stop = threading.Event()
        self._outlets: list = []
        first = min(float(s.times_s[0]) for s in self.streams)
        last = max(float(s.times_s[-1]) for s in self.streams)
        rates = [s.nominal_srate_hz for s in self.streams if s.nominal_srate_hz > 0]
        self.first_time_s = first
        self.period_s = (last - first) + (1.0 / max(rates) if rates else 0.0)
        self._order = sorted(range(len(self.streams)), key=lambda k: not self.streams[k].is_marker)
        self.n_pushed = 0
        self.time_offset_s = math.nan  # LSL time − recording time of the first pass

    def open(self) -> None:
        """Create the outlets (consumers can resolve them from now on)."""
        if not self._outlets:
            factor = self.speed if self.stamps == "replay" else 1.0
            self._outlets = [make_outlet(s.spec(factor)) for s in self.streams]

    def stop(self) -> None:
        self._stop.set()

    def close(self) -> None:
        self._outlets = []

    def run(self, *, duration_s: float | None = None, lead_in_s: float = 0.0,
            on_progress: Callable[[float], None] | None = None) -> int:
        """Play until the end (or forever with `loop`), `duration_s` or `stop()`.

        Parameters
        ----------
        duration_s : float, optional
            Wall-clock limit.
        lead_in_s : float
            Wall time to wait after opening the outlets before the first sample, so that
            consumers can connect.
        on_progress : callable, optional
            Called with the recording time (s) played so far, about every second.

        Returns
        -------
        int
            Samples pushed.
        """
        self.open()
        if lead_in_s > 0:
            self._stop.wait(lead_in_s)
        wall_start = time.monotonic()
        lsl_start = local_clock()
        self.time_offset_s = lsl_start - self.first_time_s
        cursor = [0] * len(self.streams)
        pass_index = 0
        next_report = 1.0
        while not self._stop.is_set():
            elapsed_rec = (time.monotonic() - wall_start) * self.speed - pass_index * self.period_s
            if duration_s is not None and time.monotonic() - wall_start >= duration_s:
                break
            due_time = self.first_time_s + elapsed_rec
            shift = self.time_offset_s + pass_index * self.period_s
            done = True
            next_due = math.inf
            for k in self._order:  # markers first: a marker goes out before its samples
                stream, outlet = self.streams[k], self._outlets[k]
                times = stream.times_s
                stop = int(np.searchsorted(times, due_time, side="right"))
                start = cursor[k]
                if stop > start:
                    if self.stamps == "replay":  # the LSL time each sample is due
                        base = pass_index * self.period_s - self.first_time_s
                        stamps = [lsl_start + (float(t) + base) / self.speed
                                  for t in times[start:stop]]
                    else:
                        stamps = [float(t) + shift for t in times[start:stop]]
                    if stream.is_marker:
                        for value, stamp in zip(stream.values[start:stop], stamps,
                                                strict=True):
                            outlet.push_sample([value], stamp)
                    else:
                        outlet.push_chunk(np.asarray(stream.values[start:stop]), stamps)
                    self.n_pushed += stop - start
                    cursor[k] = stop
                if cursor[k] < times.size:
                    done = False
                    next_due = min(next_due, float(times[cursor[k]]))
            if on_progress is not None and elapsed_rec >= next_report:
                on_progress(elapsed_rec)
                next_report += 1.0
            if done:
                if not self.loop:
                    break
                pass_index += 1
                cursor = [0] * len(self.streams)
                continue
            wait_s = (next_due - due_time) / self.speed
            self._stop.wait(min(max(wait_s, 0.0), 0.05))
        return self.n_pushed
