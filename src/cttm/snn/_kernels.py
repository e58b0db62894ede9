"""The compiled engine of `cttm.snn.simulate`: one Izhikevich/STDP step loop and its drivers.

Kernels take small records (named tuples, which numba passes by value) instead of long
argument lists:

- `NetworkArrays` (post, delay, weights, n_syn, a, b, c, d, v_init, ring): the network,
  synapse (p, m) at flat index p·M + m, weights writable (STDP trains them in place).
  `cttm.snn.simulate` builds it once per network and reuses it;
- `NeuronState` (v, u, pending, pending_cnt, current, fired): membrane state, the ring of
  synaptic events in flight, and the loop's scratch list of neurons detected in a step;
- `Drive` (ext, ext_current, noise, noise_current): the external input per ms;
- `Plasticity` (stdp, n_exc_syn, in_ptr, in_pre, in_syn, in_delay, sd, trace_hist) and
  `StdpRule` (pre_trace, ltd, trace_decay, update_interval, weight_bias, sd_decay, w_max):
  STDP bookkeeping and constants (off and unused for inference).

What keeps it fast and exact (docs/methods.md §4):

- delivery is event-driven: a spike detected at t_f appends each of its synapses to the
  arrival list of step t_f + D − 1 (a ring of ``ring`` lists); appending in detection
  order is the oracle's summation order (t_f, then p, then slot ascending), so each
  step's input is summed from 0 bit for bit as the reference does, with no sorting;
- the neuron update counts the neurons at or above threshold, so the next step's
  detection scan is skipped when there is none and stops at the last one;
- the pre-synaptic traces of the last H ms are kept in a ring of H rows, H a power of two
  ≥ ring + 1, so a trace D ms back is found with a mask instead of a division; depression
  is applied to every arriving synapse without a branch on its sign (the derivatives of
  inhibitory synapses are never read: only excitatory weights are updated);
- ring positions and the update countdown advance by one per step, with no division.

Only `cttm.snn.simulate` calls these; it checks every input first. The arithmetic and its
order are what the reference loop (`cttm.snn.reference`) and the shared test vectors pin.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from numba import njit

from cttm.snn.izhikevich import SPIKE_THRESHOLD_MV

__all__ = ["Drive", "NetworkArrays", "NeuronState", "Plasticity", "StdpRule", "copy_state_kernel",
           "prefix_kernel", "resume_kernel", "responses_kernel", "rest_state_kernel",
           "stdp_kernel"]

class NetworkArrays(NamedTuple):
    post: np.ndarray  # (N·M,) int64 target of synapse j = p·M + m (slot m of neuron p)
    delay: np.ndarray  # (N·M,) int64 ms
    weights: np.ndarray  # (N·M,) float64, trained in place by STDP
    n_syn: int  # M
    a: np.ndarray
    b: np.ndarray
    c: np.ndarray
    d: np.ndarray
    v_init: float
    ring: int  # max(max delay, 1): the arrival ring's length


class NeuronState(NamedTuple):
    v: np.ndarray
    u: np.ndarray
    pending: np.ndarray  # (ring, N·M) synapses arriving per ring slot
    pending_cnt: np.ndarray  # (ring,)
    current: np.ndarray  # (N,) all zeros between steps
    fired: np.ndarray  # (N,) scratch: neurons detected in a step


class Drive(NamedTuple):
    ext: np.ndarray  # neuron driven at each ms, −1 none
    ext_current: float
    noise: np.ndarray
    noise_current: float


class Plasticity(NamedTuple):
    stdp: bool
    n_exc_syn: int  # synapses j < n_exc_syn have an excitatory presynaptic neuron
    in_ptr: np.ndarray  # (N + 1,) incoming excitatory synapses of k: in_ptr[k]:in_ptr[k+1]
    in_pre: np.ndarray  # their presynaptic neuron
    in_syn: np.ndarray  # their index j
    in_delay: np.ndarray  # their delay
    sd: np.ndarray  # (N·M,) weight derivatives (only excitatory ones are used)
    trace_hist: np.ndarray  # (H, N) pre-synaptic trace at step t in row t % H, H = 2^k


class StdpRule(NamedTuple):
    pre_trace: float
    ltd: float
    trace_decay: float
    update_interval: int
    weight_bias: float
    sd_decay: float
    w_max: float


@njit(cache=True, nogil=True)
def _reserve(buf, count, extra):  # pragma: no cover - compiled
    """`buf` with room for `extra` more rows after `count` (grown by doubling)."""
    if count + extra <= buf.shape[0]:
        return buf
    bigger = np.empty((max(2 * buf.shape[0], count + extra) + 1024, 3), dtype=np.int64)
    bigger[:count] = buf[:count]
    return bigger


@njit(cache=True, nogil=True)
def _advance(t0, t1, response, net, state, drive, plastic, rule, buf,
             count):  # pragma: no cover - compiled
    """Advance the state in place from the start of step t0 towards the start of step t1.

    Spikes are written to ``buf`` from row ``count``. Returns (t, count): t == t1 when
    done, or the first step not simulated when ``buf`` might overflow in that step (the
    caller grows ``buf`` and calls again from t; the state is whole at step boundaries).
    ``buf`` is never replaced in here: reassigning an array inside this loop makes numba
    keep reference counts in the hot path and runs ~15× slower.
    """
    post, delay, weights, n_syn, a, b, c, d, _, ring = net
    v, u, pending, pending_cnt, current, fired = state
    ext, ext_current, noise, noise_current = drive
    stdp = plastic.stdp
    n_exc_syn = plastic.n_exc_syn
    in_ptr, in_pre, in_syn, in_delay = (plastic.in_ptr, plastic.in_pre, plastic.in_syn,
                                        plastic.in_delay)
    sd, trace_hist = plastic.sd, plastic.trace_hist
    pre_trace, ltd, trace_decay, update_interval, weight_bias, sd_decay, w_max = rule
    n = v.shape[0]
    hist_mask = trace_hist.shape[0] - 1
    n_ext = ext.shape[0]
    n_noise = noise.shape[0]
    # how many neurons are at or above threshold is unknown on entry: scan them all
    above = n
    slot = t0 % ring
    until_update = update_interval - (t0 % update_interval)  # steps to the next update
    for t in range(t0, t1):
        if count + n > buf.shape[0]:
            return t, count
        # 1. detect (neurons ascending) and reset; the update counted the neurons at or
        # above threshold, so the scan is skipped without one and stops at the last one
        nf = 0
        if above:
            for i in range(n):
                if v[i] >= SPIKE_THRESHOLD_MV:
                    fired[nf] = i
                    nf += 1
                    v[i] = c[i]
                    u[i] = u[i] + d[i]
                    buf[count, 0] = response
                    buf[count, 1] = t
                    buf[count, 2] = i
                    count += 1
                    if nf == above:
                        break
        # 2. potentiation: the pre trace at t - D only sees pre spikes delivered earlier
        if stdp:
            row = t & hist_mask
            for q in range(nf):
                trace_hist[row, fired[q]] = pre_trace
            for q in range(nf):
                k = fired[q]
                for idx in range(in_ptr[k], in_ptr[k + 1]):
                    t_pre = t - in_delay[idx]
                    if t_pre >= 0:
                        sd[in_syn[idx]] += trace_hist[t_pre & hist_mask, in_pre[idx]]
        # Schedule this step's spikes for step t + D − 1. Appending as we detect keeps
        # every step's arrival list in the oracle's summation order (t_f ascending, then
        # p ascending, then slot ascending) at no sorting cost.
        for q in range(nf):
            base = fired[q] * n_syn
            for j in range(base, base + n_syn):
                s = slot + delay[j] - 1
                if s >= ring:
                    s -= ring
                pending[s, pending_cnt[s]] = j
                pending_cnt[s] += 1
        # 3. synaptic input of this step, summed from 0 in arrival-list order (`current`
        # is all zeros here: the update below clears it after use)
        arrivals = pending_cnt[slot]
        if stdp:
            row = t & hist_mask
            for q in range(arrivals):
                j = pending[slot, q]
                target = post[j]
                current[target] += weights[j]
                sd[j] -= ltd * trace_hist[row, target]
        else:
            for q in range(arrivals):
                j = pending[slot, q]
                current[post[j]] += weights[j]
        pending_cnt[slot] = 0
        # 4. external drive
        if t < n_ext and ext[t] >= 0:
            current[ext[t]] += ext_current
        if t < n_noise and noise[t] >= 0:
            current[noise[t]] += noise_current
        # 5. two 0.5 ms half-steps of v, then u (written out: no fused multiply-add)
        above = 0
        for i in range(n):
            vi = v[i]
            ui = u[i]
            ii = current[i]
            vi = vi + 0.5 * ((0.04 * vi + 5.0) * vi + 140.0 - ui + ii)
            vi = vi + 0.5 * ((0.04 * vi + 5.0) * vi + 140.0 - ui + ii)
            u[i] = ui + a[i] * (b[i] * vi - ui)
            v[i] = vi
            current[i] = 0.0
            above += vi >= SPIKE_THRESHOLD_MV
        # 6. trace decay into the next history row; 7. the periodic weight update
        if stdp:
            row = t & hist_mask
            nxt = (t + 1) & hist_mask
            for i in range(n):
                trace_hist[nxt, i] = trace_decay * trace_hist[row, i]
        until_update -= 1
        if until_update == 0:
            until_update = update_interval
            if stdp:
                for j in range(n_exc_syn):
                    w = weight_bias + weights[j] + sd[j]
                    weights[j] = min(max(w, 0.0), w_max)
                    sd[j] = sd_decay * sd[j]
        slot += 1
        if slot == ring:
            slot = 0
    return t1, count


@njit(cache=True, nogil=True)
def _run(t0, t1, response, net, state, drive, plastic, rule, buf,
         count):  # pragma: no cover - compiled
    """`_advance` from t0 to t1, growing the spike buffer as needed; returns (buf, count)."""
    t = t0
    while True:
        t, count = _advance(t, t1, response, net, state, drive, plastic, rule, buf, count)
        if t >= t1:
            return buf, count
        buf = _reserve(buf, count, state.v.shape[0])


@njit(cache=True, nogil=True)
def _reset(state, net):  # pragma: no cover - compiled
    """The state at rest: v = v_init, u = b·v_init, nothing in flight."""
    for i in range(state.v.shape[0]):
        state.v[i] = net.v_init
        state.u[i] = net.b[i] * net.v_init
    state.pending_cnt[:] = 0


@njit(cache=True, nogil=True)
def _fresh_state(net):  # pragma: no cover - compiled
    n = net.a.shape[0]
    # pending[s] is read only below pending_cnt[s]: left unset (a cleared (ring, N·M)
    # array cost as much as simulating a live window's 150 ms)
    return NeuronState(np.empty(n), np.empty(n),
                       np.empty((net.ring, max(net.post.shape[0], 1)), dtype=np.int64),
                       np.zeros(net.ring, dtype=np.int64), np.zeros(n),
                       np.empty(n, dtype=np.int64))


@njit(cache=True, nogil=True)
def _no_plasticity():  # pragma: no cover - compiled
    """Plasticity and rule records of a frozen network (inference)."""
    noidx = np.zeros(0, dtype=np.int64)
    return (Plasticity(False, 0, noidx, noidx, noidx, noidx, np.zeros(0), np.zeros((1, 0))),
            StdpRule(0.0, 0.0, 0.0, 1, 0.0, 0.0, 0.0))


@njit(cache=True, nogil=True)
def stdp_kernel(net, drive, topo, rule, duration_ms):  # pragma: no cover - compiled
    """STDP run of `duration_ms` from rest; trains net.weights in place; (t, neuron) spikes.

    topo = (n_exc_syn, in_ptr, in_pre, in_syn, in_delay): the incoming excitatory
    synapses per neuron.
    """
    n = net.a.shape[0]
    state = _fresh_state(net)
    n_exc_syn, in_ptr, in_pre, in_syn, in_delay = topo
    hist = 1
    while hist < net.ring + 1:
        hist *= 2
    plastic = Plasticity(True, n_exc_syn, in_ptr, in_pre, in_syn, in_delay,
                         np.zeros(net.weights.shape[0]), np.zeros((hist, n)))
    _reset(state, net)
    buf = np.empty((4096, 3), dtype=np.int64)
    buf, count = _run(0, duration_ms, 0, net, state, drive, plastic, rule, buf, 0)
    return buf[:count, 1:].copy()


@njit(cache=True, nogil=True)
def responses_kernel(net, ext_flat, ext_ptr, durations, first_response,
                      ext_current):  # pragma: no cover - compiled
    """Each schedule ext_flat[ext_ptr[r]:ext_ptr[r+1]] from rest for durations[r] ms."""
    state = _fresh_state(net)
    plastic, rule = _no_plasticity()
    noext = np.zeros(0, dtype=np.int64)
    buf = np.empty((4096, 3), dtype=np.int64)
    count = 0
    for r in range(durations.shape[0]):
        _reset(state, net)
        drive = Drive(ext_flat[ext_ptr[r]:ext_ptr[r + 1]], ext_current, noext, 0.0)
        buf, count = _run(0, durations[r], first_response + r, net, state, drive, plastic,
                          rule, buf, count)
    return buf[:count].copy()


@njit(cache=True, nogil=True)
def prefix_kernel(net, ext_flat, ext_ptr, durations, branch_ms, event_ptr, trunk,
                   first_response, ext_current):  # pragma: no cover - compiled
    """Per event: simulate the trunk once, snapshot at every branch time, run the branches."""
    n = net.a.shape[0]
    ring = net.ring
    state = _fresh_state(net)
    v, u, pending, pending_cnt = state.v, state.u, state.pending, state.pending_cnt
    plastic, rule = _no_plasticity()
    noext = np.zeros(0, dtype=np.int64)
    max_branches = 0
    for e in range(event_ptr.shape[0] - 1):
        max_branches = max(max_branches, event_ptr[e + 1] - event_ptr[e] - 1)
    snap_v = np.empty((max_branches, n))
    snap_u = np.empty((max_branches, n))
    snap_pending = np.empty((max_branches, ring, pending.shape[1]), dtype=np.int64)
    snap_pending_cnt = np.empty((max_branches, ring), dtype=np.int64)
    buf = np.empty((4096, 3), dtype=np.int64)
    count = 0
    for e in range(event_ptr.shape[0] - 1):
        r0 = event_ptr[e]
        r1 = event_ptr[e + 1]
        k = trunk[e]
        others = np.empty(r1 - r0 - 1, dtype=np.int64)
        q = 0
        for r in range(r0, r1):
            if r != k:
                others[q] = r
                q += 1
        order = others[np.argsort(branch_ms[others], kind="mergesort")]
        # the trunk, pausing at each branch time to keep a copy of the state
        _reset(state, net)
        trunk_ext = ext_flat[ext_ptr[k]:ext_ptr[k + 1]]
        trunk_drive = Drive(trunk_ext, ext_current, noext, 0.0)
        trunk_start = count
        t = 0
        for j in range(order.shape[0]):
            stop = branch_ms[order[j]]
            buf, count = _run(t, stop, first_response + k, net, state, trunk_drive, plastic,
                              rule, buf, count)
            t = stop
            snap_v[j] = v
            snap_u[j] = u
            snap_pending_cnt[j] = pending_cnt
            for q in range(ring):  # only the pending part: the lists are mostly empty
                snap_pending[j, q, : pending_cnt[q]] = pending[q, : pending_cnt[q]]
        buf, count = _run(t, durations[k], first_response + k, net, state, trunk_drive,
                          plastic, rule, buf, count)
        trunk_stop = count
        # each branch: the trunk's spikes before the branch time, then its own rest
        for j in range(order.shape[0]):
            r = order[j]
            stop = branch_ms[r]
            shared = trunk_start
            while shared < trunk_stop and buf[shared, 1] < stop:
                shared += 1
            buf = _reserve(buf, count, shared - trunk_start)
            for s in range(trunk_start, shared):
                buf[count, 0] = first_response + r
                buf[count, 1] = buf[s, 1]
                buf[count, 2] = buf[s, 2]
                count += 1
            v[:] = snap_v[j]
            u[:] = snap_u[j]
            pending_cnt[:] = snap_pending_cnt[j]
            for q in range(ring):
                pending[q, : pending_cnt[q]] = snap_pending[j, q, : pending_cnt[q]]
            drive = Drive(ext_flat[ext_ptr[r]:ext_ptr[r + 1]], ext_current, noext, 0.0)
            buf, count = _run(stop, durations[r], first_response + r, net, state, drive,
                              plastic, rule, buf, count)
    return buf[:count].copy()


@njit(cache=True, nogil=True)
def rest_state_kernel(net):  # pragma: no cover - compiled
    """A frozen network's state at rest (as every response starts), for `resume_kernel`."""
    state = _fresh_state(net)
    _reset(state, net)
    state.current[:] = 0.0
    return state


