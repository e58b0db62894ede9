"""The fast simulator: STDP training, batched frozen-weight responses and prefix reuse.

One compiled step loop (`_advance`, numba, ``cache=True``, no fastmath so no fused
multiply-add) serves all three uses and follows exactly the step order written out in
`reference.py` (docs/methods.md §4), so the two agree spike for spike and bit
for bit in the weights.

Why it is fast and still exact: delivery is event-driven. When neuron p fires at step
t_f, each of its synapses (p, m) is appended to the arrival list of step t_f + D − 1, a
ring of ``max_delay_ms`` lists. Appending in detection order (t_f ascending, p ascending,
m ascending) is exactly the oracle's summation order, so each step's input is summed from
0 by walking one list, touching only synapses that carry a spike, with no sorting. The
floating-point sums are therefore the same as the reference's, bit for bit (the
`cttm.snn._kernels` docstring lists the other exact shortcuts). The kernels' layout of a
network (`_Engine`) is built once per `Network` object and reused by every later call
(networks are immutable; training returns a new one).

Time is in ms (1 ms steps). A stimulus schedule maps each ms to the one neuron driven
with I = 20 then, or −1; it is built from a level sequence q_j and the (V, 5) level →
neuron table: sample j drives ``level_neurons[q_j, r]`` at ms 5j + r (§IV-B). Level −1
means "no input" (padding); trailing −1 do not count towards an event's length n.
"""

from __future__ import annotations

import threading
import weakref
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from numba import njit

from cttm._parallel import chunk_bounds, resolve_n_jobs, thread_map
from cttm._types import IntArray
from cttm._validation import check_positive_int
from cttm.config import DescriptorConfig, QuantizeConfig, STDPConfig, TrainingConfig
from cttm.exceptions import ConfigError, DataError
from cttm.snn._kernels import (
    Drive,
    NetworkArrays,
    NeuronState,
    StdpRule,
    copy_state_kernel,
    prefix_kernel,
    responses_kernel,
    rest_state_kernel,
    resume_kernel,
    stdp_kernel,
)
from cttm.snn.raster import RasterBatch
from cttm.snn.stdp import ltd_factor
from cttm.snn.topology import Network

__all__ = [
    "StdpRun",
    "run_stdp",
    "train_network",
    "train_networks",
    "simulate_responses",
    "simulate_schedules",
    "simulate_prefix_responses",
    "simulate_prefix_counts",
    "PrefixCounts",
    "ResponseState",
    "advance_response",
    "advance_responses",
    "response_durations_ms",
    "start_response",
]

_QUANTIZE = QuantizeConfig()
_STIMULUS_CURRENT = _QUANTIZE.stimulus_current  # §IV-A: I = 20
_SAMPLE_PERIOD_MS = _QUANTIZE.sample_period_ms  # §IV-B: one sample per 5 ms
_TAIL_MS = DescriptorConfig().tail_ms  # §IV-C.1: 50 ms without input after the event
_EMPTY_INT = np.zeros(0, dtype=np.int64)


# --------------------------------------------------------------------------- helpers


@dataclass(frozen=True, eq=False)
class _Engine:
    """A network in the kernels' layout (`NetworkArrays`), built once per `Network`.

    Networks are immutable (training returns a new one), so the layout is cached per
    network object and dropped with it; prediction reuses it instead of rebuilding it on
    every call.
    """

    arrays: NetworkArrays  # never written: STDP trains a copy of its weights
    topo: tuple[int, IntArray, IntArray, IntArray, IntArray]  # STDP's incoming synapses


# id(network) -> (weak reference to it, its layout); an entry goes when its network does
_ENGINES: dict[int, tuple[weakref.ref, _Engine]] = {}
_ENGINES_LOCK = threading.Lock()


def _build_engine(network: Network) -> _Engine:
    n, m = network.post.shape
    # flat, writable copies: numba compiles a separate (and write-protected) specialisation
    # for read-only arrays, and the Network record keeps its arrays read-only
    post = np.array(network.post.ravel(), dtype=np.int64)
    delay = np.array(network.delay_ms.ravel(), dtype=np.int64)
    arrays = NetworkArrays(
        post, delay, np.array(network.weights.ravel(), dtype=np.float64), int(m),
        network.a.copy(), network.b.copy(), network.c.copy(), network.d.copy(),
        float(network.v_init_mv), max(network.max_delay_ms, 1),
    )
    # STDP potentiation: the incoming excitatory synapses of each neuron
    n_exc_syn = network.n_excitatory * m
    targets = post[:n_exc_syn]
    by_target = np.argsort(targets, kind="stable").astype(np.int64)
    in_ptr = np.zeros(n + 1, dtype=np.int64)
    np.cumsum(np.bincount(targets, minlength=n), out=in_ptr[1:])
    topo = (int(n_exc_syn), in_ptr, by_target // max(m, 1), by_target,
            delay[by_target].copy())
    return _Engine(arrays=arrays, topo=topo)


def _forget(key: int, ref: weakref.ref) -> None:
    with _ENGINES_LOCK:
        if key in _ENGINES and _ENGINES[key][0] is ref:
            del _ENGINES[key]


def _engine(network: Network) -> _Engine:
    """The cached `_Engine` of `network` (built on first use, thread-safe)."""
    key = id(network)
    with _ENGINES_LOCK:
        entry = _ENGINES.get(key)
    if entry is not None and entry[0]() is network:
        return entry[1]
    engine = _build_engine(network)
    with _ENGINES_LOCK:
        entry = _ENGINES.get(key)
        if entry is not None and entry[0]() is network:
            return entry[1]
        ref = weakref.ref(network, lambda r, key=key: _forget(key, r))
        _ENGINES[key] = (ref, engine)
    return engine


def _check_network(network: Any) -> Network:
    if not isinstance(network, Network):
        raise DataError(
            f"network must be a cttm.snn.Network (see build_network). Got {type(network).__name__}."
        )
    return network


def _check_level_neurons(level_neurons: Any, network: Network, sample_period_ms: int) -> IntArray:
    arr = np.asarray(level_neurons)
    if arr.ndim != 2 or arr.shape[0] == 0 or arr.shape[1] == 0:
        raise DataError(
            f"level_neurons must have shape (V, neurons_per_level). Got shape {arr.shape}."
        )
    if arr.dtype.kind not in "iu":
        raise DataError(f"level_neurons must hold neuron indices (ints). Got dtype {arr.dtype}.")
    if arr.shape[1] > sample_period_ms:
        raise DataError(
            f"level_neurons has {arr.shape[1]} neurons per level but a sample lasts only "
            f"{sample_period_ms} ms (one neuron per ms, §IV-B)."
        )
    if arr.min() < 0 or arr.max() >= network.n_neurons:
        raise DataError(
            f"level_neurons must hold neuron indices in [0, {network.n_neurons}). "
            f"Got values in [{arr.min()}, {arr.max()}]."
        )
    return arr.astype(np.int64)


