"""The live loop's endurance run ("soak"): long simulated streams with faults, through LSL.

What it does (`run_soak`; `benchmarks/bench_live.py --soak` prints it):

1. **Data.** `duration_s` of one simulated operator (subject P04's trials, end to end, at
   20 Hz; three streams ``Epoc``, ``Kinect``, ``Myo``), with the faults of `CYCLE` injected
   in every `cycle_s` (`fault_schedule`): NaN bursts on one channel, a dropout of one
   stream (its samples removed), a dropout of all streams, a forward jump of the sender's
   clock (samples keep their pace, their timestamps jump) and a rate change of one stream
   (every other sample removed: 10 Hz where 20 Hz is announced).
2. **Replay.** A child process replays the streams on loopback LSL faster than real time
   (`cttm.stream.replay.Replayer`, ``stamps="recording"``: every timestamp keeps the
   recording's timing, so the grid, the rate watch and the predictor see the data exactly
   as in real time, only sooner); the clock jumps are added to the stamps as they are
   pushed.
3. **Loop.** This process runs the `cttm.stream.live.LiveLoop` a user runs (status stream
   on, default waits), with a tap on its predictor that records, for every grid row, its
   values, whether they equal the expected ones, its validity flag and its P(give),
   into arrays allocated (and touched) before the run, so that the run's own bookkeeping
   does not grow the resident memory it measures. Its decisions stream is read back over
   LSL. Resident memory (``VmRSS``) is sampled every `rss_every_s`.
4. **Checks** (after the run):

   - *grid*: every expected grid row arrived once, with the expected values (the XDF
     reader's sample-and-hold of the faulted streams on the 20 Hz grid, restarted after
     every gap longer than the grid's `max_gap_s` in all streams, i.e. after the dropout of
     all streams and after the clock jump), the predictor was reset exactly at those
     restarts, and every row's validity flag is the rule's: a row is invalid when a
     stream's held sample is older than the grid's `max_wait_s` (the single-stream
     dropout) or a value is NaN, and, for a rate change, in
     ``[start + margin, end - margin)``. Within `margin` on either side of a rate change's
     start and end the flag is the loop's rate watch's (it needs `RATE_WINDOW` intervals
     to see the change, and flags every row of the poll in which it does, rows from
     before the change included, so which rows fall on each side depends on how samples
     were chunked); `margin` is the inlet buffer's span, the most data one poll can hold.
   - *decisions*: the loop's decisions equal, in time, label, samples used and P(give)
     (bit for bit), those of the offline streaming evaluation
     (`cttm.stream.online.stream_recording`) of the expected grid, one segment per grid
     restart (a fresh predictor, as the loop's reset), with the invalid rows as NaN (the
     predictor treats both alike) and the loop's flags inside the rate-change margins;
     the same for the offline evaluation of the rows as the loop received them (values
     and flags from the tap, a fresh predictor at each of its resets), which separates
     the loop's logic from delivery (rows lost when the loop did not run for longer than
     its inlet buffer lasts); and the decisions read back from ``<prefix>-decisions`` are
     the same markers.
   - *stale*: no decision's window holds a row whose held sample is older than
     `max_wait_s`, a NaN, or rows of two segments (a decision across a stop or a jump),
     nor, as received, a row missing, flagged invalid or after a reset of the predictor;
     decisions whose window overlaps a rate change are counted (not stale: their samples
     are at most one 10 Hz period old).
   - *memory*: the least-squares slope of RSS against stream time, in MiB per hour of
     streaming, after the first 10 % of the run (allocator and caches settling) and once
     the loop's latency history (`LATENCY_HISTORY` rows, bounded by design) is full, must
     stay under `SLOPE_BOUND_MIB_PER_H`.
   - *faults reported*: the loop's notes hold at least the stale, NaN, restart, reset,
     all-streams-stopped and rate notes the schedule implies.

What runs faster than real time, and what does not scale: timestamps carry the
recording's timing, so everything the loop computes from timestamps (the grid, stale rows
by sample age, restarts, the rate watch, the hold-off) behaves as in real time. Four
things in the loop use the wall clock: a stream may be declared stale only after
`silent_s` (0.2 s) without samples, the all-streams-stopped note needs 1 s of silence,
the inlet buffer holds `inlet_buffer_s` seconds of data (3 s for a 20-sample window),
which at speed S is 3/S s of wall time, and the status stream's period. The first two
only delay when rows are emitted during a dropout (their validity comes from timestamps);
the dropout of all streams lasts 60 s of data so that its note still appears up to 60×;
the buffer is the real limit: a loop that stalls longer than 3/S s loses samples, which
the grid check reports.
"""

from __future__ import annotations

import itertools
import math
import multiprocessing as mp
import os
import re
import resource
import time
import uuid
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from cttm.data.segment import Recording
from cttm.data.synthetic import SimulatorConfig, simulate_trial
from cttm.stream.live import LATENCY_HISTORY, LiveLoop, inlet_buffer_s
from cttm.stream.online import stream_recording
from cttm.stream.replay import Replayer, ReplayStream, streams_from_recording

