"""The live loop: LSL inlets → sample grid → streaming predictor → LSL outlets.

`LiveLoop` wires `cttm.stream.lsl` (inlets, outlets), `cttm.stream.grid` (causal
sample-and-hold onto the model's grid, fault flags) and `cttm.stream.predictor` together
and keeps what a live view shows: each stream's health, recent P(give), the decisions and
what happened (stale streams, NaN, clock jumps, dropped events). `cttm live` renders it.

Markers of the onset stream follow the XDF marker grammar (docs/architecture.md):
``<label>_start`` (also ``-start``, `` start``) or ``onset`` starts an event,
``<label>_end`` ends it. The label is never used: the predictor only learns *that* an event
started. Markers are applied in time order before the first grid row at or after them.
They are pulled after the samples, and in event mode a row waits `marker_delay_s` (wall
time, default 10 ms) after it arrived, so that a marker sent with its first sample is seen
first; an onset that still comes late takes the samples already held
(`StreamingPredictor.onset`).
"""

from __future__ import annotations

import itertools
import json
import math
import re
import threading
import time
from collections import deque
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import IO, Any

import numpy as np

from cttm.exceptions import ConfigError, DataError, ModelFileError
from cttm.stream.grid import SampleGrid, match_channels
from cttm.stream.lsl import DecisionOutlets, MarkerInlet, SensorInlet, configure_lsl, local_clock
from cttm.stream.modelfile import model_description
from cttm.stream.predictor import Decision, StreamingPredictor, StreamingSpec

__all__ = ["BUFFER_SLACK_S", "DECISION_LOG_COLUMNS", "LATENCY_HISTORY", "LIVE_OPTIONS",
           "RATE_TOLERANCE", "RATE_WINDOW", "LiveLoop", "inlet_buffer_s", "parse_marker",
           "read_live_config", "warm_up"]

DECISION_LOG_COLUMNS = ("time_s", "label", "p_give", "n_samples", "onset_s")
STATUS_PERIOD_S = 1.0  # the status stream's period
# A stream's rate is measured live as 1 / the median of its last RATE_WINDOW sample
# intervals (a dropout is one long interval and moves the median little); off by more
# than RATE_TOLERANCE of its announced rate, its data no longer fit the model's grid.
RATE_WINDOW = 10
RATE_TOLERANCE = 0.2
BUFFER_SLACK_S = 2  # inlet buffer beyond what the model can use: a stall this long loses nothing
# Latencies kept (the last rows'): a node that runs for days must not keep one per row.
# One minute of rows at 20 Hz (the latency benchmark's longest run); the status stream
# reports the last 1000.
LATENCY_HISTORY = 1200

_START = re.compile(r"^\s*(?:(?P<label>.+?)\s*[_\- ]\s*)?start\s*$|^\s*onset\s*$", re.I)
_END = re.compile(r"^\s*(?:(?P<label>.+?)\s*[_\- ]\s*)?end\s*$", re.I)
_TOLERANCE_S = 1e-6
_RATE_TOLERANCE = 1e-6  # relative, as the estimators compare rates


def parse_marker(text: str) -> str | None:
    """'onset', 'end' or None (not an event boundary).

    >>> [parse_marker(m) for m in ("give_start", "keep-end", "onset", "sync")]
    ['onset', 'end', 'onset', None]
    """
    if _START.match(text):
        return "onset"
    if _END.match(text):
        return "end"
    return None


@dataclass
class _Row:
    time_s: float
    values: np.ndarray
    valid: bool
    arrived: float  # wall clock (monotonic)
    restarted: bool


def _check_rates(inlets: Sequence[Any], model_rate_hz: float) -> None:
    """Refuse a sensor stream whose nominal rate is not the model's (one line, naming it).

    Held onto the model's grid, a stream at another rate would change the prefixes the
    model sees (repeated or skipped samples) without any sign. A stream announcing no
    nominal rate (irregular) cannot be checked; it is noted instead.
    """
    for inlet in inlets:
        rate = float(inlet.nominal_srate_hz)
        if rate > 0 and abs(rate - model_rate_hz) > _RATE_TOLERANCE * model_rate_hz:
            raise DataError(
                f"Stream '{inlet.name}' is sampled at {rate:g} Hz but the model was trained "
                f"at {model_rate_hz:g} Hz; stream it at {model_rate_hz:g} Hz or train a "
                "model at its rate.")