@dataclass(frozen=True)
class _LevelBatch:
    """A ragged batch of level sequences, concatenated."""

    flat: IntArray  # every sequence as given (trailing padding included), concatenated
    offsets: IntArray  # (E + 1,): sequence k is flat[offsets[k]:offsets[k + 1]]
    lengths: IntArray  # (E,): n, the samples up to and including the last non-padding one

    def __len__(self) -> int:
        return int(self.lengths.shape[0])


def _level_batch(
    levels: Any, n_levels: int, name: str, describe: Any = None
) -> _LevelBatch:
    """Validate a batch of level sequences in one pass over the concatenated values.

    ``describe(k)`` names sequence k in messages (default ``f"{name}[{k}]"``).
    """
    if describe is None:

        def describe(k: int) -> str:
            return f"{name}[{k}]"

    if isinstance(levels, np.ndarray) and levels.ndim == 2:
        rows = list(levels)
    elif isinstance(levels, np.ndarray) or not isinstance(levels, Sequence):
        raise DataError(
            f"{name} must be a sequence of 1-D level sequences or a padded 2-D array. "
            f"Got {type(levels).__name__} of shape {np.shape(levels)}."
        )
    else:
        rows = [np.asarray(x) for x in levels]
    for k, row in enumerate(rows):
        if row.ndim != 1:
            raise DataError(
                f"{describe(k)} must be a 1-D sequence of levels. Got shape {row.shape}."
            )
        if row.size and row.dtype.kind not in "iu" and not (
            row.dtype.kind == "f" and np.all(row == np.round(row))
        ):
            raise DataError(f"{describe(k)} must hold integer levels. Got dtype {row.dtype}.")
    sizes = np.array([row.shape[0] for row in rows], dtype=np.int64)
    offsets = np.zeros(len(rows) + 1, dtype=np.int64)
    np.cumsum(sizes, out=offsets[1:])
    flat = np.concatenate(rows).astype(np.int64) if rows else _EMPTY_INT
    bad = np.flatnonzero((flat < -1) | (flat >= n_levels))
    if bad.size:
        k = int(np.searchsorted(offsets, bad[0], side="right") - 1)
        raise DataError(
            f"{describe(k)} has level {flat[bad[0]]} at sample {bad[0] - offsets[k]}; levels "
            f"must be in [0, {n_levels}) or -1 for padding. Did you quantise with the same V?"
        )
    lengths = np.zeros(len(rows), dtype=np.int64)
    nonempty = sizes > 0
    if flat.size:
        position = np.arange(flat.size) - np.repeat(offsets[:-1], sizes) + 1
        lengths[nonempty] = np.maximum.reduceat(
            np.where(flat >= 0, position, 0), offsets[:-1][nonempty]
        )
    return _LevelBatch(flat=flat, offsets=offsets, lengths=lengths)


def _schedules(
    batch: _LevelBatch, level_neurons: IntArray, sample_period_ms: int
) -> tuple[IntArray, IntArray]:
    """Per-ms driven neurons of every sequence: sample j → neuron r at ms period·j + r.

    Returns the concatenated schedules and their offsets (E + 1,); schedule k is
    ``flat[ptr[k]:ptr[k + 1]]``, −1 where no neuron is driven.
    """
    (flat,), ptr = _bank_schedules(batch.flat[None, :], [level_neurons], batch.offsets,
                                   sample_period_ms)
    return flat, ptr


def _bank_schedules(
    columns: IntArray, level_neurons: Sequence[IntArray], offsets: IntArray,
    sample_period_ms: int,
) -> tuple[list[IntArray], IntArray]:
    """The per-ms schedules (`_schedules`) of every network of a bank at once: row i of
    `columns` (m, samples) is network i's concatenated input, `level_neurons[i]` its map
    (maps of other shapes are padded with −1, which is what an undriven ms is)."""
    m = columns.shape[0]
    v = max((lv.shape[0] for lv in level_neurons), default=0)
    k = max((lv.shape[1] for lv in level_neurons), default=0)
    maps = np.full((m, v, k), -1, dtype=np.int64)
    for i, lv in enumerate(level_neurons):
        maps[i, : lv.shape[0], : lv.shape[1]] = lv
    ext = np.full((m, columns.shape[1], sample_period_ms), -1, dtype=np.int64)
    net, sample = np.nonzero(columns >= 0)
    ext[net, sample, :k] = maps[net, columns[net, sample]]
    return list(ext.reshape(m, -1)), offsets * sample_period_ms


def response_durations_ms(
    n_samples: IntArray,
    *,
    tail_ms: int = _TAIL_MS,
    duration_ms: int | None = None,
    sample_period_ms: int = _SAMPLE_PERIOD_MS,
) -> IntArray:
    """Simulated duration of each response: T = 5·n + 50 ms, or a fixed T (docs/methods.md §6).

    Parameters
    ----------
    n_samples : ndarray of shape (E,), int
        Number of samples n of each input.
    tail_ms, duration_ms, sample_period_ms : int
        The silent tail, an optional fixed T, the ms per sample.

    Returns
    -------
    ndarray of shape (E,), int64

    Examples
    --------
    >>> response_durations_ms(np.array([2, 39])).tolist()
    [60, 245]
    """
    n_samples = np.asarray(n_samples, dtype=np.int64)
    if duration_ms is None:
        check_positive_int(tail_ms, "tail_ms", minimum=0)
        return n_samples * sample_period_ms + tail_ms
    check_positive_int(duration_ms, "duration_ms")
    too_long = np.flatnonzero(n_samples * sample_period_ms > duration_ms)
    if too_long.size:
        k = too_long[0]
        raise DataError(
            f"Input {k} has {n_samples[k]} samples ({n_samples[k] * sample_period_ms} ms) and "
            f"does not fit in duration_ms={duration_ms}."
        )
    return np.full(n_samples.shape, duration_ms, dtype=np.int64)


# --------------------------------------------------------------------------- training


