"""Lab Streaming Layer (pylsl) inlets and outlets for live prediction (docs/architecture.md).

Everything that touches liblsl lives here: the loopback configuration, stream resolution
by name or type with a timeout, sensor and marker inlets pulled in chunks with their
health, and the two outlets a robot listens to (``cttm-decisions``, ``cttm-probability``).
No model code is here; `cttm.stream.predictor` knows nothing of LSL.

liblsl reads its configuration once, at its first call. `configure_lsl` must therefore run
before the first LSL call of the process: with ``loopback=True`` it writes an
``lsl_api.cfg`` that restricts discovery to this machine (``ResolveScope = machine``,
``KnownPeers = {127.0.0.1}``, IPv4 only) and silences liblsl's log, and points the
``LSLAPICFG`` environment variable at it. Every wait here is bounded by a timeout.
"""

from __future__ import annotations

import math
import os
import tempfile
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from cttm.exceptions import CTTMError, DataError, OptionalDependencyError

__all__ = [
    "LOOPBACK_CONFIG",
    "DecisionOutlets",
    "MarkerInlet",
    "OutletSpec",
    "SensorInlet",
    "StreamHealth",
    "configure_lsl",
    "find_stream",
    "liblsl_status",
    "load_pylsl",
    "local_clock",
    "make_outlet",
]

# Keys as liblsl's api_config reads them ([ports] IPv6, [multicast] ResolveScope, [lab]
# KnownPeers, [tuning] *MinRTT, [log] level; level -3 is the quietest verbosity liblsl
# accepts). On loopback a round trip takes microseconds, so the resolver's waits are cut
# (MinRTT 0.5 → 0.05 s, MaxRTT 3–5 → 0.2 s): resolving takes ~50 ms instead of ~0.5 s,
# and a query that finds nothing can no longer overrun its timeout by the 5 s UnicastMaxRTT
# (seen with liblsl 1.16 when resolves follow each other).
LOOPBACK_CONFIG = """\
[ports]
IPv6 = disable

[multicast]
ResolveScope = machine

[lab]
KnownPeers = {127.0.0.1}
SessionID = {session_id}

[tuning]
MulticastMinRTT = 0.05
MulticastMaxRTT = 0.2
UnicastMinRTT = 0.05
UnicastMaxRTT = 0.2

[log]
level = -3
"""

_STATE: dict[str, Any] = {"config": None, "configured": False}


class LSLUnavailableError(OptionalDependencyError):
    """pylsl is missing or liblsl cannot be loaded on this machine."""


def configure_lsl(*, loopback: bool = True, directory: str | Path | None = None,
                  session_id: str = "default") -> Path | None:
    """Point liblsl at its configuration before its first call.

    Parameters
    ----------
    loopback : bool
        True: write `LOOPBACK_CONFIG` (this machine only, log silenced) and use it.
        False: leave liblsl to its usual files (``lsl_api.cfg`` in the working folder,
        ``~/lsl_api/``, ``/etc/lsl_api/``) so streams of other machines are found.
    directory : path, optional
        Where to write the file (default: a private temporary folder).
    session_id : str
        liblsl's SessionID: only processes with the same id see each other's streams
        (tests use a fresh one per process, so parallel runs never cross).

    Returns
    -------
    Path or None
        The configuration file in use (None when liblsl's own search applies).

    Notes
    -----
    liblsl reads its configuration once per process; calling this after the first LSL call
    with a different choice raises a CTTMError instead of silently not applying it.
    """
    wanted = "loopback" if loopback else "default"
    if _STATE["configured"]:
        if _STATE["mode"] != wanted:
            raise CTTMError(
                f"liblsl was already configured for '{_STATE['mode']}' in this process; it "
                "reads its configuration once, so it cannot switch to "
                f"'{wanted}'. Start a new process."
            )
        return _STATE["config"]
    path: Path | None = None
    if loopback:
        folder = Path(directory) if directory is not None else Path(
            tempfile.mkdtemp(prefix="cttm-lsl-"))
        folder.mkdir(parents=True, exist_ok=True)
        path = folder / "lsl_api.cfg"
        path.write_text(LOOPBACK_CONFIG.replace("{session_id}", str(session_id)),
                        encoding="utf-8")
        os.environ["LSLAPICFG"] = str(path)
    _STATE.update(config=path, configured=True, mode=wanted)
    return path


