"""Put live sensor streams onto the model's sample grid by causal sample-and-hold.

The rule is the XDF reader's (`cttm.data.xdf.sample_and_hold`): the value at grid time g
is each stream's last sample with time ≤ g. The grid starts at the latest first sample of
all streams and steps by 1 / rate (g_k = g_0 + k / rate, as `read_xdf` builds it), so a
recording replayed through LSL lands on the same grid as the same file read offline.

A grid instant is emitted once every stream has a sample at or after it (nothing later
can change it). Faults never stop the grid and never pass silently; everything works on
timestamps (data time), not on the wall clock, so it behaves the same at any replay speed:

- a stream that stops: once another stream is `max_wait_s` ahead of the next instant,
  that instant is emitted with the stale stream's held values and marked invalid, for as
  long as the stream stays away (once it is silent for more than `max_gap_s`, these rows
  trail the others by `max_gap_s`: the grid keeps moving, the other streams' samples do
  not pile up, and the rows do not depend on when the stream's return arrives);
- NaN or ±inf in a sample: the grid rows holding it are marked invalid;
- a clock that jumps back: samples not later than the stream's last one are dropped and
  counted; a jump ahead (or a pause) of more than `max_gap_s` for every stream restarts
  the grid there, whatever the streams' phases, and the first rows after it are flagged
  (`GridChunk.restarted`), so nothing is ever filled across such a gap;
- a stream that comes back: its new samples are used as soon as they arrive.

Invalid rows reach the predictor flagged, which makes no decision from them
(`cttm.stream.predictor`).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from cttm.data.xdf import sample_and_hold
from cttm.exceptions import ConfigError, DataError

__all__ = ["GridChunk", "SampleGrid", "match_channels"]

_TOLERANCE_S = 1e-9  # as the XDF reader: float64 LSL times vs a grid built by addition


def match_channels(model_channels: Sequence[str],
                   stream_channels: Sequence[Sequence[str]]) -> list[np.ndarray]:
    """For each stream, the model column of each of its channels (−1: not used).

    Raises
    ------
    DataError
        A model channel no stream carries (names them), or one carried twice.
    """
    where: dict[str, tuple[int, int]] = {}
    for s, names in enumerate(stream_channels):
        for c, name in enumerate(names):
            if name in where:
                raise DataError(f"Channel {name!r} is carried by two streams; pass only one.")
            where[name] = (s, c)
    missing = [c for c in model_channels if c not in where]
    if missing:
        shown = ", ".join(repr(c) for c in missing[:8]) + (" ..." if len(missing) > 8 else "")
        raise DataError(
            f"{len(missing)} channel(s) the model needs are in none of the streams: {shown}. "
            "Channels are named '<stream name>.<channel label>'; pass the streams the model "
            "was trained on (--stream)."
        )
    columns = [np.full(len(names), -1, dtype=np.int64) for names in stream_channels]
    for m, name in enumerate(model_channels):
        s, c = where[name]
        columns[s][c] = m
    return columns


@dataclass
class GridChunk:
    """Grid rows emitted by one `SampleGrid.push`/`poll`.

    times_s : (k,) grid times; values : (k, M) in the model's channel order;
    valid : (k,) False where a stream was stale or a value non-finite;
    restarted : the grid restarted before the first of these rows (clock jump or common
    pause), also when the restart itself came with an earlier chunk that had no rows;
    notes : what happened.
    """

    times_s: np.ndarray
    values: np.ndarray
    valid: np.ndarray
    restarted: bool = False
    notes: list[str] = field(default_factory=list)

    def __len__(self) -> int:
        return int(self.times_s.size)


class SampleGrid:
    """Causal sample-and-hold of several streams onto one grid (module docstring).

    Parameters
    ----------
    columns : list of int arrays
        From `match_channels`: per stream, the model column of each channel.
    n_channels : int
        M, the model's channel count.
    sample_rate_hz : float
        The model's rate.
    max_wait_s : float
        How far another stream may run ahead before a silent stream counts as stale.
    max_gap_s : float
        A jump of every stream beyond this restarts the grid instead of filling it.
    names : sequence of str, optional
        Stream names for notes.
    """

    def __init__(self, columns: Sequence[np.ndarray], n_channels: int, sample_rate_hz: float,
                 *, max_wait_s: float = 0.25, max_gap_s: float = 2.0,
                 names: Sequence[str] | None = None) -> None:
        if not (math.isfinite(sample_rate_hz) and sample_rate_hz > 0):
            raise ConfigError(f"sample_rate_hz must be positive. Got {sample_rate_hz}.")
        if not max_wait_s > 0 or not max_gap_s > max_wait_s:
            raise ConfigError("Need 0 < max_wait_s < max_gap_s.")
        self.columns = [np.asarray(c, dtype=np.int64) for c in columns]
        self.n_channels = int(n_channels)
        self.rate = float(sample_rate_hz)
        self.max_wait_s = float(max_wait_s)
        self.max_gap_s = float(max_gap_s)
        self.names = list(names) if names is not None else [f"stream {i}"
                                                            for i in range(len(columns))]
        n = len(self.columns)
        # Per stream: samples not yet behind the grid (the last one kept for holding).
        self._times: list[np.ndarray] = [np.empty(0) for _ in range(n)]
        self._values: list[np.ndarray] = [np.empty((0, c.size)) for c in self.columns]
        self._origin: float | None = None
        self._k = 0  # next grid index
        self.n_dropped = [0] * n
        self.n_clock_resets = [0] * n
        self.n_nonfinite = [0] * n
        self.n_stale_rows = 0
        self.n_restarts = 0
        self.stale = [False] * n
        self._restart_pending = False  # a restart not yet reported with rows

    @property
    def origin_s(self) -> float:
        """Time of grid row 0 (since the last restart); NaN before the first row."""
        return math.nan if self._origin is None else self._origin

    @property
    def next_time_s(self) -> float:
        return math.nan if self._origin is None else self._origin + self._k / self.rate

    def push(self, stream: int, times_s: np.ndarray, values: np.ndarray, *,
             stale_ok: Sequence[bool] | None = None) -> GridChunk:
        """Add one stream's new samples and emit whatever grid rows are now complete.

        `stale_ok` (per stream, default all True) says which streams may be declared
        stale; a live loop passes False for streams that delivered within the last
        moments (their next chunk is on its way), so that chunked delivery is not a fault.
        """
        times = np.asarray(times_s, dtype=np.float64).reshape(-1)
        vals = np.asarray(values, dtype=np.float64).reshape(times.size, -1)
        if vals.shape[1] != self.columns[stream].size:
            raise DataError(f"Stream '{self.names[stream]}' sent {vals.shape[1]} channels; it "
                            f"announced {self.columns[stream].size}.")
        notes: list[str] = []
        if times.size:
            last = self._times[stream][-1] if self._times[stream].size else -math.inf
            if times[0] < last - self.max_gap_s:
                # The stream's clock was reset (far back): start its history again.
                notes.append(f"'{self.names[stream]}': clock reset ({times[0] - last:.3f} s)")
                self._times[stream] = np.empty(0)
                self._values[stream] = np.empty((0, self.columns[stream].size))
                self.n_clock_resets[stream] += 1
                last = -math.inf
            # Keep strictly increasing times: a clock that went back drops those samples.
            keep = np.empty(times.size, dtype=bool)
            for i, t in enumerate(times):
                keep[i] = t > last
                if keep[i]:
                    last = t
            dropped = int(np.count_nonzero(~keep))
            if dropped:
                self.n_dropped[stream] += dropped
                notes.append(f"'{self.names[stream]}': clock went back; {dropped} sample(s) "
                             "dropped")
            bad = int(np.count_nonzero(~np.isfinite(vals[keep]).all(axis=1)))
            if bad:
                self.n_nonfinite[stream] += bad
                notes.append(f"'{self.names[stream]}': {bad} sample(s) with NaN/inf")
            self._times[stream] = np.concatenate([self._times[stream], times[keep]])
            self._values[stream] = np.concatenate([self._values[stream], vals[keep]])
        chunk = self._emit(stale_ok)
        chunk.notes[:0] = notes
        return chunk

    def flush(self, stale_ok: Sequence[bool] | None = None) -> GridChunk:
        """Emit rows that became due without new samples (see `push` for `stale_ok`)."""
        return self._emit(stale_ok)

    def _latest(self) -> list[float]:
        return [t[-1] if t.size else -math.inf for t in self._times]

    def _resume_after_gap(self, g: float) -> float | None:
        """Where the grid restarts when every stream's next sample at or after instant `g`
        lies more than `max_gap_s` ahead (a common clock jump, or all streams back after a
        pause), whatever their phases: the latest of those samples. None while a stream
        has a sample within the gap or has not sent its next one yet; a stream already
        silent for more than `max_gap_s` before `g` (stopped for good) is not waited for.
        A stream's sample at `g` itself makes `g` the last row before the gap, not part of
        it: it is emitted however the samples after the gap were chunked."""
        nexts = []
        for t in self._times:
            if t.size and t[-1] < g - self.max_gap_s:
                continue  # silent for longer than a gap: it makes invalid rows, wherever
            i = int(np.searchsorted(t, g - _TOLERANCE_S, side="left"))
            if i >= t.size or t[i] - g <= self.max_gap_s:
                return None
            nexts.append(float(t[i]))
        return max(nexts) if nexts else None

    def _fed_near(self, g: float, behind: Sequence[int]) -> bool:
        """Whether a stream that is not behind instant `g` has a sample within `max_gap_s`
        at or after it. When the only streams ahead are ahead across a gap (the first to
        come back after a common pause, or a common jump), `g` lies in the gap: the grid
        waits for the others (and restarts) instead of holding the last samples into it."""
        for s, t in enumerate(self._times):
            if s in behind:
                continue
            i = int(np.searchsorted(t, g - _TOLERANCE_S, side="left"))
            if i < t.size and t[i] - g <= self.max_gap_s:
                return True
        return False

    def _restart(self, at_s: float, g: float, notes: list[str]) -> None:
        notes.append(f"grid restarted at {at_s:.3f} (gap or clock jump of {at_s - g:+.3f} s)")
        self._origin, self._k = at_s, 0
        self.n_restarts += 1
        self._restart_pending = True

    def _emit(self, stale_ok: Sequence[bool] | None = None) -> GridChunk:
        notes: list[str] = []
        latest = self._latest()
        if self._origin is None:
            if any(t.size == 0 for t in self._times):
                return self._empty(notes)
            self._origin = max(float(t[0]) for t in self._times)
            self._k = 0
        g = self.next_time_s
        # Every stream far behind the grid (clocks reset): restart at their samples.
        if all(t.size for t in self._times) and g - max(latest) > self.max_gap_s:
            self._restart(max(float(t[0]) for t in self._times), g, notes)
        lead = max(latest)
        out_t = []
        while True:
            g = self.next_time_s
            resume = self._resume_after_gap(g)
            if resume is not None:
                if out_t:  # these rows first; the restart comes with the next call
                    break
                self._restart(resume, g, notes)
                continue
            behind = [s for s, t in enumerate(latest) if t < g - _TOLERANCE_S]
            may = stale_ok is None or all(stale_ok[s] for s in behind)
            # A stream silent for more than max_gap_s is dead until it sends again: its
            # held values make invalid rows however long it stays away, so the grid keeps
            # moving and the others' samples do not pile up; those rows stay max_gap_s
            # behind the others, so that a returning stream's first samples are known
            # before the rows they belong to are emitted (as when all come at once).
            dead = any(g - latest[s] > self.max_gap_s for s in behind)
            if behind and (lead - g <= (self.max_gap_s if dead else self.max_wait_s)
                           or not may or not self._fed_near(g, behind)):
                break
            out_t.append(g)
            self._k += 1
        if not out_t:
            return self._empty(notes)
        restarted, self._restart_pending = self._restart_pending, False
        grid = np.asarray(out_t)
        values = np.full((grid.size, self.n_channels), np.nan)
        valid = np.ones(grid.size, dtype=bool)
        for s, cols in enumerate(self.columns):
            times = self._times[s]
            used = cols >= 0
            # The sample each instant holds (the XDF reader's rule) and how old it is.
            idx = np.searchsorted(times, grid + _TOLERANCE_S, side="right") - 1
            has = idx >= 0
            if has.any():
                values[np.ix_(np.flatnonzero(has), cols[used])] = sample_and_hold(
                    times, self._values[s], grid[has])[:, used]
            age = np.where(has, grid - times[np.maximum(idx, 0)], np.inf)
            fresh = age <= self.max_wait_s + _TOLERANCE_S
            was_stale = self.stale[s]
            self.stale[s] = bool(not fresh[-1])
            valid &= fresh
            if not fresh.all() and not was_stale:
                notes.append(f"'{self.names[s]}' is stale (no samples since "
                             f"{times[-1] if times.size else math.nan:.3f})")
            if fresh[-1] and (was_stale or not fresh.all()):
                notes.append(f"'{self.names[s]}' is back")
            # Drop samples no later instant needs (keep the last one at or before it).
            keep_from = max(0, int(np.searchsorted(times, self.next_time_s + _TOLERANCE_S,
                                                   side="right")) - 1)
            self._times[s] = times[keep_from:]
            self._values[s] = self._values[s][keep_from:]
        finite = np.isfinite(values).all(axis=1)
        valid &= finite
        self.n_stale_rows += int(np.count_nonzero(~valid))
        return GridChunk(grid, values, valid, restarted, notes)

    def _empty(self, notes: list[str]) -> GridChunk:
        return GridChunk(np.empty(0), np.empty((0, self.n_channels)), np.empty(0, dtype=bool),
                         False, notes)
