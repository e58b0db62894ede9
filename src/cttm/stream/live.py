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

import math
import re
import threading
import time
from collections import deque
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from cttm.exceptions import ConfigError, DataError, ModelFileError
from cttm.stream.grid import SampleGrid, match_channels
from cttm.stream.lsl import DecisionOutlets, MarkerInlet, SensorInlet, configure_lsl, local_clock
from cttm.stream.modelfile import model_description
from cttm.stream.predictor import Decision, StreamingPredictor, StreamingSpec

__all__ = ["LiveLoop", "parse_marker"]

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
    """

    def __init__(self, model: Any, spec: StreamingSpec, sha256: str, streams: Sequence[str],
                 *, onset_stream: str | None = None, timeout_s: float = 5.0,
                 loopback: bool = True, prefix: str = "cttm",
                 marker_delay_s: float = 0.01, stale_after_s: float | None = None,
                 history: int = 400) -> None:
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
        self.inlets: list[SensorInlet] = []
        self.markers: MarkerInlet | None = None
        self.outlets: DecisionOutlets | None = None
        try:
            for name in streams:
                self.inlets.append(SensorInlet(name, timeout_s=timeout_s))
            if onset_stream is not None:
                self.markers = MarkerInlet(onset_stream, timeout_s=timeout_s)
            columns = match_channels(spec.channel_names,
                                     [inlet.channel_names for inlet in self.inlets])
            _check_rates(self.inlets, spec.sample_rate_hz)
            rates = [i.nominal_srate_hz for i in self.inlets if i.nominal_srate_hz > 0]
            wait = max([2.0 / spec.sample_rate_hz] + [2.0 / r for r in rates])
            self.grid = SampleGrid(columns, len(spec.channel_names), spec.sample_rate_hz,
                                   max_wait_s=wait, max_gap_s=max(2.0, 4 * wait),
                                   names=[i.name for i in self.inlets])
            self.predictor = StreamingPredictor(model, spec)
            self.outlets = DecisionOutlets(model_description(spec, sha256),
                                           sample_rate_hz=spec.sample_rate_hz, prefix=prefix)
        except BaseException:
            self.close()
            raise
        self.marker_delay_s = float(marker_delay_s) if self.markers is not None else 0.0
        self.silent_s = (max(0.2, self.grid.max_wait_s) if stale_after_s is None
                         else float(stale_after_s))
        self._last_arrival = [-math.inf] * len(self.inlets)
        self._pending: deque[_Row] = deque()
        self._marks: list[tuple[float, int, str]] = []  # (time, 0 end / 1 onset, text)
        self.decisions: deque[Decision] = deque(maxlen=50)
        self.recent_p: deque[tuple[float, float]] = deque(maxlen=history)
        self.notes: deque[str] = deque(maxlen=12)
        for inlet in self.inlets:
            if not inlet.nominal_srate_hz > 0:
                self._note(f"'{inlet.name}' announces no nominal rate; its samples are held "
                           f"onto the {spec.sample_rate_hz:g} Hz grid by their timestamps")
        self.n_rows = 0
        self.n_invalid_rows = 0
        self.n_decisions = 0
        self.latencies_s: list[float] = []  # row taken → P(give)/decision pushed
        self.end_to_end_s: list[float] = []  # row's sample timestamp → pushed (LSL clock)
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
            for i in range(len(chunk)):
                self._pending.append(_Row(float(chunk.times_s[i]), chunk.values[i],
                                          bool(chunk.valid[i]), now,
                                          chunk.restarted and i == 0))
        self._update_health()
        out: list[Decision] = []
        ready = time.monotonic() - self.marker_delay_s
        while self._pending and self._pending[0].arrived <= ready:
            out += self._process(self._pending.popleft())
        return out

    def _process(self, row: _Row) -> list[Decision]:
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
        for d in out:
            self.outlets.push_decision(d.marker(), d.time_s)
            self.decisions.append(d)
            self.n_decisions += 1
        self.outlets.push_probabilities([p], [row.time_s])
        if math.isfinite(p):
            self.latencies_s.append(time.monotonic() - started)
            self.end_to_end_s.append(local_clock() - row.time_s)
        self.n_rows += 1
        self.n_invalid_rows += int(not row.valid)
        self.last_row_time = row.time_s
        if math.isnan(self.first_row_time):
            self.first_row_time = row.time_s
        self.recent_p.append((row.time_s, p))
        return out

    def _note(self, text: str) -> None:
        self.notes.append(f"{time.strftime('%H:%M:%S')} {text}")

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

    def run(self, *, duration_s: float | None = None, idle_s: float = 0.002,
            on_tick: Callable[[LiveLoop], None] | None = None,
            tick_s: float = 0.25) -> None:
        """Poll until `stop()`, `duration_s` (wall clock) or KeyboardInterrupt."""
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
            self._stop.wait(idle_s)

    def close(self) -> None:
        """Inlets first, then outlets (liblsl tears down cleanly in that order)."""
        for inlet in self.inlets:
            inlet.close()
        if self.markers is not None:
            self.markers.close()
        if self.outlets is not None:
            self.outlets.close()
            self.outlets = None

    def __enter__(self) -> LiveLoop:
        return self

    def __exit__(self, *exc: Any) -> None:
        self.close()