RATE_HZ = 20.0
STREAMS = ("Epoc", "Kinect", "Myo")
SUBJECT = "P04"  # not one of the subjects bench_live trains on (P01-P03)
MIN_CYCLE_S = 180.0
SLOPE_BOUND_MIB_PER_H = 2.0
WARM_FRACTION = 0.1  # the first part of the run left out of the slope

# One cycle of faults: (fraction of the cycle, kind, seconds, stream, channel). A
# clock jump's seconds are the jump; a rate change keeps every other sample (10 Hz).
CYCLE = (
    (0.05, "nan", 1.5, "Myo", "Myo.emg3"),
    (0.12, "stream_dropout", 12.0, "Kinect", ""),
    (0.25, "nan", 0.5, "Epoc", "Epoc.AF3"),
    (0.30, "all_dropout", 60.0, "", ""),
    (0.72, "nan", 3.0, "Kinect", "Kinect.lean_x"),
    (0.78, "clock_jump", 10.0, "", ""),
    (0.85, "rate_change", 15.0, "Myo", ""),
)


@dataclass(frozen=True)
class Fault:
    """One injected fault; `start_s` in recording time (before clock jumps)."""

    kind: str
    start_s: float
    duration_s: float
    stream: str = ""
    channel: str = ""

    def describe(self) -> str:
        what = {"nan": f"NaN burst on {self.channel}, {self.duration_s:g} s",
                "stream_dropout": f"dropout of {self.stream}, {self.duration_s:g} s",
                "all_dropout": f"dropout of all streams, {self.duration_s:g} s",
                "clock_jump": f"clock jump +{self.duration_s:g} s",
                "rate_change": f"{self.stream} at 10 Hz for {self.duration_s:g} s"}
        return f"{self.start_s:8.1f} s  {what[self.kind]}"