@dataclass(frozen=True, kw_only=True, eq=False)
class StdpRun:
    """The outcome of an STDP run: the trained network and every spike it fired.

    Attributes
    ----------
    network : Network
        The input network with the weights after the run.
    spikes : ndarray of shape (K, 2), int64
        (t_ms, neuron), t ascending then neuron ascending, from t = 0 at the initial state.
    """

    network: Network
    spikes: IntArray


def _check_schedule(schedule: Any, network: Network, name: str) -> IntArray:
    arr = np.asarray(schedule)
    if arr.ndim != 1 or (arr.size and arr.dtype.kind not in "iu"):
        raise DataError(
            f"{name} must be a 1-D int array (one neuron or -1 per ms). "
            f"Got shape {arr.shape}, dtype {arr.dtype}."
        )
    arr = arr.astype(np.int64)
    if arr.size and (arr.min() < -1 or arr.max() >= network.n_neurons):
        raise DataError(
            f"{name} must hold neuron indices in [0, {network.n_neurons}) or -1. "
            f"Got values in [{arr.min()}, {arr.max()}]."
        )
    return arr


def run_stdp(
    network: Network,
    stimulus_neuron_per_ms: IntArray,
    *,
    stdp_config: STDPConfig = STDPConfig(),
    noise_neuron_per_ms: IntArray | None = None,
    stimulus_current: float = _STIMULUS_CURRENT,
    noise_current: float = _STIMULUS_CURRENT,
) -> StdpRun:
    """Simulate one network with STDP from its initial state, continuously, no reset.

    Parameters
    ----------
    network : Network
    stimulus_neuron_per_ms : ndarray of shape (T,), int
        The neuron driven with ``stimulus_current`` in each ms, −1 for none; T is the
        simulated duration.
    stdp_config : STDPConfig
    noise_neuron_per_ms : ndarray of shape (T,), int, optional
        A second driven neuron per ms (background noise, docs/methods.md §4), −1 for none.

    Returns
    -------
    StdpRun
    """
    network = _check_network(network)
    ext = _check_schedule(stimulus_neuron_per_ms, network, "stimulus_neuron_per_ms")
    noise = (
        _EMPTY_INT
        if noise_neuron_per_ms is None
        else _check_schedule(noise_neuron_per_ms, network, "noise_neuron_per_ms")
    )
    engine = _engine(network)
    net = engine.arrays._replace(weights=engine.arrays.weights.copy())  # trained in place
    rule = StdpRule(float(stdp_config.pre_trace), float(ltd_factor(stdp_config)),
                    float(stdp_config.trace_decay), int(stdp_config.update_interval_ms),
                    float(stdp_config.weight_bias), float(stdp_config.derivative_decay),
                    float(network.w_max))
    spikes = stdp_kernel(
        net, Drive(ext, float(stimulus_current), noise, float(noise_current)),
        engine.topo, rule, int(max(ext.shape[0], noise.shape[0])),
    )
    return StdpRun(network=network.with_weights(net.weights.reshape(network.post.shape)),
                   spikes=spikes)


def _training_schedule(
    network: Network,
    presentation_levels: Any,
    level_neurons: Any,
    order: Any,
    training_config: TrainingConfig,
    rng: np.random.Generator | None,
    sample_period_ms: int,
) -> tuple[IntArray, IntArray]:
    lv = _check_level_neurons(level_neurons, network, sample_period_ms)
    pool = _level_batch(presentation_levels, lv.shape[0], "presentation_levels")
    if len(pool) == 0:
        raise DataError("presentation_levels holds no training inputs. At least one is needed.")
    present_ms = training_config.presentation_ms
    too_long = np.flatnonzero(pool.lengths * sample_period_ms > present_ms)
    if too_long.size:
        k = int(too_long[0])
        raise DataError(
            f"presentation_levels[{k}] has {pool.lengths[k]} samples "
            f"({pool.lengths[k] * sample_period_ms} ms), longer than a presentation "
            f"({present_ms} ms)."
        )
    n_present = training_config.n_presentations
    if order is None:
        if rng is None:
            raise ConfigError("Pass either an explicit 'order' or an 'rng' to draw one.")
        order = rng.integers(0, len(pool), size=n_present)
    order = np.asarray(order)
    if order.ndim != 1 or order.dtype.kind not in "iu":
        raise DataError(f"order must be a 1-D int array. Got shape {order.shape}.")
    if order.shape[0] != n_present:
        raise ConfigError(
            f"order has {order.shape[0]} presentations but training_config.n_presentations "
            f"is {n_present}."
        )
    if order.size and (order.min() < 0 or order.max() >= len(pool)):
        raise DataError(
            f"order must index presentation_levels (0..{len(pool) - 1}). "
            f"Got values in [{order.min()}, {order.max()}]."
        )
    total_ms = n_present * present_ms
    ext = np.full(total_ms, -1, dtype=np.int64)
    flat, ptr = _schedules(pool, lv, sample_period_ms)
    for k, idx in enumerate(order):
        used_ms = pool.lengths[idx] * sample_period_ms
        ext[k * present_ms : k * present_ms + used_ms] = flat[ptr[idx] : ptr[idx] + used_ms]
    noise = _EMPTY_INT
    if training_config.background_noise:
        if rng is None:
            raise ConfigError("background_noise needs an 'rng' to draw the noise neurons.")
        # spnet drives one random neuron (any of the N) per ms
        noise = rng.integers(0, network.n_neurons, size=total_ms).astype(np.int64)
    return ext, noise


def train_network(
    network: Network,
    presentation_levels: Any,
    level_neurons: IntArray,
    order: IntArray | None = None,
    *,
    stdp_config: STDPConfig = STDPConfig(),
    training_config: TrainingConfig = TrainingConfig(),
    rng: np.random.Generator | None = None,
    stimulus_current: float = _STIMULUS_CURRENT,
    sample_period_ms: int = _SAMPLE_PERIOD_MS,
) -> Network:
    """Train one network by STDP over a schedule of presentations (§IV-C.1).

    Presentation k shows pattern ``order[k]`` for ``presentation_ms`` (its input, then
    silence); the run is continuous without reset, weights are updated every
    ``update_interval_ms``.

    Parameters
    ----------
    network : Network
        The untrained network (weights are not modified; a new network is returned).
    presentation_levels : sequence of 1-D int arrays, or ndarray of shape (P, L)
        The quantised training patterns q_j in [0, V), −1 = padding.
    level_neurons : ndarray of shape (V, neurons_per_level), int
        Level → driven neurons, in stimulation order (§IV-B).
    order : ndarray of shape (n_presentations,), int, optional
        Which pattern each presentation shows; drawn uniformly from ``rng`` when omitted.
    stdp_config, training_config : STDPConfig, TrainingConfig
    rng : numpy.random.Generator, optional
        Needed to draw ``order`` and for background noise.

    Returns
    -------
    Network
        The trained network.
    """
    network = _check_network(network)
    ext, noise = _training_schedule(
        network, presentation_levels, level_neurons, order, training_config, rng,
        sample_period_ms,
    )
    return run_stdp(
        network, ext, stdp_config=stdp_config,
        noise_neuron_per_ms=None if noise.size == 0 else noise,
        stimulus_current=stimulus_current, noise_current=training_config.noise_current,
    ).network