def load_pylsl(*, loopback: bool = True) -> Any:
    """pylsl, imported after `configure_lsl`; an install hint when it cannot load."""
    configure_lsl(loopback=loopback)
    try:
        import pylsl
    except ImportError:
        raise LSLUnavailableError(
            "Live streaming needs pylsl: pip install 'cttm[live]'") from None
    except (OSError, RuntimeError) as exc:  # pylsl raises these when liblsl cannot load
        raise LSLUnavailableError(
            f"pylsl is installed but liblsl cannot be loaded ({exc}); install a pylsl wheel "
            "that bundles liblsl, or liblsl itself.") from None
    return pylsl


def liblsl_status(*, loopback: bool = True) -> tuple[bool, str]:
    """(True, version text) when liblsl loads, else (False, the reason)."""
    try:
        pylsl = load_pylsl(loopback=loopback)
        return True, f"liblsl {pylsl.library_version()}"
    except LSLUnavailableError as exc:
        return False, str(exc)


def local_clock() -> float:
    """LSL's clock (seconds, monotonic; the time base of every LSL timestamp)."""
    return float(_pylsl().local_clock())


def _pylsl() -> Any:
    return load_pylsl(loopback=_STATE.get("mode", "loopback") == "loopback")


@dataclass(frozen=True)
class OutletSpec:
    """What an outlet announces: name, type, channels, rate, format, description fields."""

    name: str
    type: str
    channel_labels: tuple[str, ...]
    nominal_srate_hz: float
    channel_format: str  # "float32", "double64", "string", ...
    source_id: str = ""
    description: Mapping[str, str] = field(default_factory=dict)


def make_outlet(spec: OutletSpec, *, chunk_size: int = 0, max_buffered_s: int = 360) -> Any:
    """A pylsl StreamOutlet announcing `spec` (channel labels and description included)."""
    pylsl = _pylsl()
    info = pylsl.StreamInfo(spec.name, spec.type, len(spec.channel_labels),
                            float(spec.nominal_srate_hz), spec.channel_format,
                            spec.source_id or f"cttm-{spec.name}")
    channels = info.desc().append_child("channels")
    for label in spec.channel_labels:
        channels.append_child("channel").append_child_value("label", str(label))
    for key, value in spec.description.items():
        info.desc().append_child_value(str(key), str(value))
    return pylsl.StreamOutlet(info, chunk_size, max_buffered_s)


def find_stream(name_or_type: str, *, timeout_s: float = 5.0) -> Any:
    """Resolve one stream by name, else by type, waiting at most `timeout_s` in all.

    One query asks for either (an XPath predicate), so a stream found by its type gets the
    same time to answer as one found by its name. When the first answer is a stream of
    that type only, a stream of that name, if one answers within a moment, is preferred.

    Raises
    ------
    DataError
        No stream of that name or type appeared in time; the message lists what is visible.
    """
    pylsl = _pylsl()
    deadline = time.monotonic() + timeout_s
    predicate = _name_or_type_predicate(name_or_type)
    while True:
        left = max(0.05, deadline - time.monotonic())
        if predicate is not None:
            found = pylsl.resolve_bypred(predicate, 1, min(left, 0.5))
        else:  # a value no XPath literal can hold: ask for each in turn, equal time
            found = (pylsl.resolve_byprop("name", name_or_type, 1, min(left, 0.5) / 2)
                     or pylsl.resolve_byprop("type", name_or_type, 1, min(left, 0.5) / 2))
        if found:
            named = [s for s in found if s.name() == name_or_type]
            if not named:
                named = pylsl.resolve_byprop("name", name_or_type, 1, _PREFER_NAME_S)
            return (named or found)[0]
        if time.monotonic() >= deadline:
            visible = pylsl.resolve_streams(0.4)
            names = sorted({f"'{s.name()}' (type '{s.type()}')" for s in visible})
            raise DataError(
                f"No LSL stream named or typed {name_or_type!r} appeared within "
                f"{timeout_s:g} s. Visible streams: {', '.join(names) or 'none'}."
            )


# How long a stream of the given name may take to answer once one of that type has: a
# few of the loopback configuration's round trips (MulticastMinRTT above).
_PREFER_NAME_S = 0.2


def _name_or_type_predicate(value: str) -> str | None:
    """liblsl's XPath predicate for "name or type is `value`", None if no literal fits."""
    for quote in ("'", '"'):
        if quote not in value:
            return f"name={quote}{value}{quote} or type={quote}{value}{quote}"
    return None