def inlet_buffer_s(spec: StreamingSpec) -> int:
    """Seconds of each stream liblsl keeps while the loop is not pulling: the longest
    stretch the model reads (event mode's longest prefix, or the window), rounded up, plus
    `BUFFER_SLACK_S`. Older samples could not change any prediction after a stall; liblsl
    drops them (the grid then sees the gap) instead of handing minutes of backlog over.

    >>> inlet_buffer_s(StreamingSpec(mode="window", channel_names=("a.x",),
    ...                              sample_rate_hz=20.0, window_samples=20))
    3
    """
    held = spec.max_samples if spec.mode == "event" else int(spec.window_samples or 1)
    return math.ceil(held / spec.sample_rate_hz - 1e-9) + BUFFER_SLACK_S


def warm_up(predictor: StreamingPredictor, *, n_samples: int = 3) -> float:
    """Run the predictor's model once on a few samples of zeros, then reset the predictor,
    so that compilation and first-call costs are paid before any stream is open; the
    seconds it took.

    Event mode: an onset and `n_samples` samples (every path the first samples of an event
    take); window mode: one window. A model that cannot predict zeros raises its own error
    here, before the inlets open, as it would on the first live sample.
    """
    started = time.monotonic()
    spec = predictor.spec
    zeros = np.zeros(len(spec.channel_names))
    if spec.mode == "event":
        predictor.onset(0.0)
        count = min(n_samples, spec.max_samples)
    else:
        count = int(spec.window_samples or 1)
    for k in range(count):
        predictor.step(zeros, k / spec.sample_rate_hz)
    predictor.reset()
    return time.monotonic() - started