def train_networks(
    networks: Sequence[Network],
    presentation_levels: Sequence[Any],
    level_neurons: Sequence[IntArray],
    orders: Sequence[IntArray | None] | None = None,
    *,
    stdp_config: STDPConfig = STDPConfig(),
    training_config: TrainingConfig = TrainingConfig(),
    rngs: Sequence[np.random.Generator | None] | None = None,
    n_jobs: int = 1,
    stimulus_current: float = _STIMULUS_CURRENT,
    sample_period_ms: int = _SAMPLE_PERIOD_MS,
) -> list[Network]:
    """Train many networks (one per feature × fold) in parallel threads.

    Every argument but the configs is a sequence with one entry per network, as for
    `train_network`; ``n_jobs`` threads (−1: all cores) run the compiled kernels, which
    release the GIL. The result does not depend on ``n_jobs``.

    Returns
    -------
    list of Network
        The trained networks, in input order.
    """
    n_jobs = resolve_n_jobs(n_jobs)
    count = len(networks)
    orders = [None] * count if orders is None else list(orders)
    rngs = [None] * count if rngs is None else list(rngs)
    for name, seq in (("presentation_levels", presentation_levels),
                      ("level_neurons", level_neurons), ("orders", orders), ("rngs", rngs)):
        if len(seq) != count:
            raise DataError(f"{name} has {len(seq)} entries but there are {count} networks.")
    # schedules are drawn here, in order, so that rng use does not depend on threading
    jobs = []
    for i, net in enumerate(networks):
        net = _check_network(net)
        ext, noise = _training_schedule(
            net, presentation_levels[i], level_neurons[i], orders[i], training_config,
            rngs[i], sample_period_ms,
        )
        jobs.append((net, ext, noise))

    def one(net: Network, ext: IntArray, noise: IntArray) -> Network:
        return run_stdp(
            net, ext, stdp_config=stdp_config,
            noise_neuron_per_ms=None if noise.size == 0 else noise,
            stimulus_current=stimulus_current, noise_current=training_config.noise_current,
        ).network

    return thread_map(one, jobs, n_jobs)


# --------------------------------------------------------------------------- inference


def simulate_responses(
    network: Network,
    levels: Any,
    level_neurons: IntArray,
    *,
    tail_ms: int = _TAIL_MS,
    duration_ms: int | None = None,
    n_jobs: int = 1,
    stimulus_current: float = _STIMULUS_CURRENT,
    sample_period_ms: int = _SAMPLE_PERIOD_MS,
) -> RasterBatch:
    """Frozen-weight responses of a batch of events, each from the reset state (§IV-C.2).

    Parameters
    ----------
    network : Network
        Trained network; its weights are not changed.
    levels : sequence of 1-D int arrays, or ndarray of shape (E, L)
        Quantised event q_j per event, levels in [0, V), −1 = padding / no input.
    level_neurons : ndarray of shape (V, neurons_per_level), int
    tail_ms : int
        Silent tail after the input: T = 5·n + tail_ms (docs/methods.md §6).
    duration_ms : int, optional
        A fixed T for every event instead (docs/methods.md §6 alternative: 250).
    n_jobs : int
        Threads over chunks of events (−1: all cores); results do not depend on it.

    Returns
    -------
    RasterBatch
        E responses: spikes (K, 3) (event, t_ms, neuron) and each event's duration T.
    """
    network = _check_network(network)
    lv = _check_level_neurons(level_neurons, network, sample_period_ms)
    batch = _level_batch(levels, lv.shape[0], "levels")
    n_jobs = resolve_n_jobs(n_jobs)
    durations = response_durations_ms(
        batch.lengths, tail_ms=tail_ms,
        duration_ms=duration_ms, sample_period_ms=sample_period_ms,
    )
    flat, ptr = _schedules(batch, lv, sample_period_ms)
    return _batched_responses(network, flat, ptr, durations, n_jobs, stimulus_current)


def simulate_schedules(
    network: Network,
    stimulus_neuron_per_ms: Sequence[IntArray],
    *,
    durations_ms: Sequence[int] | IntArray | None = None,
    n_jobs: int = 1,
    stimulus_current: float = _STIMULUS_CURRENT,
) -> RasterBatch:
    """Frozen-weight responses to explicit per-ms stimulus schedules, each from reset.

    The low-level entry point under `simulate_responses`, for inputs that are not level
    sequences (a stimulus schedule from `cttm.encoding`, a single pulse in a test).

    Parameters
    ----------
    network : Network
    stimulus_neuron_per_ms : sequence of ndarray of shape (T_e,), int
        Per response, the neuron driven with ``stimulus_current`` in each ms, −1 for none.
    durations_ms : sequence of int, optional
        Simulated duration of each response (default: the schedule's length); a schedule
        shorter than its duration is silent after its end.
    n_jobs : int
        Threads over chunks of responses (−1: all cores).

    Returns
    -------
    RasterBatch
    """
    network = _check_network(network)
    n_jobs = resolve_n_jobs(n_jobs)
    if isinstance(stimulus_neuron_per_ms, np.ndarray) and stimulus_neuron_per_ms.ndim == 2:
        stimulus_neuron_per_ms = list(stimulus_neuron_per_ms)
    if isinstance(stimulus_neuron_per_ms, np.ndarray) or not isinstance(
        stimulus_neuron_per_ms, Sequence
    ):
        raise DataError(
            "stimulus_neuron_per_ms must be a sequence of 1-D schedules (one per response). "
            f"Got {type(stimulus_neuron_per_ms).__name__}."
        )
    schedules = [
        _check_schedule(x, network, f"stimulus_neuron_per_ms[{k}]")
        for k, x in enumerate(stimulus_neuron_per_ms)
    ]
    if durations_ms is None:
        durations = np.array([x.shape[0] for x in schedules], dtype=np.int64)
    else:
        durations = np.asarray(durations_ms, dtype=np.int64).ravel()
        if durations.shape != (len(schedules),) or np.any(durations < 0):
            raise DataError(
                f"durations_ms must hold one non-negative duration per schedule "
                f"({len(schedules)}). Got {np.asarray(durations_ms).tolist()}."
            )
    ptr = np.zeros(len(schedules) + 1, dtype=np.int64)
    np.cumsum([x.shape[0] for x in schedules], out=ptr[1:])
    flat = np.concatenate(schedules) if schedules else _EMPTY_INT
    return _batched_responses(network, flat, ptr, durations, n_jobs, stimulus_current)