def fault_schedule(duration_s: float, cycle_s: float) -> list[Fault]:
    """The faults of `CYCLE` in each whole cycle of `duration_s`, on the sample grid."""
    if cycle_s < MIN_CYCLE_S:
        raise ValueError(f"A fault cycle must last at least {MIN_CYCLE_S:g} s (its faults "
                         f"do not overlap then). Got {cycle_s:g} s.")
    n_cycles = int(duration_s // cycle_s + 1e-9)
    if n_cycles < 1:
        raise ValueError(f"The soak ({duration_s:g} s) is shorter than one fault cycle "
                         f"({cycle_s:g} s).")
    return [Fault(kind, round((c * cycle_s + frac * cycle_s) * RATE_HZ) / RATE_HZ, seconds,
                  stream, channel)
            for c in range(n_cycles) for frac, kind, seconds, stream, channel in CYCLE]


def soak_recording(duration_s: float, *, seed: int = 0) -> Recording:
    """`duration_s` of simulated subject `SUBJECT`: trials 1, 2, ... end to end."""
    n = round(duration_s * RATE_HZ)
    cfg = SimulatorConfig(n_subjects=int(SUBJECT[1:]), n_trials=max(2, math.ceil(
        duration_s / 40.0) + 1))  # trials last 60-80 s
    parts, total = [], 0
    for trial in range(1, cfg.n_trials + 1):
        rec, _ = simulate_trial(SUBJECT, trial, cfg, seed=seed)
        parts.append(rec.signals)
        total += rec.n_samples
        if total >= n:
            break
    if total < n:
        raise RuntimeError(f"{cfg.n_trials} simulated trials hold {total} samples, fewer "
                           f"than the {n} asked for.")
    return Recording(signals=np.concatenate(parts)[:n], channel_names=rec.channel_names,
                     sample_rate_hz=RATE_HZ, subject=SUBJECT, trial="soak")


@dataclass(frozen=True, eq=False)
class SoakData:
    """The faulted streams (recording time) and the clock jumps (recording time, jump)."""

    streams: list[ReplayStream]
    jumps: np.ndarray  # (k, 2)
    faults: list[Fault]
    duration_s: float

    def stamp_times(self, times_s: np.ndarray) -> np.ndarray:
        """Recording times → the times the sender stamps (clock jumps added)."""
        t = np.asarray(times_s, dtype=np.float64)
        out = t.copy()
        for at, jump in self.jumps:
            out[t >= at - 1e-9] += jump
        return out


def soak_data(duration_s: float, cycle_s: float, *, seed: int = 0) -> SoakData:
    """The soak's streams with every fault of `fault_schedule` injected."""
    faults = fault_schedule(duration_s, cycle_s)
    rec = soak_recording(duration_s, seed=seed)
    out = []
    for stream in streams_from_recording(rec):
        t = stream.times_s
        keep = np.ones(t.size, dtype=bool)
        values = np.array(stream.values, dtype=np.float64)
        for f in faults:
            span = (t >= f.start_s - 1e-9) & (t < f.start_s + f.duration_s - 1e-9)
            if f.kind == "all_dropout" or (f.kind == "stream_dropout"
                                           and f.stream == stream.name):
                keep &= ~span
            elif f.kind == "rate_change" and f.stream == stream.name:
                index = np.flatnonzero(span)
                keep[index[1::2]] = False
            elif f.kind == "nan" and f.channel.startswith(stream.name + "."):
                col = stream.channel_labels.index(f.channel.split(".", 1)[1])
                values[span, col] = np.nan
        out.append(ReplayStream(stream.name, stream.type, stream.channel_labels,
                                stream.nominal_srate_hz, stream.channel_format, t[keep],
                                values[keep]))
    jumps = np.array([(f.start_s, f.duration_s) for f in faults if f.kind == "clock_jump"],
                     dtype=np.float64).reshape(-1, 2)
    return SoakData(out, jumps, faults, float(duration_s))


# -- the replay child ------------------------------------------------------------------

class _JumpingOutlet:
    """An outlet whose sender clock jumps: stamps from each jump's time on carry it."""

    def __init__(self, outlet: Any, player: Replayer, data: SoakData, shift: Any) -> None:
        self.outlet, self.player, self.data, self.shift = outlet, player, data, shift

    def _stamps(self, stamps: Sequence[float]) -> list[float]:
        offset = self.player.time_offset_s  # LSL time − recording time (set by run)
        if math.isnan(self.shift.value):
            self.shift.value = offset  # before the first sample leaves
        t = np.asarray(stamps, dtype=np.float64) - offset
        return [float(s) for s in self.data.stamp_times(t) + offset]

    def push_chunk(self, values: Any, stamps: Sequence[float]) -> None:
        self.outlet.push_chunk(values, self._stamps(stamps))

    def push_sample(self, value: Any, stamp: float) -> None:
        self.outlet.push_sample(value, self._stamps([stamp])[0])


class _JumpingReplayer(Replayer):
    """`Replayer` with the soak's clock jumps added to the stamps as they are pushed (the
    samples keep their pace; only the sender's clock jumps)."""

    def __init__(self, data: SoakData, shift: Any, *, speed: float) -> None:
        super().__init__(data.streams, speed=speed, stamps="recording")
        self._data, self._shift = data, shift

    def open(self) -> None:
        super().open()
        self._outlets = [o if isinstance(o, _JumpingOutlet) else
                         _JumpingOutlet(o, self, self._data, self._shift)
                         for o in self._outlets]


def _replay_child(session: str, duration_s: float, cycle_s: float, seed: int, speed: float,
                  ready: Any, go: Any, finished: Any, shift: Any, child_cpu: Any) -> None:
    from cttm.stream.lsl import configure_lsl

    configure_lsl(loopback=True, session_id=session)
    player = _JumpingReplayer(soak_data(duration_s, cycle_s, seed=seed), shift, speed=speed)
    player.open()
    ready.set()
    try:
        if go.wait(120):
            player.run(lead_in_s=0.3)
        finished.set()
        time.sleep(2.0)  # the outlets stay until the loop has drained them
    finally:
        r = resource.getrusage(resource.RUSAGE_SELF)
        child_cpu.value = r.ru_utime + r.ru_stime
        player.close()


# -- the expected grid -----------------------------------------------------------------

@dataclass(frozen=True, eq=False)
class ExpectedGrid:
    """The grid rows the loop should emit, on the lattice k = stamp time × rate.

    present[k]: a row is due at k; values[k]: its values (model order); fresh[k]: every
    stream's held sample is at most `max_wait_s` old; finite[k]; segment[k]: which run of
    rows between grid restarts (-1: none); starts: the first row of each segment;
    rate_core[k], rate_margin[k]: inside a rate change (its margins excluded) / within
    `margin_s` on either side of its start or end.
    """

    present: np.ndarray
    values: np.ndarray
    fresh: np.ndarray
    finite: np.ndarray
    segment: np.ndarray
    starts: np.ndarray
    rate_core: np.ndarray
    rate_margin: np.ndarray
    rate_span: np.ndarray
    margin_s: float

    @property
    def valid(self) -> np.ndarray:
        return self.present & self.fresh & self.finite & ~self.rate_core


def expected_grid(data: SoakData, channel_names: Sequence[str], *, max_wait_s: float,
                  max_gap_s: float, margin_s: float) -> ExpectedGrid:
    """The rows `cttm.stream.grid.SampleGrid` should emit for `data` (module docstring),
    computed from the stream data alone by the XDF reader's rule."""
    tol = 1e-9
    stamps = [data.stamp_times(s.times_s) for s in data.streams]
    every = np.unique(np.concatenate(stamps))
    cuts = np.flatnonzero(np.diff(every) > max_gap_s)
    bounds = zip(np.r_[every[0], every[cuts + 1]], np.r_[every[cuts], every[-1]],
                 strict=True)
    n = round(float(every[-1]) * RATE_HZ) + 1
    present = np.zeros(n, dtype=bool)
    segment = np.full(n, -1, dtype=np.int64)
    starts = []
    for i, (lo, hi) in enumerate(bounds):
        first = max(float(t[(t >= lo - tol) & (t <= hi + tol)][0]) for t in stamps)
        last = min(float(t[(t >= lo - tol) & (t <= hi + tol)][-1]) for t in stamps)
        k0, k1 = round(first * RATE_HZ), round(last * RATE_HZ)
        present[k0:k1 + 1] = True
        segment[k0:k1 + 1] = i
        starts.append(k0)
    grid = np.arange(n) / RATE_HZ
    index = {name: m for m, name in enumerate(channel_names)}
    values = np.full((n, len(channel_names)), np.nan)
    fresh = np.ones(n, dtype=bool)
    for s, t in zip(data.streams, stamps, strict=True):
        held = np.searchsorted(t, grid + tol, side="right") - 1
        has = held >= 0
        cols = [index[f"{s.name}.{label}"] for label in s.channel_labels]
        values[np.ix_(np.flatnonzero(has), cols)] = np.asarray(s.values)[held[has]]
        age = np.where(has, grid - t[np.maximum(held, 0)], np.inf)
        fresh &= age <= max_wait_s + tol
    finite = np.isfinite(values).all(axis=1)
    rate_core = np.zeros(n, dtype=bool)
    rate_margin = np.zeros(n, dtype=bool)
    rate_span = np.zeros(n, dtype=bool)
    for f in data.faults:
        if f.kind != "rate_change":
            continue
        lo, hi = data.stamp_times(np.array([f.start_s, f.start_s + f.duration_s]))
        k_lo, k_hi, k_m = round(lo * RATE_HZ), round(hi * RATE_HZ), round(margin_s * RATE_HZ)
        rate_span[k_lo:k_hi] = True
        rate_core[k_lo + k_m:k_hi - k_m] = True
        rate_margin[max(0, k_lo - k_m):k_lo + k_m] = True
        rate_margin[k_hi - k_m:k_hi + k_m] = True
    return ExpectedGrid(present, values, fresh, finite, segment, np.asarray(starts),
                        rate_core, rate_margin & present, rate_span, margin_s)


# -- the tap on the loop's predictor ---------------------------------------------------

class _Tap:
    """Records every row the loop's predictor is given, into arrays made before the run."""

    def __init__(self, loop: LiveLoop, grid: ExpectedGrid, shift: Any) -> None:
        n = grid.present.size
        self.grid, self.shift_value = grid, shift
        self.offset: float | None = None
        self.seen = np.zeros(n, dtype=np.int32)
        self.valid = np.zeros(n, dtype=bool)
        self.values_ok = np.zeros(n, dtype=bool)
        self.values = np.full(grid.values.shape, np.nan)  # the rows as received
        self.reset_at = np.zeros(n, dtype=bool)
        self.p = np.full(n, np.nan)
        self.dec_k = np.full(n, -1, dtype=np.int64)
        self.dec_p = np.full(n, np.nan)
        self.dec_n = np.zeros(n, dtype=np.int64)
        self.dec_label = np.zeros(n, dtype=np.int64)
        self.n_decisions = 0
        self.n_rows = 0
        self.n_outside = 0
        self.n_finite = 0
        self._pending_reset = False
        predictor = loop.predictor
        self._step, self._reset = predictor.step, predictor.reset
        predictor.step = self.step
        predictor.reset = self.reset

    def lattice(self, time_s: float) -> int:
        if self.offset is None:
            self.offset = float(self.shift_value.value)
            if not math.isfinite(self.offset):
                raise RuntimeError("a row arrived before the replay reported its clock")
        return round((time_s - self.offset) * RATE_HZ)

    def reset(self) -> None:
        self._pending_reset = True
        self._reset()

    def step(self, sample: np.ndarray, time_s: float, valid: bool = True) -> tuple[float, Any]:
        k = self.lattice(time_s)
        inside = 0 <= k < self.seen.size
        if inside:
            on_time = abs(time_s - self.offset - k / RATE_HZ) < 1e-6
            row = np.asarray(sample, dtype=np.float64)
            self.values[k] = row
            self.values_ok[k] = on_time and np.array_equal(row, self.grid.values[k],
                                                           equal_nan=True)
        p, decision = self._step(sample, time_s, valid)
        self.n_rows += 1
        if inside:
            self.seen[k] += 1
            self.valid[k] = valid
            self.p[k] = p
            self.reset_at[k] = self._pending_reset
        else:
            self.n_outside += 1
        self._pending_reset = False
        self.n_finite += int(math.isfinite(p))
        if decision is not None and self.n_decisions < self.dec_k.size:
            i = self.n_decisions
            self.dec_k[i] = self.lattice(decision.time_s)
            self.dec_p[i], self.dec_n[i] = decision.p_give, decision.n_samples
            self.dec_label[i] = decision.label
            self.n_decisions += 1
        return p, decision


# -- the run ---------------------------------------------------------------------------

def session_id() -> str:
    """The loopback session of this process's liblsl (configured here if it is not yet)."""
    from cttm.stream.lsl import configure_lsl

    path = configure_lsl(loopback=True, session_id=f"soak-{uuid.uuid4().hex[:8]}")
    found = re.search(r"^SessionID = (\S+)$", path.read_text(encoding="utf-8"), re.M) \
        if path is not None else None
    if found is None:
        raise RuntimeError("liblsl is not configured for loopback in this process")
    return found.group(1)


def _rss_kib() -> int:
    with open("/proc/self/status", encoding="ascii") as handle:
        for line in handle:
            if line.startswith("VmRSS:"):
                return int(line.split()[1])
    return -1


def _cpu_s() -> float:
    r = resource.getrusage(resource.RUSAGE_SELF)
    return r.ru_utime + r.ru_stime


NOTE_KINDS = {  # what the loop notes → a regular expression for it
    "stream stale": r"' is stale \(",
    "stream back": r"' is back$",
    "NaN/inf": r"NaN/inf",
    "grid restarted": r"grid restarted",
    "predictor reset": r"predictor reset",
    "all streams stopped": r"all streams stopped",
    "streams back": r"streams are back after",
    "rate off": r"now arrives at",
    "rate back": r"' is back at ",
    "clock back": r"clock went back|clock reset",
}


def expected_notes(faults: Sequence[Fault]) -> dict[str, int]:
    """The fewest notes of each kind the faults must give."""
    count = {kind: sum(f.kind == kind for f in faults) for kind in
             ("nan", "stream_dropout", "all_dropout", "clock_jump", "rate_change")}
    restarts = count["all_dropout"] + count["clock_jump"]
    return {"stream stale": count["stream_dropout"], "stream back": count["stream_dropout"],
            "NaN/inf": count["nan"], "grid restarted": restarts, "predictor reset": restarts,
            "all streams stopped": count["all_dropout"], "streams back": count["all_dropout"],
            "rate off": count["rate_change"], "rate back": count["rate_change"],
            "clock back": 0}


def _slope_per_hour(hours: np.ndarray, mib: np.ndarray) -> float:
    if hours.size < 3 or np.ptp(hours) <= 0:
        return math.nan
    return float(np.polyfit(hours, mib, 1)[0])


def _pct(values: np.ndarray) -> dict[str, float]:
    if values.size == 0:
        return {"p50_ms": math.nan, "p99_ms": math.nan, "max_ms": math.nan, "n": 0}
    ms = values * 1e3
    return {"p50_ms": float(np.percentile(ms, 50)), "p99_ms": float(np.percentile(ms, 99)),
            "max_ms": float(ms.max()), "n": int(ms.size)}


@dataclass(eq=False)
class SoakRun:
    """What one soak recorded: the data, the expected grid, the tap's arrays, the loop's
    notes counted by kind, RSS samples (stream time s, KiB), latencies and the run's
    figures (wall, CPU, speed, load)."""

    spec: Any
    data: SoakData
    grid: ExpectedGrid
    tap: _Tap
    notes: dict[str, int]
    n_notes: int
    rss: np.ndarray
    latencies: np.ndarray
    markers: int
    markers_differ: int
    figures: dict[str, Any]


def run_soak(model: Any, spec: Any, *, duration_s: float = 3600.0, cycle_s: float = 600.0,
             speed: float = 10.0, seed: int = 0, rss_every_s: float = 1.0,
             progress: Callable[[float, float], None] | None = None,
             slope_bound_mib_per_h: float = SLOPE_BOUND_MIB_PER_H) -> dict[str, Any]:
    """`replay_through_loop`, then `soak_report`: every figure and ``failures``, the
    checks that failed (empty: the soak passed)."""
    run = replay_through_loop(model, spec, duration_s=duration_s, cycle_s=cycle_s,
                              speed=speed, seed=seed, rss_every_s=rss_every_s,
                              progress=progress)
    return soak_report(run, model, slope_bound_mib_per_h=slope_bound_mib_per_h)


def replay_through_loop(model: Any, spec: Any, *, duration_s: float, cycle_s: float,
                        speed: float, seed: int = 0, rss_every_s: float = 1.0,
                        progress: Callable[[float, float], None] | None = None) -> SoakRun:
    """Replay `duration_s` of faulted streams at `speed` through a `LiveLoop` running
    `model` (window mode) and record what it did (module docstring).
    `progress(done_s, total_s)` is called with the stream time replayed."""
    if spec.mode != "window":
        raise ValueError("The soak runs window-mode models (no onset stream).")
    session = session_id()
    data = soak_data(duration_s, cycle_s, seed=seed)
    ctx = mp.get_context("spawn")
    ready, go, finished = ctx.Event(), ctx.Event(), ctx.Event()
    shift, child_cpu = ctx.Value("d", math.nan), ctx.Value("d", math.nan)
    child = ctx.Process(target=_replay_child, args=(session, duration_s, cycle_s, seed, speed,
                                                    ready, go, finished, shift, child_cpu))
    load_before = os.getloadavg()
    child.start()
    loop = decisions_in = None
    try:
        if not ready.wait(120):
            raise RuntimeError("the replay process did not start")
        prefix = f"soak-{uuid.uuid4().hex[:6]}"
        loop = LiveLoop(model, spec, "soak", list(STREAMS), timeout_s=10.0, prefix=prefix)
        margin_s = float(inlet_buffer_s(spec))
        grid = expected_grid(data, spec.channel_names, max_wait_s=loop.grid.max_wait_s,
                             max_gap_s=loop.grid.max_gap_s, margin_s=margin_s)
        tap = _Tap(loop, grid, shift)
        from cttm.stream.lsl import MarkerInlet

        decisions_in = MarkerInlet(f"{prefix}-decisions", timeout_s=10.0)
        n_expected = int(grid.present.sum())
        wall_bound = duration_s / speed * 2.0 + 60.0
        n_rss = int(wall_bound / rss_every_s) + 16
        rss = np.full((n_rss, 2), np.nan)  # (stream time s, RSS KiB)
        latencies = np.full(grid.present.size, np.nan)
        state = {"rss": 0, "lat": 0, "lat_seen": 0, "markers": 0, "marker_bad": 0,
                 "finished_at": math.nan, "next_rss": 0.0, "note": 0, "last_tick": math.nan,
                 "max_gap": 0.0, "history_full_s": math.nan, "next_slow": 0.0}
        notes = dict.fromkeys(NOTE_KINDS, 0)
        cpu0 = _cpu_s()
        wall0 = time.monotonic()

        def tick(lp: LiveLoop, *, final: bool = False) -> None:
            """Called after every poll: the stall watch and the latency drain; the rest
            about every 0.1 s."""
            now = time.monotonic()
            if math.isfinite(state["last_tick"]) and not final:  # the loop's longest pause
                state["max_gap"] = max(state["max_gap"], now - state["last_tick"])
            state["last_tick"] = now
            if math.isnan(state["history_full_s"]) and tap.n_finite >= LATENCY_HISTORY:
                state["history_full_s"] = (now - wall0) * speed
            new = tap.n_finite - state["lat_seen"]  # rows predicted since the last tick
            if new > 0:
                got = list(itertools.islice(reversed(lp.latencies_s), new))[::-1]
                i = state["lat"]
                latencies[i:i + len(got)] = got
                state["lat"] += len(got)
                state["lat_seen"] = tap.n_finite
            if now < state["next_slow"] and not final:
                return
            state["next_slow"] = now + 0.1
            if lp.n_notes > state["note"]:  # the log keeps the last 1000
                fresh = [text for number, text in lp.note_log if number > state["note"]]
                for text in fresh:
                    for kind, rx in NOTE_KINDS.items():
                        notes[kind] += bool(re.search(rx, text))
                state["note"] = lp.n_notes
            for stamp, text in decisions_in.pull():
                i = state["markers"]
                ok = i < tap.n_decisions and text.split()[0] == "give" and \
                    round((stamp - tap.offset) * RATE_HZ) == tap.dec_k[i] and \
                    f"n={tap.dec_n[i]}" in text
                state["markers"] += 1
                state["marker_bad"] += int(not ok)
            if now >= state["next_rss"] and state["rss"] < n_rss:
                rss[state["rss"]] = ((now - wall0) * speed, _rss_kib())
                state["rss"] += 1
                state["next_rss"] = now + rss_every_s
            if progress is not None:
                progress(min(duration_s, (now - wall0) * speed), duration_s)
            if finished.is_set():
                if math.isnan(state["finished_at"]):
                    state["finished_at"] = now
                if tap.n_rows >= n_expected or now - state["finished_at"] > 3.0:
                    lp.stop()

        go.set()
        loop.run(duration_s=wall_bound, on_tick=tick, tick_s=0.0)  # a tick every poll
        wall = time.monotonic() - wall0
        cpu = _cpu_s() - cpu0
        time.sleep(0.3)
        tick(loop, final=True)  # the last latencies and decision markers
    finally:
        if decisions_in is not None:
            decisions_in.close()  # inlets before outlets
        if loop is not None:
            loop.close()
        child.join(timeout=60)
        if child.is_alive():
            child.terminate()
            child.join(timeout=10)
    load_after = os.getloadavg()
    return SoakRun(spec, data, grid, tap, notes, loop.n_notes, rss[:state["rss"]],
                   latencies[:state["lat"]], state["markers"], state["marker_bad"],
                   {"wall": wall, "cpu": cpu, "child_cpu": float(child_cpu.value),
                    "speed": speed, "cycle_s": cycle_s, "longest_stall_s": state["max_gap"],
                    "buffer_wall_s": margin_s / speed,
                    "history_full_s": state["history_full_s"],
                    "load": (load_before[0], load_after[0])})


def offline_decisions(model: Any, spec: Any, grid: ExpectedGrid,
                      valid: np.ndarray) -> list[tuple[int, int, float, int]]:
    """The offline streaming evaluation of the expected grid: (lattice k, label, P(give),
    samples used) of every decision, one fresh predictor per segment, rows not `valid`
    as NaN."""
    out = []
    for start in grid.starts:
        k = np.flatnonzero(grid.segment == grid.segment[start])
        signals = grid.values[k].copy()
        signals[~valid[k]] = np.nan
        rec = Recording(signals=signals, channel_names=tuple(spec.channel_names),
                        sample_rate_hz=RATE_HZ, subject=SUBJECT, trial="soak",
                        start_time_s=float(k[0]) / RATE_HZ)
        _, decisions = stream_recording(model, spec, rec)
        out += [(round(d.time_s * RATE_HZ), d.label, d.p_give, d.n_samples)
                for d in decisions]
    return out


def received_decisions(model: Any, spec: Any, tap: _Tap) -> list[tuple[int, int, float, int]]:
    """The offline streaming evaluation of the rows as the loop received them (values and
    validity flags from the tap), one fresh predictor from each of the loop's resets."""
    k = np.flatnonzero(tap.seen == 1)
    if k.size == 0:
        return []
    cut = np.flatnonzero(tap.reset_at[k][1:] | (np.diff(k) != 1)) + 1
    out = []
    for part in np.split(k, cut):
        signals = tap.values[part].copy()
        signals[~tap.valid[part]] = np.nan
        rec = Recording(signals=signals, channel_names=tuple(spec.channel_names),
                        sample_rate_hz=RATE_HZ, subject=SUBJECT, trial="soak",
                        start_time_s=float(part[0]) / RATE_HZ)
        _, decisions = stream_recording(model, spec, rec)
        out += [(round(d.time_s * RATE_HZ), d.label, d.p_give, d.n_samples)
                for d in decisions]
    return out


def _compare(live: list, offline: list) -> dict[str, Any]:
    live_at = {d[0]: d for d in live}
    off_at = {d[0]: d for d in offline}
    only_live = sorted(set(live_at) - set(off_at))
    only_off = sorted(set(off_at) - set(live_at))
    differ = [k for k in set(live_at) & set(off_at) if live_at[k] != off_at[k]]
    both = sorted(set(live_at) & set(off_at))
    return {"live": len(live), "offline": len(offline), "only_live": len(only_live),
            "only_offline": len(only_off), "differ": len(differ),
            "max_abs_dp": max((abs(live_at[k][2] - off_at[k][2]) for k in both),
                              default=0.0),
            "first_mismatches_s": [k / RATE_HZ for k in
                                   sorted(only_live + only_off + differ)[:10]]}


def soak_report(soak: SoakRun, model: Any, *,
                slope_bound_mib_per_h: float = SLOPE_BOUND_MIB_PER_H) -> dict[str, Any]:
    """Check a soak (module docstring) against the offline streaming evaluation of
    `model`: every figure, and ``failures``, the checks that failed (empty: passed)."""
    spec, data, grid, tap = soak.spec, soak.data, soak.grid, soak.tap
    rss, latencies = soak.rss, soak.latencies
    run = dict(soak.figures, bound=slope_bound_mib_per_h)
    seen = tap.seen > 0
    check = grid.present & seen
    # validity: the rule, except in the rate-change margins where the loop's watch decides
    outside = check & ~grid.rate_margin
    rows = {
        "expected": int(grid.present.sum()),
        "seen": int(seen.sum()),
        "missing": int((grid.present & ~seen).sum()),
        "unexpected": int((seen & ~grid.present).sum()) + tap.n_outside,
        "repeated": int((tap.seen > 1).sum()),
        "values_differ": int((check & ~tap.values_ok).sum()),
        "validity_differs": int((outside & (tap.valid != grid.valid)).sum()),
        "invalid": int((check & ~tap.valid).sum()),
        "invalid_in_rate_margins": int((check & grid.rate_margin & ~tap.valid).sum()),
        "resets_misplaced": int((tap.reset_at != np.isin(np.arange(tap.seen.size),
                                                           grid.starts[1:])).sum()),
    }
    where = {"missing": grid.present & ~seen,
             "unexpected": seen & ~grid.present,
             "values_differ": check & ~tap.values_ok,
             "validity_differs": outside & (tap.valid != grid.valid)}
    rows["first_at_s"] = {key: [round(float(k) / RATE_HZ, 2) for k in np.flatnonzero(m)[:5]]
                          for key, m in where.items() if m.any()}
    offline_valid = np.where(grid.rate_margin, tap.valid, grid.valid) & grid.present
    offline = offline_decisions(model, spec, grid, offline_valid)
    n_live = tap.n_decisions
    live = [(int(tap.dec_k[i]), int(tap.dec_label[i]), float(tap.dec_p[i]),
             int(tap.dec_n[i])) for i in range(n_live)]
    against_recording = _compare(live, offline)
    against_received = _compare(live, received_decisions(model, spec, tap))
    # stale: a decision's window holds a row that is stale or non-finite by the
    # recording, rows of two segments, or, as the loop received them, a row it did not
    # get once, one it flagged invalid, or a reset after the window's first row
    W = int(spec.window_samples)
    stale, off_rate = [], 0
    for k, *_ in live:
        window = np.arange(k - W + 1, k + 1)
        inside = window.min() >= 0 and window.max() < grid.present.size
        ok = inside and bool(grid.present[window].all() and grid.fresh[window].all()
                             and grid.finite[window].all()
                             and np.unique(grid.segment[window]).size == 1
                             and (tap.seen[window] == 1).all() and tap.valid[window].all()
                             and not tap.reset_at[window[1:]].any())
        if not ok:
            stale.append(k)
        elif grid.rate_span[window].any():
            off_rate += 1
    reported = soak.notes
    wanted = expected_notes(data.faults)
    notes_short = {k: (reported[k], v) for k, v in wanted.items()
                   if (reported[k] < v if k != "clock back" else reported[k] > 0)}
    hours, mib = rss[:, 0] / 3600.0, rss[:, 1] / 1024.0
    # the slope from when the loop's bounded latency history is full and after the first
    # WARM_FRACTION of the run
    full_s = run["history_full_s"] if math.isfinite(run["history_full_s"]) else math.inf
    warm_h = max(WARM_FRACTION * data.duration_s, full_s) / 3600.0
    warm = hours >= warm_h
    slope = _slope_per_hour(hours[warm], mib[warm])
    slope_all = _slope_per_hour(hours, mib)
    wall = run["wall"]
    out: dict[str, Any] = {
        "duration_s": data.duration_s, "cycle_s": run["cycle_s"], "speed": run["speed"],
        "method": spec.method, "window_samples": W, "hop_samples": spec.hop_samples,
        "policy": spec.policy.describe(),
        "faults": [f.describe().strip() for f in data.faults],
        "wall_s": wall,
        "achieved_speed": (data.duration_s / wall) if wall > 0 else math.nan,
        "load_average_1min": {"before": run["load"][0], "after": run["load"][1]},
        "rows": rows,
        "decisions": dict(against_recording, received_on_lsl=soak.markers,
                          lsl_markers_differ=soak.markers_differ + abs(soak.markers - n_live)),
        "decisions_on_received_rows": against_received,
        "stale_decisions": len(stale), "stale_at": stale[:10],
        "decisions_overlapping_rate_change": off_rate,
        "notes": {"reported": reported, "expected_at_least": wanted,
                  "total": soak.n_notes},
        "rss_mib": {"start": float(mib[0]) if mib.size else math.nan,
                    "end": float(mib[-1]) if mib.size else math.nan,
                    "max": float(mib.max()) if mib.size else math.nan,
                    "samples": int(mib.size),
                    "slope_per_stream_hour": slope,
                    "slope_from_stream_s": warm_h * 3600.0,
                    "slope_per_stream_hour_whole_run": slope_all,
                    "slope_per_wall_hour": slope * run["speed"] if math.isfinite(slope)
                    else math.nan,
                    "bound_per_stream_hour": run["bound"]},
        "rss_trace": [[round(float(h), 5), round(float(m), 3)] for h, m in zip(
            hours, mib, strict=True)],
        "latency_row_to_push": _pct(latencies),
        "longest_stall_ms": run["longest_stall_s"] * 1e3,
        "inlet_buffer_wall_ms": run["buffer_wall_s"] * 1e3,
        "cpu_share_loop": run["cpu"] / wall if wall > 0 else math.nan,
        "cpu_share_replay": run["child_cpu"] / wall if wall > 0 else math.nan,
    }
    failures = []
    for key in ("missing", "unexpected", "repeated", "values_differ", "validity_differs",
                "resets_misplaced"):
        if rows[key]:
            failures.append(f"grid: {rows[key]} rows {key.replace('_', ' ')}")
    for key, what in (("decisions", "the recording"),
                      ("decisions_on_received_rows", "the rows as received")):
        d = out[key]
        if d["only_live"] or d["only_offline"] or d["differ"]:
            failures.append(f"decisions against {what}: {d['only_live']} only live, "
                            f"{d['only_offline']} only offline, {d['differ']} differ")
    d = out["decisions"]
    if d["lsl_markers_differ"]:
        failures.append(f"decisions stream: {d['lsl_markers_differ']} markers differ")
    if stale:
        failures.append(f"{len(stale)} decisions from stale data")
    for kind, (got, want) in notes_short.items():
        expected = "0" if kind == "clock back" else f"at least {want}"
        failures.append(f"notes: {got} '{kind}' (expected {expected})")
    if not (math.isfinite(slope) and slope <= run["bound"]):
        failures.append(f"memory: RSS slope {slope:.2f} MiB per stream hour (bound "
                        f"{run['bound']:g})")
    if n_live == 0:
        failures.append("no decision at all: nothing was compared")
    out["failures"] = failures
    return out