class LiveLoop:
    """Run a streaming model on live LSL streams (module docstring).

    Parameters
    ----------
    model, spec, sha256
        From `cttm.stream.modelfile.load_streaming_model`.
    streams : sequence of str
        Sensor stream names (or types); together they must carry every model channel,
        named ``<stream>.<label>``.
    onset_stream : str, optional
        A Markers stream with event onsets/ends (event mode needs one).
    timeout_s : float
        Bound on resolving and opening each stream.
    loopback : bool
        Restrict liblsl to this machine (see `cttm.stream.lsl.configure_lsl`).
    prefix : str
        Outlet names ``<prefix>-decisions`` and ``<prefix>-probability``.
    marker_delay_s : float
        Event mode: how long a row waits for a marker sent with it (wall time).
    stale_after_s : float, optional
        Wall time a stream must have been silent before it may be declared stale
        (default max(0.2 s, the grid's max_wait_s)).
    decision_log : path, optional
        A TSV file every decision is appended to as it is made (`DECISION_LOG_COLUMNS`:
        time_s, label, p_give, n_samples, onset_s; a header when the file is new): give
        decisions, and in event mode the keep / none of each event that ended without one
        (`StreamingPredictor.take_event_ends`), as the decisions stream carries them.
    status : bool
        Publish ``<prefix>-status``: one JSON string per `STATUS_PERIOD_S` (`status_report`).
    warm : bool
        Run the model once (`warm_up`) before the inlets open, so that the first live
        sample is not slowed by compilation; `warm_up_s` says how long it took.
    clock_sync : bool, optional
        Map each stream's timestamps onto this machine's clock (liblsl's clock
        synchronisation); default: on when streams may come from other machines
        (``loopback=False``).
    """

    def __init__(self, model: Any, spec: StreamingSpec, sha256: str, streams: Sequence[str],
                 *, onset_stream: str | None = None, timeout_s: float = 5.0,
                 loopback: bool = True, prefix: str = "cttm",
                 marker_delay_s: float = 0.01, stale_after_s: float | None = None,
                 history: int = 400, decision_log: str | Path | None = None,
                 status: bool = True, warm: bool = True,
                 clock_sync: bool | None = None) -> None:
        if not streams:
            raise ConfigError("Name at least one sensor stream (--stream).")
        if spec.mode == "event" and onset_stream is None:
            raise ConfigError("This model runs in event mode: it needs an onset stream "
                              "(--onset-stream) that marks when each event starts.")
        names = getattr(model, "channel_names_in_", None)
        if names is not None and list(names) != list(spec.channel_names):
            raise ModelFileError("The model's channel names differ from its streaming "
                                 "settings; rebuild the streaming model.")
        configure_lsl(loopback=loopback)
        self.spec = spec
        self.sha256 = sha256
        self.inlets: list[SensorInlet] = []
        self.markers: MarkerInlet | None = None
        self.outlets: DecisionOutlets | None = None
        self._log: IO[str] | None = None
        self.predictor = StreamingPredictor(model, spec)
        self.warm_up_s = warm_up(self.predictor) if warm else math.nan
        try:
            if decision_log is not None:
                self._log = _open_decision_log(Path(decision_log))
            self.buffer_s = inlet_buffer_s(spec)
            sync = (not loopback) if clock_sync is None else bool(clock_sync)
            for name in streams:
                self.inlets.append(SensorInlet(name, timeout_s=timeout_s,
                                               buffer_s=self.buffer_s, clock_sync=sync))
            if onset_stream is not None:
                self.markers = MarkerInlet(onset_stream, timeout_s=timeout_s,
                                           buffer_s=self.buffer_s, clock_sync=sync)
            columns = match_channels(spec.channel_names,
                                     [inlet.channel_names for inlet in self.inlets])
            _check_rates(self.inlets, spec.sample_rate_hz)
            rates = [i.nominal_srate_hz for i in self.inlets if i.nominal_srate_hz > 0]
            wait = max([2.0 / spec.sample_rate_hz] + [2.0 / r for r in rates])
            self.grid = SampleGrid(columns, len(spec.channel_names), spec.sample_rate_hz,
                                   max_wait_s=wait, max_gap_s=max(2.0, 4 * wait),
                                   names=[i.name for i in self.inlets])
            self.outlets = DecisionOutlets(model_description(spec, sha256),
                                           sample_rate_hz=spec.sample_rate_hz, prefix=prefix,
                                           status=status)
        except BaseException:
            self.close()
            raise
        self.marker_delay_s = float(marker_delay_s) if self.markers is not None else 0.0
        self.silent_s = (max(0.2, self.grid.max_wait_s) if stale_after_s is None
                         else float(stale_after_s))
        self._last_arrival = [-math.inf] * len(self.inlets)
        self._pending: deque[_Row] = deque()
        self._marks: list[tuple[float, int, str]] = []  # (time, 0 end / 1 onset, text)
        self.decisions: deque[Decision] = deque(maxlen=50)  # give decisions
        self.event_ends: deque[Decision] = deque(maxlen=50)  # keep / none at an event's end
        self.n_event_ends = 0
        self.recent_p: deque[tuple[float, float]] = deque(maxlen=history)
        self.notes: deque[str] = deque(maxlen=12)
        self.note_log: deque[tuple[int, str]] = deque(maxlen=1000)  # (number, note)
        self.n_notes = 0
        self._all_stopped_since: float | None = None
        self._ever_arrived = False
        self._rate_count = [0] * len(self.inlets)  # samples since the last status report
        self._nonfinite_channels: list[set[str]] = [set() for _ in self.inlets]
        self._next_status = time.monotonic()
        self._status_at = time.monotonic()
        self._intervals: list[deque[float]] = [deque(maxlen=RATE_WINDOW) for _ in self.inlets]
        self._last_stamp = [math.nan] * len(self.inlets)
        self.off_rate = [False] * len(self.inlets)
        self.measured_rate_hz = [math.nan] * len(self.inlets)
        for inlet in self.inlets:
            if not inlet.nominal_srate_hz > 0:
                self._note(f"'{inlet.name}' announces no nominal rate; its samples are held "
                           f"onto the {spec.sample_rate_hz:g} Hz grid by their timestamps")
        self.n_rows = 0
        self.n_invalid_rows = 0
        self.n_decisions = 0
        # the last LATENCY_HISTORY predicted rows': row taken → P(give)/decision pushed, and
        # row's sample timestamp → pushed (LSL clock)
        self.latencies_s: deque[float] = deque(maxlen=LATENCY_HISTORY)
        self.end_to_end_s: deque[float] = deque(maxlen=LATENCY_HISTORY)
        self.first_latency_s = math.nan  # the first predicted row's
        self.last_row_time = math.nan
        self.first_row_time = math.nan
        self._stop = threading.Event()

    # -- one iteration -------------------------------------------------------------------
    def poll(self) -> list[Decision]:
        """Pull everything that arrived, predict every grid row that is ready."""
        now = time.monotonic()
        pulled = [inlet.pull() for inlet in self.inlets]
        arrived_now = [times.size > 0 for times, _ in pulled]
        for s, got in enumerate(arrived_now):
            if got:
                self._last_arrival[s] = now
                times, values = pulled[s]
                self._rate_count[s] += times.size
                bad = ~np.isfinite(values).all(axis=0)
                if bad.any():
                    self._nonfinite_channels[s].update(
                        self.inlets[s].channel_names[i] for i in np.flatnonzero(bad))
        self._watch_silence(now, any(arrived_now))
        for s, (times, _) in enumerate(pulled):
            if times.size:
                self._watch_rate(s, times)
        # A stream may be declared stale only once it has been silent for a while in wall
        # time too: chunked delivery (or a fast replay) is not a fault.
        stale_ok = [now - self._last_arrival[s] > self.silent_s for s in range(len(pulled))]
        chunks = [self.grid.push(s, times, values, stale_ok=stale_ok)
                  for s, (times, values) in enumerate(pulled) if times.size]
        chunks.append(self.grid.flush(stale_ok))
        # Markers after samples: a marker sent before (or with) a sample we now hold has
        # had the same time to arrive.
        if self.markers is not None:
            for t, text in self.markers.pull():
                kind = parse_marker(text)
                if kind is not None:
                    self._marks.append((t, 1 if kind == "onset" else 0, text))
            self._marks.sort()
        for chunk in chunks:
            for note in chunk.notes:
                self._note(note)
            off_rate = any(self.off_rate)  # no prediction from data off the model's grid
            for i in range(len(chunk)):
                self._pending.append(_Row(float(chunk.times_s[i]), chunk.values[i],
                                          bool(chunk.valid[i]) and not off_rate, now,
                                          chunk.restarted and i == 0))
        self._update_health()
        out: list[Decision] = []
        ready = time.monotonic() - self.marker_delay_s
        rows: list[tuple[float, float, float]] = []  # (P(give), row time, started)
        while self._pending and self._pending[0].arrived <= ready:
            out += self._process(self._pending.popleft(), rows)
        if rows:
            # every row's P(give) in one chunk, each with its row's time
            assert self.outlets is not None
            self.outlets.push_probabilities([r[0] for r in rows], [r[1] for r in rows])
            pushed, clock = time.monotonic(), local_clock()
            for p, t, started in rows:
                if math.isfinite(p):
                    if math.isnan(self.first_latency_s):
                        self.first_latency_s = pushed - started
                    self.latencies_s.append(pushed - started)
                    self.end_to_end_s.append(clock - t)
        if self.outlets is not None and self.outlets.status is not None and \
                time.monotonic() >= self._next_status:
            self.outlets.push_status(json.dumps(self.status_report(), allow_nan=False))
            self._next_status = time.monotonic() + STATUS_PERIOD_S
        return out

    def _watch_rate(self, s: int, times: np.ndarray) -> None:
        """Measure stream `s`'s rate from its timestamps and note when it leaves or comes
        back to its announced rate (which start-up checked against the model's)."""
        nominal = float(self.inlets[s].nominal_srate_hz)
        if not nominal > 0:
            return  # an irregular stream has no rate to keep
        steps = np.diff(np.concatenate([[self._last_stamp[s]], times]))
        self._last_stamp[s] = float(times[-1])
        self._intervals[s].extend(float(d) for d in steps if d > 0)  # NaN, resets: skipped
        if len(self._intervals[s]) < RATE_WINDOW:
            return
        rate = 1.0 / float(np.median(self._intervals[s]))
        self.measured_rate_hz[s] = rate
        off = abs(rate - nominal) > RATE_TOLERANCE * nominal
        name = self.inlets[s].name
        if off and not self.off_rate[s]:
            self._note(f"'{name}' now arrives at {rate:.3g} Hz, not its announced "
                       f"{nominal:g} Hz: no prediction until it is back")
        elif not off and self.off_rate[s]:
            self._note(f"'{name}' is back at {rate:.3g} Hz")
        self.off_rate[s] = off

    def _watch_silence(self, now: float, arrived: bool) -> None:
        """Note when every stream has been silent for a while (wall time) and when data
        come back: the grid sees neither (it waits for the next sample)."""
        if arrived:
            self._ever_arrived = True
            if self._all_stopped_since is not None:
                self._note(f"streams are back after {now - self._all_stopped_since:.1f} s "
                           "without samples")
                self._all_stopped_since = None
            return
        if not self._ever_arrived or self._all_stopped_since is not None:
            return
        last = max(self._last_arrival)
        if now - last > max(1.0, 4 * self.silent_s):
            self._all_stopped_since = last
            self._note(f"all streams stopped: no samples for {now - last:.1f} s (last grid "
                       f"row at {self.last_row_time:.3f})")

    def status_report(self) -> dict[str, Any]:
        """What ``<prefix>-status`` carries (JSON): each stream's lag (LSL now − its last
        timestamp), samples/s since the last report, status, stale flag, the rate its
        timestamps show (`RATE_WINDOW`) and whether it is off its announced rate, and the
        channels that held NaN/inf since the last report; rows, decisions, the last
        decision, p50/p99
        row-to-push latency of the last 1000 rows (ms), and the model's digest."""
        now_wall = time.monotonic()
        span = max(now_wall - self._status_at, 1e-9)
        now = local_clock()
        streams = []
        for s, inlet in enumerate(self.inlets):
            h = inlet.health
            lag = now - h.last_timestamp if math.isfinite(h.last_timestamp) else None
            streams.append({
                "name": h.name, "status": h.status,
                "lag_s": None if lag is None else round(lag, 4),
                "samples_per_s": round(self._rate_count[s] / span, 2),
                "stale": bool(self.grid.stale[s]) or h.status.startswith("stale"),
                "rate_hz": None if math.isnan(self.measured_rate_hz[s])
                else round(self.measured_rate_hz[s], 3),
                "off_rate": bool(self.off_rate[s]),
                "nonfinite_channels": sorted(self._nonfinite_channels[s]),
                "samples": h.n_samples})
            self._rate_count[s] = 0
            self._nonfinite_channels[s] = set()
        self._status_at = now_wall
        recent = itertools.islice(self.latencies_s, max(0, len(self.latencies_s) - 1000), None)
        lat = np.fromiter(recent, dtype=np.float64) * 1e3
        last = self.decisions[-1] if self.decisions else None
        return {
            "time_s": round(now, 4), "model_sha256": self.sha256,
            "method": self.spec.method, "mode": self.spec.mode,
            "threshold": self.spec.policy.threshold, "streams": streams,
            "all_streams_stopped": self._all_stopped_since is not None,
            "rows": self.n_rows, "invalid_rows": self.n_invalid_rows,
            "decisions": self.n_decisions,
            "last_decision": None if last is None else {
                "time_s": last.time_s, "label": "give" if last.label == 1 else "keep",
                "p_give": round(last.p_give, 4), "n_samples": last.n_samples,
                "onset_s": last.onset_s},
            "latency_ms": {"p50": round(float(np.percentile(lat, 50)), 3) if lat.size
                           else None,
                           "p99": round(float(np.percentile(lat, 99)), 3) if lat.size
                           else None},
            "predictor": self.predictor.status,
        }

    def _process(self, row: _Row, rows: list[tuple[float, float, float]]) -> list[Decision]:
        """Predict one row and push its decisions; its P(give) joins `rows` (pushed by
        `poll` in one chunk)."""
        started = time.monotonic()
        out: list[Decision] = []
        if row.restarted:
            self.predictor.reset()
            self._note("predictor reset after a grid restart")
        while self._marks and self._marks[0][0] <= row.time_s + _TOLERANCE_S:
            t, kind, _ = self._marks.pop(0)
            if kind == 0:
                self.predictor.end(t)
            else:
                out += self.predictor.onset(t)
        p, decision = self.predictor.step(row.values, row.time_s, row.valid)
        if decision is not None:
            out.append(decision)
        assert self.outlets is not None
        # events that ended without a give: a keep (or none) marker at their end
        ends = self.predictor.take_event_ends()
        for d in sorted(ends + out, key=lambda d: d.time_s):
            self.outlets.push_decision(d.marker(), d.time_s)
            self._write_log(d)
        for d in out:
            self.decisions.append(d)
            self.n_decisions += 1
        self.event_ends.extend(ends)
        self.n_event_ends += len(ends)
        rows.append((p, row.time_s, started))
        self.n_rows += 1
        self.n_invalid_rows += int(not row.valid)
        self.last_row_time = row.time_s
        if math.isnan(self.first_row_time):
            self.first_row_time = row.time_s
        self.recent_p.append((row.time_s, p))
        return out

    def _write_log(self, d: Decision) -> None:
        if self._log is None:
            return
        onset = "" if d.onset_s is None else f"{d.onset_s:.6f}"
        p = "" if math.isnan(d.p_give) else f"{d.p_give:.6f}"
        self._log.write(f"{d.time_s:.6f}\t{d.marker().split()[0]}\t{p}\t{d.n_samples}\t"
                        f"{onset}\n")
        self._log.flush()

    def _note(self, text: str) -> None:
        line = f"{time.strftime('%H:%M:%S')} {text}"
        self.notes.append(line)
        self.n_notes += 1
        self.note_log.append((self.n_notes, line))

    def _update_health(self) -> None:
        now = local_clock()
        for s, inlet in enumerate(self.inlets):
            h = inlet.health
            h.n_clock_jumps = self.grid.n_dropped[s] + self.grid.n_clock_resets[s]
            age = h.age_s(now)
            if h.n_samples == 0:
                h.status = "waiting"
            elif self.grid.stale[s] or age > max(1.0, self.grid.max_wait_s * 4):
                h.status = f"stale {age:.1f} s"
            else:
                h.status = "ok"

    # -- running -------------------------------------------------------------------------
    def stop(self) -> None:
        self._stop.set()

    def run(self, *, duration_s: float | None = None, idle_s: float = 0.05,
            on_tick: Callable[[LiveLoop], None] | None = None,
            tick_s: float = 0.25) -> None:
        """Run until `stop()`, `duration_s` (wall clock) or KeyboardInterrupt.

        Between iterations the loop waits on data: it blocks on the input stream whose
        samples arrived last (the one the sample grid is waiting for) until a sample comes
        or `idle_s` passes, so a row is predicted as soon as its last sample arrives, not
        on the next tick of a fixed poll. Rows held for markers (event mode) are taken
        once their wait is over.
        """
        start = time.monotonic()
        next_tick = start
        while not self._stop.is_set():
            self.poll()
            now = time.monotonic()
            if on_tick is not None and now >= next_tick:
                on_tick(self)
                next_tick = now + tick_s
            if duration_s is not None and now - start >= duration_s:
                break
            self._wait_for_data(idle_s)

    def _wait_for_data(self, idle_s: float) -> None:
        """Block until the stream the grid waits for sends a sample, a held row's marker
        wait ends, or `idle_s` passes."""
        wait = float(idle_s)
        if self._pending:  # a row waits for its markers: wake when that wait ends
            wait = min(wait, max(0.0, self._pending[0].arrived + self.marker_delay_s
                                 - time.monotonic()))
        behind = min(range(len(self.inlets)), key=lambda s: (
            self.inlets[s].health.last_timestamp
            if math.isfinite(self.inlets[s].health.last_timestamp) else -math.inf))
        waiter = getattr(self.inlets[behind], "wait_for_data", None)
        if waiter is None or wait <= 0:
            self._stop.wait(wait)
        else:
            waiter(wait)

    def close(self) -> None:
        """Inlets first, then outlets (liblsl tears down cleanly in that order)."""
        for inlet in self.inlets:
            inlet.close()
        if self.markers is not None:
            self.markers.close()
        if self.outlets is not None:
            self.outlets.close()
            self.outlets = None
        if self._log is not None:
            self._log.close()
            self._log = None

    def __enter__(self) -> LiveLoop:
        return self

    def __exit__(self, *exc: Any) -> None:
        self.close()