@njit(cache=True, nogil=True)
def copy_state_kernel(src, dst):  # pragma: no cover - compiled
    """Copy `src` into `dst` (same network): v, u and the synaptic events in flight, only
    the filled part of each arrival list (as `prefix_kernel`'s snapshots)."""
    dst.v[:] = src.v
    dst.u[:] = src.u
    dst.pending_cnt[:] = src.pending_cnt
    for q in range(src.pending_cnt.shape[0]):
        dst.pending[q, : src.pending_cnt[q]] = src.pending[q, : src.pending_cnt[q]]


@njit(cache=True, nogil=True)
def resume_kernel(net, state, ext, t0, t1, ext_current):  # pragma: no cover - compiled
    """Advance a frozen network's `state` in place from the start of step t0 to the start
    of step t1, driven by `ext` (the neuron driven at each absolute ms, −1 none); the
    (t, neuron) spikes of those steps. The steps are `_advance`'s, so a response run in
    pieces equals the response run at once (the state is whole at step boundaries)."""
    plastic, rule = _no_plasticity()
    noext = np.zeros(0, dtype=np.int64)
    buf = np.empty((4096, 3), dtype=np.int64)
    drive = Drive(ext, ext_current, noext, 0.0)
    buf, count = _run(t0, t1, 0, net, state, drive, plastic, rule, buf, 0)
    return buf[:count, 1:].copy()