def _channel_labels(info: Any) -> tuple[str, ...]:
    count = info.channel_count()
    labels = []
    ch = info.desc().child("channels").child("channel")
    for _ in range(count):
        if ch.empty():
            break
        labels.append(ch.child_value("label"))
        ch = ch.next_sibling()
    if len(labels) != count or not all(labels):
        return tuple(f"ch{i}" for i in range(count))
    return tuple(labels)


@dataclass
class StreamHealth:
    """What the live view shows of one inlet; times are LSL clock seconds."""

    name: str
    n_samples: int = 0
    n_chunks: int = 0
    n_nonfinite: int = 0
    n_clock_jumps: int = 0
    last_timestamp: float = math.nan
    last_received: float = math.nan
    status: str = "waiting"

    def age_s(self, now: float) -> float:
        return math.inf if math.isnan(self.last_received) else now - self.last_received


def _processing_flags(pylsl: Any, clock_sync: bool) -> int:
    """liblsl's post-processing of timestamps: clock synchronisation only, for streams of
    other machines (their clocks differ from ours). No dejittering or monotonising: the
    sample grid needs the timestamps as sent to see a stream's jumps and resets."""
    return int(pylsl.proc_clocksync) if clock_sync else int(pylsl.proc_none)


class SensorInlet:
    """One numeric sensor stream, pulled in chunks; its channels named ``<stream>.<label>``.

    Parameters
    ----------
    name_or_type : str
        Stream name (or type) to resolve.
    timeout_s : float
        Resolution and opening timeout.
    buffer_s : int
        How much of the stream liblsl keeps while it is not pulled (seconds; liblsl drops
        the oldest samples beyond it). The live loop sizes it to the model's need.
    clock_sync : bool
        Map the stream's timestamps onto this machine's LSL clock (liblsl's
        ``proc_clocksync``): for streams from other machines.
    """

    def __init__(self, name_or_type: str, *, timeout_s: float = 5.0,
                 max_chunk: int = 1024, buffer_s: int = 360,
                 clock_sync: bool = False) -> None:
        pylsl = _pylsl()
        found = find_stream(name_or_type, timeout_s=timeout_s)
        self.name = found.name()
        if found.channel_format() == pylsl.cf_string:
            raise DataError(f"Stream '{self.name}' holds strings; a sensor stream must be "
                            "numeric. Pass it as --onset-stream if it carries onsets.")
        self.buffer_s = _check_buffer(buffer_s)
        self.clock_sync = bool(clock_sync)
        self._inlet = pylsl.StreamInlet(found, max_buflen=self.buffer_s, max_chunklen=0,
                                        recover=True,
                                        processing_flags=_processing_flags(pylsl, clock_sync))
        # The resolved info lacks the description; the inlet fetches the full header.
        self.info = self._inlet.info(timeout=timeout_s)
        self.nominal_srate_hz = float(self.info.nominal_srate())
        self.labels = _channel_labels(self.info)
        self.channel_names = tuple(f"{self.name}.{lab}" for lab in self.labels)
        self._max_chunk = int(max_chunk)
        self._held: tuple[float, list[float]] | None = None  # taken by wait_for_data
        self._inlet.open_stream(timeout=timeout_s)
        self.health = StreamHealth(self.name)

    def wait_for_data(self, timeout_s: float) -> bool:
        """Block until a sample arrives or `timeout_s` passes; True when one arrived.

        The sample is kept and comes first in the next `pull`, so a loop that waits here
        wakes on data instead of polling on a fixed period.
        """
        if self._held is not None:
            return True
        value, stamp = self._inlet.pull_sample(timeout=max(0.0, float(timeout_s)))
        if stamp is None:
            return False
        self._held = (float(stamp), list(value))
        return True

    def pull(self) -> tuple[np.ndarray, np.ndarray]:
        """Everything that arrived: (timestamps (k,), values (k, C) float64), no waiting."""
        values, stamps = self._inlet.pull_chunk(timeout=0.0, max_samples=self._max_chunk)
        if self._held is not None:
            stamp, value = self._held
            self._held = None
            values, stamps = [value, *values], [stamp, *stamps]
        if not stamps:
            return np.empty(0), np.empty((0, len(self.labels)))
        times = np.asarray(stamps, dtype=np.float64)
        arr = np.asarray(values, dtype=np.float64).reshape(times.size, -1)
        h = self.health
        h.n_samples += times.size
        h.n_chunks += 1
        h.n_nonfinite += int(np.count_nonzero(~np.isfinite(arr).all(axis=1)))
        h.last_timestamp = float(times[-1])
        h.last_received = local_clock()
        return times, arr

    def close(self) -> None:
        if self._inlet is not None:
            self._inlet.close_stream()
            self._inlet = None