def _open_decision_log(path: Path) -> IO[str]:
    """The decision log opened for appending; a header line when the file is new."""
    try:
        new = not path.exists() or path.stat().st_size == 0
        handle = path.open("a", encoding="utf-8")
    except OSError as exc:
        raise ConfigError(f"Cannot write the decision log {path}: {exc.strerror}.") from None
    if new:
        handle.write("\t".join(DECISION_LOG_COLUMNS) + "\n")
        handle.flush()
    return handle


# `cttm live --config FILE`: every key is also a flag of the command (dashes or
# underscores), with its TOML type; flags given on the command line override the file.
LIVE_OPTIONS: dict[str, tuple[type, ...]] = {
    "model": (str,), "stream": (list, str), "onset_stream": (str,), "duration": (int, float),
    "timeout": (int, float), "prefix": (str,), "marker_wait_ms": (int, float),
    "plain": (bool,), "lan": (bool,), "threshold": (int, float), "min_samples": (int,),
    "holdoff_s": (int, float), "log": (str,), "status": (bool,), "warm_up": (bool,),
}


def read_live_config(path: str | Path) -> dict[str, Any]:
    """The settings of a ``live.toml`` file (keys of `LIVE_OPTIONS`), checked.

    A relative ``model`` or ``log`` path is taken from the file's folder. An unknown key,
    a value of the wrong type or a file that is not TOML is one ConfigError naming the
    file and the key.
    """
    import tomllib

    path = Path(path)
    try:
        data = tomllib.loads(path.read_text(encoding="utf-8"))
    except OSError as exc:
        raise ConfigError(f"Cannot read the live configuration {path}: {exc.strerror}.") \
            from None
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"{path} is not valid TOML ({exc}).") from None
    out: dict[str, Any] = {}
    value: Any
    for raw_key, value in data.items():
        key = raw_key.replace("-", "_")
        if key not in LIVE_OPTIONS:
            known = ", ".join(sorted(LIVE_OPTIONS))
            raise ConfigError(f"{path}: unknown key {raw_key!r}; the keys are {known}.")
        types = LIVE_OPTIONS[key]
        if (isinstance(value, bool) and bool not in types) or not isinstance(value, types):
            names = " or ".join("array of strings" if t is list else t.__name__
                                for t in types)
            raise ConfigError(f"{path}: {raw_key!r} must be {names}. Got {value!r}.")
        if key == "stream":
            value = [value] if isinstance(value, str) else value
            if not value or not all(isinstance(v, str) for v in value):
                raise ConfigError(f"{path}: 'stream' must name one or more streams.")
        if key in ("model", "log"):
            value = str((path.parent / value) if not Path(value).is_absolute() else value)
        out[key] = value
    return out