def _batched_responses(
    network: Network,
    ext_flat: IntArray,
    ext_ptr: IntArray,
    durations: IntArray,
    n_jobs: int,
    stimulus_current: float,
) -> RasterBatch:
    net = _engine(network).arrays

    def chunk(start: int, stop: int) -> IntArray:
        return responses_kernel(
            net, ext_flat[ext_ptr[start] : ext_ptr[stop]],
            ext_ptr[start : stop + 1] - ext_ptr[start], durations[start:stop], start,
            float(stimulus_current),
        )

    parts = thread_map(chunk, chunk_bounds(len(durations), n_jobs), n_jobs)
    spikes = np.vstack(parts) if parts else np.zeros((0, 3), dtype=np.int64)
    return RasterBatch(spikes=spikes, durations_ms=durations, n_neurons=network.n_neurons)


@njit(cache=True, nogil=True)
def _shared_samples(flat, offsets, lengths, trunk_of):  # pragma: no cover - compiled
    """Leading samples each sequence shares with its event's trunk (both silent past n)."""
    out = np.empty(lengths.shape[0], dtype=np.int64)
    for r in range(lengths.shape[0]):
        k = trunk_of[r]
        n = min(lengths[r], lengths[k])
        j = 0
        while j < n and flat[offsets[r] + j] == flat[offsets[k] + j]:
            j += 1
        out[r] = j
    return out


def _prefix_plan(
    batch: _LevelBatch,
    event_ptr: IntArray,
    shared_samples: Sequence[Sequence[int]] | None,
    durations: IntArray,
    sample_period_ms: int,
) -> tuple[IntArray, IntArray, IntArray]:
    """Each event's trunk and each response's branch time, given the responses' durations
    (`response_durations_ms`; docs/methods.md §6)."""
    if shared_samples is None and len(batch) == event_ptr.shape[0] - 1:
        # One response per event (a live window, a single prefix; no event has none): each
        # is its own trunk and shares its whole run with itself — what the general rule
        # below gives, without its per-call array work (a window-mode prediction plans 10
        # networks per sample).
        return durations, event_ptr[:-1].copy(), durations.copy()
    return _general_prefix_plan(batch, event_ptr, shared_samples, durations,
                                sample_period_ms)


def _general_prefix_plan(
    batch: _LevelBatch,
    event_ptr: IntArray,
    shared_samples: Sequence[Sequence[int]] | None,
    durations: IntArray,
    sample_period_ms: int,
) -> tuple[IntArray, IntArray, IntArray]:
    """`_prefix_plan` for any number of responses per event."""
    n_events = event_ptr.shape[0] - 1
    counts = np.diff(event_ptr)
    event_index = np.repeat(np.arange(n_events), counts)
    # the trunk of an event: its longest run (then its longest input); ties → first
    key = durations * (1 << 20) + batch.lengths
    trunk = np.array(
        [event_ptr[e] + int(np.argmax(key[event_ptr[e] : event_ptr[e + 1]]))
         for e in range(n_events)],
        dtype=np.int64,
    )
    trunk_of = trunk[event_index]
    shared = _shared_samples(batch.flat, batch.offsets, batch.lengths, trunk_of)
    if shared_samples is not None:
        for e in range(n_events):
            given = np.asarray(shared_samples[e], dtype=np.int64)
            if given.shape != (counts[e],):
                raise DataError(
                    f"shared_samples[{e}] must have one count per prefix ({counts[e]}). "
                    f"Got shape {given.shape}."
                )
            true = shared[event_ptr[e] : event_ptr[e + 1]]
            wrong = np.flatnonzero((given > true) | (given < 0))
            wrong = wrong[event_ptr[e] + wrong != trunk[e]]
            if wrong.size:
                i = int(wrong[0])
                raise DataError(
                    f"shared_samples[{e}][{i}] = {given[i]}, but prefix {i} of event {e} "
                    f"shares only {true[i]} leading samples with the longest prefix. "
                    "With centred filters the last 2 samples of a prefix differ "
                    "(docs/methods.md §6)."
                )
            not_trunk = event_ptr[e] + np.arange(counts[e]) != trunk[e]
            shared[event_ptr[e] : event_ptr[e + 1]][not_trunk] = given[not_trunk]
    limit = np.minimum(durations, durations[trunk_of])
    branch_ms = np.minimum(shared * sample_period_ms, limit)
    # identical inputs (the trunk itself, or a copy of it): identical for the whole run
    same = (shared == batch.lengths) & (batch.lengths == batch.lengths[trunk_of])
    branch_ms[same] = limit[same]
    return durations, trunk, branch_ms


def _prefix_spikes(
    network: Network,
    batch: _LevelBatch,
    level_neurons: IntArray,
    event_ptr: IntArray,
    plan: tuple[IntArray, IntArray, IntArray],
    n_jobs: int,
    stimulus_current: float,
    sample_period_ms: int,
    schedules: tuple[IntArray, IntArray] | None = None,
) -> IntArray:
    """(response, t_ms, neuron) of every response of a checked batch, grouped by event
    (`schedules`: the batch's `_schedules`, when made already)."""
    durations, trunk, branch_ms = plan
    flat, ext_ptr = schedules or _schedules(batch, level_neurons, sample_period_ms)
    net = _engine(network).arrays
    n_events = event_ptr.shape[0] - 1

    def chunk(e0: int, e1: int) -> IntArray:
        if e0 == 0 and e1 == n_events:  # the whole batch: its arrays start at 0 already
            return prefix_kernel(net, flat, ext_ptr, durations, branch_ms, event_ptr, trunk,
                                 0, float(stimulus_current))
        r0, r1 = event_ptr[e0], event_ptr[e1]
        return prefix_kernel(
            net, flat[ext_ptr[r0] : ext_ptr[r1]], ext_ptr[r0 : r1 + 1] - ext_ptr[r0],
            durations[r0:r1], branch_ms[r0:r1], event_ptr[e0 : e1 + 1] - r0,
            trunk[e0:e1] - r0, r0, float(stimulus_current),
        )

    if n_jobs == 1 or n_events <= 1:
        return chunk(0, n_events) if n_events else np.zeros((0, 3), dtype=np.int64)
    parts = thread_map(chunk, chunk_bounds(n_events, n_jobs), n_jobs)
    return np.vstack(parts)