def _check_buffer(buffer_s: Any) -> int:
    if isinstance(buffer_s, bool) or not isinstance(buffer_s, int | np.integer) or \
            not 1 <= buffer_s <= 3600:
        raise DataError(f"An inlet buffer must be 1 to 3600 s. Got {buffer_s!r}.")
    return int(buffer_s)


class MarkerInlet:
    """A string marker stream (onsets and ends of events), pulled without waiting.

    `buffer_s` and `clock_sync` as for `SensorInlet` (liblsl counts an irregular stream's
    buffer in hundreds of samples: `buffer_s` = 4 keeps 400 markers).
    """

    def __init__(self, name_or_type: str, *, timeout_s: float = 5.0, buffer_s: int = 360,
                 clock_sync: bool = False) -> None:
        pylsl = _pylsl()
        self.info = find_stream(name_or_type, timeout_s=timeout_s)
        self.name = self.info.name()
        if self.info.channel_format() != pylsl.cf_string:
            raise DataError(f"Stream '{self.name}' is numeric; an onset stream must be a "
                            "string (Markers) stream.")
        self.buffer_s = _check_buffer(buffer_s)
        self.clock_sync = bool(clock_sync)
        self._inlet = pylsl.StreamInlet(self.info, max_buflen=self.buffer_s, recover=True,
                                        processing_flags=_processing_flags(pylsl, clock_sync))
        self._inlet.open_stream(timeout=timeout_s)
        self.health = StreamHealth(self.name)

    def pull(self) -> list[tuple[float, str]]:
        values, stamps = self._inlet.pull_chunk(timeout=0.0)
        out = [(float(t), str(v[0]) if v else "") for v, t in zip(values, stamps, strict=True)]
        if out:
            self.health.n_samples += len(out)
            self.health.last_timestamp = out[-1][0]
            self.health.last_received = local_clock()
            self.health.status = "ok"
        return out

    def close(self) -> None:
        if self._inlet is not None:
            self._inlet.close_stream()
            self._inlet = None


class DecisionOutlets:
    """``cttm-decisions`` (Markers, e.g. ``give p=0.83 n=7 onset=12.350000``; see
    `cttm.stream.predictor.Decision.marker`), ``cttm-probability`` (float32)
    and, unless ``status=False``, ``cttm-status`` (one JSON string per second: the node's
    health, `cttm.stream.live.LiveLoop.status_report`).

    All describe the model: file hash, cttm version, mode and trigger policy. A decision
    is stamped with the LSL time of the last input sample it used; the probability stream
    carries one sample per input grid sample (NaN where no prediction was made).
    """

    def __init__(self, description: Mapping[str, str], *, sample_rate_hz: float,
                 prefix: str = "cttm", status: bool = False) -> None:
        self.decisions = make_outlet(OutletSpec(
            f"{prefix}-decisions", "Markers", ("decision",), 0.0, "string",
            source_id=f"{prefix}-decisions", description=description))
        self.probability = make_outlet(OutletSpec(
            f"{prefix}-probability", "Probability", ("p_give",), float(sample_rate_hz),
            "float32", source_id=f"{prefix}-probability", description=description))
        self.status = make_outlet(OutletSpec(
            f"{prefix}-status", "Status", ("status",), 0.0, "string",
            source_id=f"{prefix}-status", description=description)) if status else None

    def push_status(self, text: str) -> None:
        if self.status is not None:
            self.status.push_sample([text])

    def push_decision(self, text: str, timestamp: float) -> None:
        self.decisions.push_sample([text], timestamp)

    def push_probabilities(self, p_give: Sequence[float], timestamps: Sequence[float]) -> None:
        """One chunk, each value with its own timestamp (the grid rows' times)."""
        values = np.asarray(p_give, dtype=np.float32).reshape(-1, 1)
        stamps = [float(t) for t in timestamps]
        if values.shape[0] != len(stamps):
            raise DataError(f"{values.shape[0]} probabilities but {len(stamps)} timestamps.")
        if stamps:
            self.probability.push_chunk(values, stamps)

    def close(self) -> None:
        # Dropping the outlets unregisters them; done explicitly so that the order is known.
        self.decisions = None
        self.probability = None
        self.status = None
