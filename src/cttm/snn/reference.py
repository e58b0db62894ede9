"""The reference simulator: a plain, obviously correct step loop, used only as a test oracle.

One network, one stimulus schedule, 1 ms steps, written to be read against the
conventions of docs/methods.md §4 (spnet, Izhikevich 2006) line by line:

1. fired = {n : v ≥ 30}; v ← c, u ← u + d for them (recorded at this step t).
2. STDP: the trace of each fired neuron is set to 0.1; for each fired neuron k and each
   incoming excitatory synapse (p, m): sd[p, m] += trace of p at step t − delay[p, m].
3. A spike detected at step t_f arrives in the input of step t_f + delay − 1. The step's
   synaptic input is summed from 0 in the order (t_f ascending, presynaptic neuron
   ascending, slot ascending); an excitatory arrival also does
   sd[p, m] −= 1.2 × trace of the target at step t.
4. I = synaptic input, then + 20 on the stimulated neuron (and on the noise neuron).
5. v ← v + 0.5·((0.04·v + 5)·v + 140 − u + I) twice; u ← u + a·(b·v − u).
6. STDP: trace(t + 1) = 0.95 · trace(t).
7. STDP: after steps 999, 1999, …: excitatory w ← clip(0.01 + w + sd, 0, 10); sd ← 0.9·sd.

It is slow (pure Python per spike) on purpose: nothing clever to get wrong. The fast
engine in `simulate.py` must agree with it spike for spike.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from cttm._types import FloatArray, IntArray
from cttm.config import STDPConfig
from cttm.snn.izhikevich import SPIKE_THRESHOLD_MV, izhikevich_step, reset_state
from cttm.snn.stdp import apply_weight_update, decay_traces, ltd_factor
from cttm.snn.topology import Network

__all__ = ["ReferenceRun", "reference_run", "reference_responses"]

_DEFAULT_CURRENT = 20.0  # §IV-A: I = 20 on a stimulated neuron (QuantizeConfig default)


@dataclass(frozen=True, kw_only=True, eq=False)
class ReferenceRun:
    """The outcome of one reference simulation.

    Attributes
    ----------
    spikes : ndarray of shape (K, 2), int64
        (t_ms, neuron) in order of detection (t ascending, neuron ascending).
    weights : ndarray of shape (N, M), float64
        The weights at the end (unchanged when STDP is off).
    """

    spikes: IntArray
    weights: FloatArray


def reference_run(
    network: Network,
    stimulus_neuron_per_ms: IntArray,
    *,
    stdp: STDPConfig | None = None,
    noise_neuron_per_ms: IntArray | None = None,
    stimulus_current: float = _DEFAULT_CURRENT,
    noise_current: float = _DEFAULT_CURRENT,
) -> ReferenceRun:
    """Simulate one network from its reset state, with STDP on (``stdp`` given) or off.

    Parameters
    ----------
    network : Network
    stimulus_neuron_per_ms : ndarray of shape (T,), int
        The neuron driven with ``stimulus_current`` in each 1 ms step, −1 for none;
        T is the simulated duration in ms.
    stdp : STDPConfig, optional
        Plasticity on when given; weights are updated every ``update_interval_ms``.
    noise_neuron_per_ms : ndarray of shape (T,), int, optional
        A second driven neuron per ms (background noise), −1 for none.

    Returns
    -------
    ReferenceRun
    """
    ext = np.asarray(stimulus_neuron_per_ms, dtype=np.int64)
    noise = None if noise_neuron_per_ms is None else np.asarray(noise_neuron_per_ms, np.int64)
    n, m_slots = network.post.shape
    n_exc = network.n_excitatory
    post, delay = network.post, network.delay_ms
    weights = network.weights.copy()
    a, b, c, d = network.a, network.b, network.c, network.d
    v, u = reset_state(b, network.v_init_mv)

    duration_ms = ext.shape[0]
    # arrivals[t] lists (p, m) in the order they were scheduled, which is already
    # (t_f ascending, p ascending, m ascending) because we schedule as we detect.
    arrivals: list[list[tuple[int, int]]] = [[] for _ in range(duration_ms + network.max_delay_ms)]
    incoming_exc: list[list[tuple[int, int]]] = [[] for _ in range(n)]
    for p in range(n_exc):
        for m in range(m_slots):
            incoming_exc[post[p, m]].append((p, m))

    sd = np.zeros((n, m_slots))
    trace = np.zeros(n)
    trace_history: list[FloatArray] = []  # trace_history[t] = trace at step t (after step 2)
    ltd = ltd_factor(stdp) if stdp is not None else 0.0
    spikes: list[tuple[int, int]] = []

    for t in range(duration_ms):
        # 1. detect and reset
        fired = np.flatnonzero(v >= SPIKE_THRESHOLD_MV)
        for k in fired:
            spikes.append((t, int(k)))
        v[fired] = c[fired]
        u[fired] = u[fired] + d[fired]

        # 2. potentiation from the pre-synaptic traces (pre spikes delivered earlier)
        if stdp is not None:
            trace[fired] = stdp.pre_trace
            trace_history.append(trace.copy())
            for k in fired:
                for p, m in incoming_exc[k]:
                    t_pre = t - int(delay[p, m])
                    if t_pre >= 0:
                        sd[p, m] += trace_history[t_pre][p]
        for k in fired:
            for m in range(m_slots):
                arrivals[t + int(delay[k, m]) - 1].append((int(k), m))

        # 3. synaptic input of this step, summed in the fixed order, with depression
        current = np.zeros(n)
        for p, m in arrivals[t]:
            target = post[p, m]
            current[target] += weights[p, m]
            if stdp is not None and p < n_exc:
                sd[p, m] -= ltd * trace[target]
        arrivals[t] = []

        # 4. external drive
        if ext[t] >= 0:
            current[ext[t]] += stimulus_current
        if noise is not None and noise[t] >= 0:
            current[noise[t]] += noise_current

        # 5. neuron update
        v, u = izhikevich_step(v, u, current, a, b)

        if stdp is not None:
            # 6. trace decay; 7. weight update once per interval
            trace = decay_traces(trace, stdp)
            if (t + 1) % stdp.update_interval_ms == 0:
                weights, sd = apply_weight_update(weights, sd, n_exc, network.w_max, stdp)

    spike_arr = np.array(spikes, dtype=np.int64).reshape(-1, 2)
    return ReferenceRun(spikes=spike_arr, weights=weights)


def reference_responses(
    network: Network,
    stimulus_neuron_per_ms: list[IntArray],
    *,
    stimulus_current: float = _DEFAULT_CURRENT,
) -> IntArray:
    """Frozen-weight responses of a batch of events, each from the reset state.

    Parameters
    ----------
    network : Network
    stimulus_neuron_per_ms : list of ndarray of shape (T_e,), int
        One schedule per event; its length is the event's simulated duration.

    Returns
    -------
    ndarray of shape (K, 3), int64
        (event, t_ms, neuron), events in order.
    """
    parts = []
    for e, ext in enumerate(stimulus_neuron_per_ms):
        run = reference_run(network, ext, stimulus_current=stimulus_current)
        col = np.full((run.spikes.shape[0], 1), e, dtype=np.int64)
        parts.append(np.hstack([col, run.spikes]))
    return np.vstack(parts) if parts else np.zeros((0, 3), dtype=np.int64)