def simulate_prefix_responses(
    network: Network,
    prefix_levels: Sequence[Sequence[Any]],
    level_neurons: IntArray,
    *,
    shared_samples: Sequence[Sequence[int]] | None = None,
    tail_ms: int = _TAIL_MS,
    duration_ms: int | None = None,
    n_jobs: int = 1,
    stimulus_current: float = _STIMULUS_CURRENT,
    sample_period_ms: int = _SAMPLE_PERIOD_MS,
) -> RasterBatch:
    """Responses of several τ-prefixes of each event in one pass per event (docs/methods.md §6).

    With frozen weights, two inputs that agree on their first j samples have identical
    state up to ms 5·j. Per event the longest prefix (the trunk) is simulated once and
    its state copied at each other prefix's branch point; each prefix then runs only its
    own rest and silent tail. The result is identical to `simulate_responses` on every
    prefix separately (the tests check it).

    Parameters
    ----------
    network : Network
    prefix_levels : sequence over events of sequences of 1-D int arrays
        ``prefix_levels[e][i]`` is the quantised level sequence of prefix i of event e.
        With centred filters the last 2 samples of a prefix differ from the full event
        (docs/methods.md §2), which is why each prefix is given in full rather than as a length.
    level_neurons : ndarray of shape (V, neurons_per_level), int
    shared_samples : sequence over events of sequences of int, optional
        ``shared_samples[e][i]`` = leading samples prefix i shares with the event's longest
        prefix (n_τ − 2 for centred filters, n_τ for causal ones). When omitted it is
        found by comparing the level sequences, which is exact. When given, it is checked
        against the inputs (claiming more than is shared is an error) and used as is.
    tail_ms, duration_ms, n_jobs : as in `simulate_responses`

    Returns
    -------
    RasterBatch
        One response per (event, prefix), event-major in the given prefix order;
        ``event_index`` and ``prefix_index`` say which is which.
    """
    network = _check_network(network)
    lv = _check_level_neurons(level_neurons, network, sample_period_ms)
    n_jobs = resolve_n_jobs(n_jobs)
    if isinstance(prefix_levels, np.ndarray) or not isinstance(prefix_levels, Sequence):
        raise DataError(
            "prefix_levels must be a sequence (one entry per event) of sequences of level "
            f"sequences. Got {type(prefix_levels).__name__}."
        )
    if shared_samples is not None and len(shared_samples) != len(prefix_levels):
        raise DataError(
            f"shared_samples has {len(shared_samples)} entries but there are "
            f"{len(prefix_levels)} events."
        )
    counts = []
    rows: list[Any] = []
    for e, prefixes in enumerate(prefix_levels):
        if isinstance(prefixes, np.ndarray) and prefixes.ndim == 2:
            prefixes = list(prefixes)
        if isinstance(prefixes, np.ndarray) or not isinstance(prefixes, Sequence):
            raise DataError(
                f"prefix_levels[{e}] must be a sequence of level sequences (one per prefix). "
                f"Got {type(prefixes).__name__}."
            )
        if len(prefixes) == 0:
            raise DataError(f"prefix_levels[{e}] holds no prefixes. At least one is needed.")
        counts.append(len(prefixes))
        rows.extend(prefixes)
    event_ptr = np.zeros(len(counts) + 1, dtype=np.int64)
    np.cumsum(counts, out=event_ptr[1:])
    event_index = np.repeat(np.arange(len(counts)), counts)
    prefix_index = np.arange(event_ptr[-1]) - event_ptr[:-1][event_index]
    batch = _level_batch(
        rows, lv.shape[0], "prefix_levels",
        lambda k: f"prefix_levels[{event_index[k]}][{prefix_index[k]}]",
    )
    durations = response_durations_ms(batch.lengths, tail_ms=tail_ms, duration_ms=duration_ms,
                                      sample_period_ms=sample_period_ms)
    plan = _prefix_plan(batch, event_ptr, shared_samples, durations, sample_period_ms)
    spikes = _prefix_spikes(network, batch, lv, event_ptr, plan, n_jobs, stimulus_current,
                            sample_period_ms)
    # the kernel emits the trunk before its branches; put responses back in input order
    spikes = spikes[np.argsort(spikes[:, 0], kind="stable")]
    return RasterBatch(
        spikes=spikes,
        durations_ms=plan[0],
        n_neurons=network.n_neurons,
        event_index=event_index,
        prefix_index=prefix_index,
    )


@dataclass(frozen=True, kw_only=True, eq=False)
class PrefixCounts:
    """Spike counts of every prefix of every event in each network of a bank.

    Attributes
    ----------
    counts : list of ndarray of shape (R, N_i), int64
        Spikes per response and neuron in network i (response r = (event, prefix)).
    durations_ms : list of ndarray of shape (R,), int64
        T of each response in network i (it depends on network i's input column).
    event_index, prefix_index : ndarray of shape (R,), int64
        The event and the prefix of each response (event-major, prefixes in given order).
    """

    counts: list[IntArray]
    durations_ms: list[IntArray]
    event_index: IntArray
    prefix_index: IntArray


@njit(cache=True, nogil=True)
def _spike_counts(spikes, n_responses, n_neurons):  # pragma: no cover - compiled
    out = np.zeros((n_responses, n_neurons), dtype=np.int64)
    for k in range(spikes.shape[0]):
        out[spikes[k, 0], spikes[k, 2]] += 1
    return out


def simulate_prefix_counts(
    networks: Sequence[Network],
    prefix_levels: Sequence[Sequence[Any]],
    level_neurons: Sequence[IntArray],
    *,
    tail_ms: int = _TAIL_MS,
    duration_ms: int | None = None,
    n_jobs: int = 1,
    stimulus_current: float = _STIMULUS_CURRENT,
    sample_period_ms: int = _SAMPLE_PERIOD_MS,
    progress: Any = None,
) -> PrefixCounts:
    """Spike counts of many τ-prefixes of each event in a bank of networks, column by column.

    Network i sees column i of every prefix: the counts are those of
    ``simulate_prefix_responses(networks[i], [[p[:, i] for p in ev] for ev in prefix_levels],
    level_neurons[i])`` (the tests check it), with the inputs checked once for the whole
    bank and no spike lists kept, which is what a bank's per-sample prediction needs.

    Parameters
    ----------
    networks : sequence of Network
    prefix_levels : sequence over events of sequences of int ndarray of shape (n, m)
        ``prefix_levels[e][i]`` is prefix i of event e, one column per network
        (m = len(networks)); levels in [0, V_i), −1 = padding.
    level_neurons : sequence of ndarray of shape (V_i, neurons_per_level), int
    tail_ms, duration_ms, n_jobs : as in `simulate_responses`
    progress : callable (done, total), optional
        Called after each network.

    Returns
    -------
    PrefixCounts
    """
    networks = [_check_network(net) for net in networks]
    m = len(networks)
    if len(level_neurons) != m:
        raise DataError(f"level_neurons has {len(level_neurons)} entries but there are "
                        f"{m} networks.")
    lvs = [_check_level_neurons(lv, net, sample_period_ms)
           for lv, net in zip(level_neurons, networks, strict=True)]
    n_jobs = resolve_n_jobs(n_jobs)
    if isinstance(prefix_levels, np.ndarray) or not isinstance(prefix_levels, Sequence):
        raise DataError(
            "prefix_levels must be a sequence (one entry per event) of sequences of (n, m) "
            f"level arrays. Got {type(prefix_levels).__name__}."
        )
    counts = []
    rows: list[np.ndarray] = []
    for e, prefixes in enumerate(prefix_levels):
        if isinstance(prefixes, np.ndarray) or not isinstance(prefixes, Sequence) or \
                len(prefixes) == 0:
            raise DataError(f"prefix_levels[{e}] must be a non-empty sequence of (n, m) level "
                            f"arrays (one per prefix). Got {type(prefixes).__name__}.")
        for i, p in enumerate(prefixes):
            arr = np.asarray(p)
            if arr.ndim != 2 or arr.shape[1] != m or (arr.size and arr.dtype.kind not in "iu"):
                raise DataError(
                    f"prefix_levels[{e}][{i}] must be an int array of shape (n, {m}), one "
                    f"column per network. Got shape {arr.shape}, dtype {arr.dtype}."
                )
            rows.append(arr)
        counts.append(len(prefixes))
    event_ptr = np.zeros(len(counts) + 1, dtype=np.int64)
    np.cumsum(counts, out=event_ptr[1:])
    event_index = np.repeat(np.arange(len(counts)), counts)
    prefix_index = np.arange(event_ptr[-1]) - event_ptr[:-1][event_index]
    sizes = np.array([r.shape[0] for r in rows], dtype=np.int64)
    offsets = np.zeros(len(rows) + 1, dtype=np.int64)
    np.cumsum(sizes, out=offsets[1:])
    stacked = (np.concatenate(rows).astype(np.int64) if rows
               else np.zeros((0, m), dtype=np.int64))
    position = np.arange(stacked.shape[0]) - np.repeat(offsets[:-1], sizes) + 1
    nonempty = sizes > 0
    # the checks, lengths and durations of every network at once (a live window-mode
    # prediction calls this for one 20-sample window and 10 networks at every sample)
    columns = np.ascontiguousarray(stacked.T)  # (m, samples): network i's input is row i
    n_levels = np.array([lv.shape[0] for lv in lvs], dtype=np.int64)[:, None]
    bad = (columns < -1) | (columns >= n_levels)
    if bad.any():
        i = int(np.flatnonzero(bad.any(axis=1))[0])
        b = int(np.flatnonzero(bad[i])[0])
        k = int(np.searchsorted(offsets, b, side="right") - 1)
        raise DataError(
            f"prefix_levels[{event_index[k]}][{prefix_index[k]}] column {i} has level "
            f"{columns[i, b]} at sample {b - offsets[k]}; levels must be in "
            f"[0, {lvs[i].shape[0]}) or -1 for padding. Did you quantise with the same V?"
        )
    lengths = np.zeros((m, len(rows)), dtype=np.int64)
    if columns.size:
        lengths[:, nonempty] = np.maximum.reduceat(
            np.where(columns >= 0, position, 0), offsets[:-1][nonempty], axis=1)
    durations = [response_durations_ms(row, tail_ms=tail_ms, duration_ms=duration_ms,
                                       sample_period_ms=sample_period_ms) for row in lengths]
    schedules, ext_ptr = _bank_schedules(columns, lvs, offsets, sample_period_ms)
    out_counts, out_durations = [], []
    for i, (net, lv) in enumerate(zip(networks, lvs, strict=True)):
        batch = _LevelBatch(flat=columns[i], offsets=offsets, lengths=lengths[i])
        plan = _prefix_plan(batch, event_ptr, None, durations[i], sample_period_ms)
        spikes = _prefix_spikes(net, batch, lv, event_ptr, plan, n_jobs, stimulus_current,
                                sample_period_ms, (schedules[i], ext_ptr))
        out_counts.append(_spike_counts(spikes, len(rows), net.n_neurons))
        out_durations.append(plan[0])
        if progress is not None:
            progress(i + 1, m)
    return PrefixCounts(counts=out_counts, durations_ms=out_durations,
                        event_index=event_index, prefix_index=prefix_index)


# --------------------------------------------------------------------------- resuming


@dataclass(frozen=True, eq=False)
class ResponseState:
    """A frozen network's response paused at a step boundary (`advance_response`).

    Attributes
    ----------
    network : Network
    level_neurons : ndarray of shape (V, neurons_per_level), int64
        The level → neuron map its input goes through (checked once, at the start).
    stimulus_current, sample_period_ms : float, int
        The input current and the ms per sample.
    time_ms : int
        Steps simulated so far (the response's T if it ended here).
    n_samples : int
        Samples that drove it so far.
    counts : ndarray of shape (N,), int64
        Spikes of each neuron in steps [0, time_ms); never written.
    neurons : NeuronState
        The kernels' membrane state and synaptic events in flight.
    spikes : ndarray of shape (K, 2), int64, or None
        The (t_ms, neuron) spikes of steps [0, time_ms) in the simulator's order, kept
        when the response was started with ``record_spikes=True`` (None otherwise);
        never written.
    """

    network: Network
    level_neurons: IntArray
    stimulus_current: float
    sample_period_ms: int
    time_ms: int
    n_samples: int
    counts: IntArray
    neurons: NeuronState
    spikes: IntArray | None = None


def start_response(
    network: Network,
    level_neurons: IntArray,
    *,
    stimulus_current: float = _STIMULUS_CURRENT,
    sample_period_ms: int = _SAMPLE_PERIOD_MS,
    into: ResponseState | None = None,
    record_spikes: bool = False,
) -> ResponseState:
    """A response of `network` at rest at ms 0, before any input (as every response starts).

    Parameters
    ----------
    network : Network
    level_neurons : ndarray of shape (V, neurons_per_level), int
    stimulus_current, sample_period_ms : as in `simulate_responses`
    into : ResponseState, optional
        A response of the same network that gives its memory to the new one (it must not
        be used afterwards); without it a new state is allocated (its arrival lists hold
        every synapse: about 1 MB for the paper's network).
    record_spikes : bool
        Keep the spikes themselves (`ResponseState.spikes`), not only their counts, for
        descriptors that need their times.
    """
    network = _check_network(network)
    lv = _check_level_neurons(level_neurons, network, sample_period_ms)
    net = _engine(network).arrays
    if into is None:
        neurons = rest_state_kernel(net)
    elif not isinstance(into, ResponseState) or into.network is not network:
        raise DataError("into must be a ResponseState of the same network.")
    else:
        # the kernels' rest state (`rest_state_kernel`), written over the old one: the
        # same values (u = b · v_init is one rounded product either way), nothing in flight
        neurons = into.neurons
        neurons.v[:] = net.v_init
        neurons.u[:] = net.b * net.v_init
        neurons.pending_cnt[:] = 0
        neurons.current[:] = 0.0
    return ResponseState(network=network, level_neurons=lv,
                         stimulus_current=float(stimulus_current),
                         sample_period_ms=int(sample_period_ms), time_ms=0, n_samples=0,
                         counts=np.zeros(network.n_neurons, dtype=np.int64), neurons=neurons,
                         spikes=np.zeros((0, 2), dtype=np.int64) if record_spikes else None)


def advance_response(response: ResponseState, levels: Any, *, silent_ms: int = 0,
                     into: ResponseState | None = None) -> ResponseState:
    """`response` continued by the samples `levels`, then `silent_ms` ms without input.

    Sample j of `levels` drives ``level_neurons[q_j, r]`` at ms time_ms + period·j + r, so
    a response advanced from `start_response` by q[:a], then q[a:], then ``silent_ms=
    tail_ms`` equals ``simulate_responses(network, [q], level_neurons)``'s, spike for spike
    (the tests check it): the steps are the same compiled ones, paused at step boundaries.
    This is what extends a growing prefix sample by sample (docs/methods.md §6): keep the
    state after the samples that are final, and run each prefix's own rest and silent tail
    from a copy of it.

    Parameters
    ----------
    response : ResponseState
        From `start_response` or an earlier `advance_response`; left unchanged unless it
        is `into`.
    levels : 1-D int array
        Levels in [0, V); may be empty.
    silent_ms : int
        Steps without input after the samples.
    into : ResponseState, optional
        A response of the same network whose memory the run takes (the state is copied
        into it first, unless it is `response` itself, which is then advanced in place);
        it must not be used afterwards, only the returned state. Without it a new state
        is allocated.

    Returns
    -------
    ResponseState
    """
    column = np.asarray(levels).reshape(-1, 1)
    return advance_responses([response], column, silent_ms=silent_ms,
                             into=None if into is None else [into])[0]


def advance_responses(responses: Sequence[ResponseState], levels: Any, *, silent_ms: int = 0,
                      into: Sequence[ResponseState] | None = None) -> list[ResponseState]:
    """`advance_response` for several responses at once, response i taking column i of
    `levels` (k, m); the inputs are checked once (a bank of networks, one per feature).

    Returns
    -------
    list of ResponseState
    """
    rs = list(responses)
    for r in rs:
        if not isinstance(r, ResponseState):
            raise DataError(f"responses must be ResponseStates (see start_response). Got "
                            f"{type(r).__name__}.")
    arr = np.asarray(levels)
    if arr.ndim != 2 or arr.shape[1] != len(rs) or (arr.size and arr.dtype.kind not in "iu"):
        raise DataError(f"levels must be an int array of shape (k, {len(rs)}), one column "
                        f"per response. Got shape {arr.shape}, dtype {arr.dtype}.")
    arr = arr.astype(np.int64, copy=False)
    if arr.size:
        n_levels = np.array([r.level_neurons.shape[0] for r in rs])
        bad = np.flatnonzero((arr.min(axis=0) < 0) | (arr.max(axis=0) >= n_levels))
        if bad.size:
            i = int(bad[0])
            raise DataError(f"levels column {i} holds values outside [0, {n_levels[i]}) "
                            f"({arr[:, i].tolist()}); levels must be in [0, V). Give "
                            "silence as silent_ms.")
    silent = check_positive_int(silent_ms, "silent_ms", minimum=0)
    targets: list[ResponseState | None] = [None] * len(rs)
    if into is not None:
        targets = list(into)
        if len(targets) != len(rs) or any(
                not isinstance(t, ResponseState) or t.network is not r.network
                for t, r in zip(targets, rs, strict=False)):
            raise DataError("into must hold one ResponseState of the same network per "
                            "response.")
    return [_advance_one(r, arr[:, i], silent, targets[i]) for i, r in enumerate(rs)]


def _advance_one(response: ResponseState, column: IntArray, silent_ms: int,
                 into: ResponseState | None) -> ResponseState:
    period = response.sample_period_ms
    lv = response.level_neurons
    t0 = response.time_ms
    k = column.shape[0]
    ext = np.full(t0 + k * period, -1, dtype=np.int64)
    if k:
        ext[t0:].reshape(k, period)[:, : lv.shape[1]] = lv[column]
    net = _engine(response.network).arrays
    if into is None:
        neurons = rest_state_kernel(net)
        copy_state_kernel(response.neurons, neurons)
    else:
        neurons = into.neurons
        if into is not response:
            copy_state_kernel(response.neurons, neurons)
    t1 = t0 + k * period + silent_ms
    spikes = resume_kernel(net, neurons, ext, t0, t1, response.stimulus_current)
    counts = response.counts
    record = response.spikes
    if spikes.shape[0]:
        counts = counts + np.bincount(spikes[:, 1], minlength=counts.shape[0])
        if record is not None:
            record = np.concatenate([record, spikes])
    return ResponseState(network=response.network, level_neurons=lv,
                         stimulus_current=response.stimulus_current,
                         sample_period_ms=period, time_ms=t1,
                         n_samples=response.n_samples + k, counts=counts, neurons=neurons,
                         spikes=record)
