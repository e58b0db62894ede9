"""Polychronous neuronal groups of a trained network (Izhikevich 2006), found by simulation.

A polychronous group is a time-locked cascade that a few *anchor* neurons start: their
spikes, fired at delay-compensated times, arrive together at a common post-synaptic
("mother") neuron and make it fire, and its spike and theirs go on to fire others. The
search is Izhikevich's (polychron.m and polygroup.m of the 2006 paper, as revised in 2008):

1. For every excitatory mother neuron, the candidate anchors are its excitatory
   pre-synaptic neurons whose synapse onto it is strong, s > f·s_max (f = 0.95).
2. For every combination of `anchor_width` candidates (lexicographic, as polychron.m),
   the anchors are fired from rest at times that make their spikes reach the mother in
   the same step, and the frozen network is simulated for `max_group_ms`. With
   ``prune_weak_excitatory`` (the 2008 revision) weak excitatory → excitatory synapses
   (0 < s ≤ f·s_max) carry nothing during the search.
3. Every firing is linked to the excitatory spikes that arrived at the firing neuron in
   the `psp_window_ms` steps before it (polygroup.m's "recent PSPs"). The path length of a
   neuron is 1 + the longest path of a neuron linked into it (anchors: 0); the cascade is
   a group when its longest path reaches `min_path_length` and every anchor starts at least
   `min_anchor_links` links (polychron.m's "useful" test: an anchor the mother fires
   without is not part of the group).

Departures from the published code, each for a reason (docs/methods.md §8): the step is
cttm's own (detection at the start of a step, arrival at t_f + D − 1, two 0.5 ms
half-steps; docs/methods.md §4), so a group reproduces in `cttm.snn.simulate` spike for
spike; the search starts every neuron at its own resting state (the stable fixed point of
its v, u equations: v = −70 for RS, ≈ −64.41 for LTS; polygroup.m sets v = −70, u = 0.2·v
for all, RS's rest but not LTS's), so a group is the same cascade whenever its anchors
fire, shifted in time; an anchor is forced by I = 1000 in one step (as polygroup.m) and fires at
the start of the next; a link is counted against each neuron's previous spike, before this
step's spikes are recorded (polygroup.m records them first and so can lose a link of a
neuron that fires twice).

Everything here is arrays in, arrays out; the search is compiled (numba) and runs the
mother neurons in parallel threads, with results in mother order whatever the thread count.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
from numba import njit

from cttm._parallel import resolve_n_jobs, thread_map
from cttm._types import IntArray
from cttm.config import PolychronyConfig
from cttm.exceptions import DataError
from cttm.snn.izhikevich import SPIKE_THRESHOLD_MV
from cttm.snn.topology import Network

__all__ = ["ANCHOR_CURRENT", "PolychronousGroups", "find_groups", "search_network",
           "anchor_schedule", "anchor_set_count", "cascade", "resting_state",
           "strong_threshold"]

# polygroup.m: I = 1000 in one step fires a neuron from any state at the next step.
ANCHOR_CURRENT = 1000.0
# Bounds on stored groups (model files): far above what a 250-neuron network holds.
MAX_STORED_GROUPS = 1_000_000
MAX_GROUP_FIRINGS = 100_000


def strong_threshold(network: Network, config: PolychronyConfig) -> float:
    """The weight above which a synapse is strong: f·s_max (polychron.m: 0.95 · 10)."""
    return float(config.weight_fraction) * float(network.w_max)


def search_network(network: Network, config: PolychronyConfig) -> np.ndarray:
    """The weights the search simulates: weak E→E synapses zeroed when pruning (2008).

    Returns
    -------
    ndarray of shape (N, M), float64
        A copy of ``network.weights``.
    """
    w = np.array(network.weights, dtype=np.float64, copy=True)
    if config.prune_weak_excitatory:
        n_exc = network.n_excitatory
        weak = np.zeros(w.shape, dtype=bool)
        weak[:n_exc] = ((network.post[:n_exc] < n_exc) & (w[:n_exc] > 0.0)
                        & (w[:n_exc] <= strong_threshold(network, config)))
        w[weak] = 0.0
    return w


def anchor_schedule(delays_ms: Any) -> IntArray:
    """The step in which each anchor is forced so that all its spikes arrive together.

    An anchor forced in step f fires at the start of step f + 1 and reaches the mother
    through delay D in the input of step f + D (docs/methods.md §4), so f_j = D_max − D_j
    makes every arrival step D_max.

    >>> anchor_schedule([3, 7, 5]).tolist()
    [4, 0, 2]
    """
    d = np.asarray(delays_ms, dtype=np.int64)
    return d.max() - d


def resting_state(network: Network) -> tuple[np.ndarray, np.ndarray]:
    """(v, u) at each neuron's stable rest: 0.04v² + (5 − b)v + 140 = 0 (lower root), u = b·v.

    >>> from cttm.config import NetworkConfig
    >>> from cttm.snn.topology import build_network
    >>> v, u = resting_state(build_network(NetworkConfig(), np.random.default_rng(0)))
    >>> round(float(v[0]), 3), round(float(v[-1]), 3)   # RS, LTS
    (-70.0, -64.414)
    """
    b = np.asarray(network.b, dtype=np.float64)
    disc = (5.0 - b) ** 2 - 4.0 * 0.04 * 140.0
    if np.any(disc < 0):
        bad = int(np.flatnonzero(disc < 0)[0])
        raise DataError(f"Neuron {bad} (b = {b[bad]:g}) has no resting state: polychronous "
                        "groups are defined from rest.")
    v = (-(5.0 - b) - np.sqrt(disc)) / (2.0 * 0.04)
    return v, b * v


@dataclass(frozen=True, kw_only=True, eq=False)
class PolychronousGroups:
    """The polychronous groups of one network, as flat arrays.

    Parameters
    ----------
    mother : ndarray of shape (G,), int
        The neuron the anchors converge on.
    anchors : ndarray of shape (G, W), int
        The anchor neurons (pre-synaptic to the mother, ascending synapse order).
    longest_path : ndarray of shape (G,), int
    firing_ptr : ndarray of shape (G + 1,), int
        Group g's firings are rows ``firing_ptr[g]:firing_ptr[g+1]`` of the next two arrays.
    firing_time_ms : ndarray of shape (F,), int
        Time of each firing relative to the group's first one (≥ 0, ascending per group).
    firing_neuron : ndarray of shape (F,), int
    link_ptr : ndarray of shape (G + 1,), int
    links : ndarray of shape (K, 4), int
        (pre neuron, pre time, post neuron, post time) of each synaptic link, times
        relative to the group's first firing (for the raster figure).
    n_neurons : int
    """

    mother: IntArray
    anchors: IntArray
    longest_path: IntArray
    firing_ptr: IntArray
    firing_time_ms: IntArray
    firing_neuron: IntArray
    link_ptr: IntArray
    links: IntArray
    n_neurons: int

    def __post_init__(self) -> None:
        set_ = object.__setattr__
        for name in ("mother", "anchors", "longest_path", "firing_ptr", "firing_time_ms",
                     "firing_neuron", "link_ptr", "links"):
            arr = np.asarray(getattr(self, name))
            if arr.size and arr.dtype.kind not in "iu":
                raise DataError(f"Polychronous groups field '{name}' must be integer. "
                                f"Got dtype {arr.dtype}.")
            arr = np.array(arr, dtype=np.int64, copy=True)
            arr.setflags(write=False)
            set_(self, name, arr)
        g = self.mother.shape[0] if self.mother.ndim == 1 else -1
        if g < 0 or g > MAX_STORED_GROUPS:
            raise DataError(f"Polychronous groups need a 1-D 'mother' of at most "
                            f"{MAX_STORED_GROUPS} groups. Got shape {self.mother.shape}.")
        if self.anchors.ndim != 2 or self.anchors.shape[0] != g:
            raise DataError(f"'anchors' must have shape ({g}, W). Got {self.anchors.shape}.")
        if self.longest_path.shape != (g,):
            raise DataError(f"'longest_path' must have shape ({g},). "
                            f"Got {self.longest_path.shape}.")
        n = int(self.n_neurons)
        set_(self, "n_neurons", n)
        for ptr_name, total in (("firing_ptr", self.firing_time_ms.shape[0]),
                                ("link_ptr", self.links.shape[0] if self.links.ndim == 2 else -1)):
            ptr = getattr(self, ptr_name)
            if (ptr.shape != (g + 1,) or ptr[0] != 0 or ptr[-1] != total
                    or np.any(np.diff(ptr) < 0)):
                raise DataError(f"'{ptr_name}' must be {g + 1} non-decreasing offsets from "
                                f"0 to {total}.")
        if self.firing_neuron.shape != self.firing_time_ms.shape:
            raise DataError("'firing_neuron' and 'firing_time_ms' must have the same shape.")
        if np.any(np.diff(self.firing_ptr) > MAX_GROUP_FIRINGS):
            raise DataError(f"A group holds more than {MAX_GROUP_FIRINGS} firings.")
        if self.links.ndim != 2 or self.links.shape[1] != 4:
            raise DataError(f"'links' must have shape (K, 4). Got {self.links.shape}.")
        for name, arr in (("mother", self.mother), ("anchors", self.anchors),
                          ("firing_neuron", self.firing_neuron),
                          ("link neurons", self.links[:, [0, 2]])):
            if arr.size and (arr.min() < 0 or arr.max() >= n):
                raise DataError(f"Polychronous groups field '{name}' must hold neuron "
                                f"indices in [0, {n}).")
        if self.firing_time_ms.size and self.firing_time_ms.min() < 0:
            raise DataError("Group firing times must be >= 0 (relative to the first firing).")

    def __len__(self) -> int:
        return int(self.mother.shape[0])

    @property
    def sizes(self) -> IntArray:
        """Firings per group, shape (G,)."""
        return np.diff(self.firing_ptr)

    @property
    def spans_ms(self) -> IntArray:
        """Time from each group's first firing to its last, shape (G,)."""
        if not len(self):
            return np.zeros(0, dtype=np.int64)
        last = np.array([self.firing_time_ms[e - 1] if e > s else 0 for s, e in
                         zip(self.firing_ptr[:-1], self.firing_ptr[1:], strict=True)])
        return last.astype(np.int64)

    def firings(self, g: int) -> IntArray:
        """(time_ms, neuron) of group g's firings, shape (S, 2), time-ordered."""
        s, e = self.firing_ptr[g], self.firing_ptr[g + 1]
        return np.column_stack([self.firing_time_ms[s:e], self.firing_neuron[s:e]])

    def group_links(self, g: int) -> IntArray:
        """(pre neuron, pre time, post neuron, post time) of group g's links, shape (K, 4)."""
        return self.links[self.link_ptr[g]:self.link_ptr[g + 1]]

    def take(self, order: Any) -> PolychronousGroups:
        """The groups at positions `order` (e.g. the strongest first), as a new record."""
        idx = np.asarray(order, dtype=np.int64)
        fp, lp = self.firing_ptr, self.link_ptr
        f_rows = [np.arange(fp[g], fp[g + 1]) for g in idx]
        l_rows = [np.arange(lp[g], lp[g + 1]) for g in idx]
        f_cat = np.concatenate(f_rows) if f_rows else np.zeros(0, dtype=np.int64)
        l_cat = np.concatenate(l_rows) if l_rows else np.zeros(0, dtype=np.int64)
        return PolychronousGroups(
            mother=self.mother[idx], anchors=self.anchors[idx].reshape(idx.size, -1)
            if idx.size else self.anchors[:0], longest_path=self.longest_path[idx],
            firing_ptr=np.concatenate([[0], np.cumsum([r.size for r in f_rows])]).astype(
                np.int64), firing_time_ms=self.firing_time_ms[f_cat],
            firing_neuron=self.firing_neuron[f_cat],
            link_ptr=np.concatenate([[0], np.cumsum([r.size for r in l_rows])]).astype(
                np.int64), links=self.links[l_cat].reshape(-1, 4), n_neurons=self.n_neurons)

    def to_arrays(self) -> dict[str, np.ndarray]:
        """The record as named arrays (model files)."""
        return {"mother": self.mother, "anchors": self.anchors,
                "longest_path": self.longest_path, "firing_ptr": self.firing_ptr,
                "firing_time_ms": self.firing_time_ms, "firing_neuron": self.firing_neuron,
                "link_ptr": self.link_ptr, "links": self.links,
                "n_neurons": np.array([self.n_neurons], dtype=np.int64)}

    @classmethod
    def from_arrays(cls, arrays: dict[str, np.ndarray]) -> PolychronousGroups:
        """Rebuild from `to_arrays` output; every shape and index is checked."""
        names = ("mother", "anchors", "longest_path", "firing_ptr", "firing_time_ms",
                 "firing_neuron", "link_ptr", "links", "n_neurons")
        missing = [n for n in names if n not in arrays]
        if missing:
            raise DataError(f"The stored polychronous groups lack {missing}.")
        n = np.asarray(arrays["n_neurons"])
        if n.shape != (1,) or n.dtype.kind not in "iu" or not 0 < int(n[0]) <= 100_000:
            raise DataError("The stored polychronous groups have an invalid 'n_neurons'.")
        return cls(**{k: arrays[k] for k in names[:-1]}, n_neurons=int(n[0]))


# --------------------------------------------------------------------------- the search


@njit(cache=True, nogil=True)
def _grow(buf, count, extra):  # pragma: no cover - compiled
    """`buf` (2-D) with room for `extra` more rows after `count` (grown by doubling)."""
    if count + extra <= buf.shape[0]:
        return buf
    bigger = np.empty((max(2 * buf.shape[0], count + extra), buf.shape[1]), dtype=buf.dtype)
    bigger[:count] = buf[:count]
    return bigger


@njit(cache=True, nogil=True)
def _cascade(anchor_neurons, forced_step, post, delay, weights, n_syn, a, b, c, d, v0, u0,
             ring, in_ptr, in_pre, in_delay, in_w, duration, psp_window, v, u, pending,
             pending_cnt, current, fired, last_fired, firings, links):  # pragma: no cover
    """Simulate the frozen network from rest with the anchors forced; record the cascade.

    The step is `cttm.snn._kernels._advance` without plasticity (same order and
    arithmetic); the anchors' current is added where the external drive is. Returns
    (n_firings, n_links); rows of `firings` are (t, neuron), of `links`
    (pre, t_pre, post, t_post). `firings` must hold duration·N rows and `links`
    duration·(max in-degree)·N.
    """
    n = v.shape[0]
    for i in range(n):
        v[i] = v0[i]
        u[i] = u0[i]
        current[i] = 0.0
        last_fired[i] = -1
    pending_cnt[:] = 0
    nfir = 0
    nlink = 0
    slot = 0
    n_anchor = anchor_neurons.shape[0]
    for t in range(duration):
        nf = 0
        for i in range(n):
            if v[i] >= SPIKE_THRESHOLD_MV:
                fired[nf] = i
                nf += 1
                v[i] = c[i]
                u[i] = u[i] + d[i]
        # links against each neuron's previous spike, then record this step's spikes
        for q in range(nf):
            k = fired[q]
            for idx in range(in_ptr[k], in_ptr[k + 1]):
                p = in_pre[idx]
                tp = last_fired[p]
                if tp >= 0 and in_w[idx] > 0.0:
                    arrival = tp + in_delay[idx] - 1
                    if arrival <= t - 1 and arrival >= t - psp_window:
                        links[nlink, 0] = p
                        links[nlink, 1] = tp
                        links[nlink, 2] = k
                        links[nlink, 3] = t
                        nlink += 1
        for q in range(nf):
            k = fired[q]
            last_fired[k] = t
            firings[nfir, 0] = t
            firings[nfir, 1] = k
            nfir += 1
            base = k * n_syn
            for j in range(base, base + n_syn):
                s = slot + delay[j] - 1
                if s >= ring:
                    s -= ring
                pending[s, pending_cnt[s]] = j
                pending_cnt[s] += 1
        arrivals = pending_cnt[slot]
        for q in range(arrivals):
            j = pending[slot, q]
            current[post[j]] += weights[j]
        pending_cnt[slot] = 0
        for q in range(n_anchor):
            if forced_step[q] == t:
                current[anchor_neurons[q]] += 1000.0
        for i in range(n):
            vi = v[i]
            ui = u[i]
            ii = current[i]
            vi = vi + 0.5 * ((0.04 * vi + 5.0) * vi + 140.0 - ui + ii)
            vi = vi + 0.5 * ((0.04 * vi + 5.0) * vi + 140.0 - ui + ii)
            u[i] = ui + a[i] * (b[i] * vi - ui)
            v[i] = vi
            current[i] = 0.0
        slot += 1
        if slot == ring:
            slot = 0
    return nfir, nlink


@njit(cache=True, nogil=True)
def _mother_groups(mother, threshold, width, min_path, duration, psp_window, min_links,
                   post, delay, weights, n_syn, a, b, c, d, v0, u0, ring, in_ptr, in_pre,
                   in_delay, in_w, n_exc):  # pragma: no cover - compiled
    """Every group whose anchors converge on `mother`, in polychron.m's combination order.

    Returns (anchors (G, W), paths (G,), firing rows (F, 3) = (group, t, neuron),
    link rows (K, 5) = (group, pre, t_pre, post, t_post)), times absolute.
    """
    n = a.shape[0]
    # candidate anchors: strong excitatory synapses onto the mother, in synapse order
    cand_pre = np.empty(in_ptr[mother + 1] - in_ptr[mother], dtype=np.int64)
    cand_delay = np.empty_like(cand_pre)
    n_cand = 0
    for idx in range(in_ptr[mother], in_ptr[mother + 1]):
        if in_pre[idx] < n_exc and in_w[idx] > threshold:
            cand_pre[n_cand] = in_pre[idx]
            cand_delay[n_cand] = in_delay[idx]
            n_cand += 1
    out_anchors = np.empty((0, width), dtype=np.int64)
    out_paths = np.empty(0, dtype=np.int64)
    out_fir = np.empty((0, 3), dtype=np.int64)
    out_links = np.empty((0, 5), dtype=np.int64)
    if n_cand < width:
        return out_anchors, out_paths, out_fir, out_links
    max_in = 0
    for k in range(n):
        max_in = max(max_in, in_ptr[k + 1] - in_ptr[k])
    v = np.empty(n)
    u = np.empty(n)
    pending = np.zeros((ring, max(post.shape[0], 1)), dtype=np.int64)
    pending_cnt = np.zeros(ring, dtype=np.int64)
    current = np.zeros(n)
    fired = np.empty(n, dtype=np.int64)
    last_fired = np.empty(n, dtype=np.int64)
    firings = np.empty((duration * n, 2), dtype=np.int64)
    links = np.empty((max(duration * n * max_in, 1), 4), dtype=np.int64)
    path = np.zeros(n, dtype=np.int64)
    combo = np.arange(width)
    anchor_neurons = np.empty(width, dtype=np.int64)
    forced = np.empty(width, dtype=np.int64)
    n_groups = 0
    n_fir_out = 0
    n_link_out = 0
    while True:
        distinct = True
        dmax = 0
        for q in range(width):
            anchor_neurons[q] = cand_pre[combo[q]]
            dmax = max(dmax, cand_delay[combo[q]])
            for r in range(q):
                if anchor_neurons[r] == anchor_neurons[q]:
                    distinct = False
        if distinct:
            for q in range(width):
                forced[q] = dmax - cand_delay[combo[q]]
            nfir, nlink = _cascade(anchor_neurons, forced, post, delay, weights, n_syn, a, b,
                                   c, d, v0, u0, ring, in_ptr, in_pre, in_delay, in_w,
                                   duration, psp_window, v, u, pending, pending_cnt,
                                   current, fired, last_fired, firings, links)
            for k in range(n):
                path[k] = 0
            longest = 0
            for r in range(nlink):
                cand = path[links[r, 0]] + 1
                if cand > path[links[r, 2]]:
                    path[links[r, 2]] = cand
                if path[links[r, 2]] > longest:
                    longest = path[links[r, 2]]
            useful = longest >= min_path
            if useful:
                for q in range(width):
                    uses = 0
                    for r in range(nlink):
                        if links[r, 0] == anchor_neurons[q]:
                            uses += 1
                    if uses < min_links:
                        useful = False
                        break
            if useful:
                out_anchors = _grow(out_anchors, n_groups, 1)
                out_paths_new = np.empty(n_groups + 1, dtype=np.int64)
                out_paths_new[:n_groups] = out_paths[:n_groups]
                out_paths = out_paths_new
                out_anchors[n_groups, :] = anchor_neurons
                out_paths[n_groups] = longest
                out_fir = _grow(out_fir, n_fir_out, nfir)
                for r in range(nfir):
                    out_fir[n_fir_out, 0] = n_groups
                    out_fir[n_fir_out, 1] = firings[r, 0]
                    out_fir[n_fir_out, 2] = firings[r, 1]
                    n_fir_out += 1
                out_links = _grow(out_links, n_link_out, nlink)
                for r in range(nlink):
                    out_links[n_link_out, 0] = n_groups
                    for col in range(4):
                        out_links[n_link_out, col + 1] = links[r, col]
                    n_link_out += 1
                n_groups += 1
        # the next combination (polychron.m's order)
        k = width - 1
        while k >= 0 and combo[k] == n_cand - (width - k):
            k -= 1
        if k < 0:
            break
        combo[k] += 1
        for j in range(k + 1, width):
            combo[j] = combo[j - 1] + 1
    return (out_anchors[:n_groups], out_paths[:n_groups], out_fir[:n_fir_out],
            out_links[:n_link_out])


def _incoming(network: Network, weights: np.ndarray) -> tuple[IntArray, IntArray, IntArray,
                                                                np.ndarray]:
    """Incoming synapses of every neuron as CSR: (ptr, pre, delay, weight), in the order
    (pre ascending, slot ascending) — polychron.m's order of ``pre{i}``."""
    n, m = network.post.shape
    flat_post = network.post.ravel()
    order = np.argsort(flat_post, kind="stable")  # flat index p·M + slot: already sorted
    ptr = np.zeros(n + 1, dtype=np.int64)
    np.cumsum(np.bincount(flat_post, minlength=n), out=ptr[1:])
    pre = (order // m).astype(np.int64)
    return (ptr, pre, network.delay_ms.ravel()[order].astype(np.int64),
            np.ascontiguousarray(weights.ravel()[order], dtype=np.float64))


def cascade(network: Network, anchors: Any, forced_steps: Any, *,
            config: PolychronyConfig | None = None,
            duration_ms: int | None = None) -> tuple[IntArray, IntArray]:
    """The search's simulation of one anchor set: the network from rest, anchors forced.

    Parameters
    ----------
    network : Network
    anchors : sequence of int
        Neurons forced to fire (I = 1000 in their step, a spike at the start of the next).
    forced_steps : sequence of int
        The step in which each anchor is forced (`anchor_schedule` aligns them on a mother).
    config : PolychronyConfig, optional
        Pruning and the link window (default `PolychronyConfig()`).
    duration_ms : int, optional
        Steps simulated (default ``config.max_group_ms``).

    Returns
    -------
    firings : ndarray of shape (F, 2), int
        (t_ms, neuron), time-ordered, neurons ascending within a step.
    links : ndarray of shape (K, 4), int
        (pre neuron, pre time, post neuron, post time).
    """
    cfg = PolychronyConfig() if config is None else config
    anchor_arr = np.asarray(anchors, dtype=np.int64).ravel()
    steps = np.asarray(forced_steps, dtype=np.int64).ravel()
    if anchor_arr.shape != steps.shape or (anchor_arr.size and (
            anchor_arr.min() < 0 or anchor_arr.max() >= network.n_neurons or steps.min() < 0)):
        raise DataError("anchors must be neuron indices of the network, one non-negative "
                        "forced step each.")
    duration = int(cfg.max_group_ms if duration_ms is None else duration_ms)
    weights = search_network(network, cfg)
    ptr, pre, in_delay, in_w = _incoming(network, weights)
    n, m = network.post.shape
    ring = max(int(network.delay_ms.max()) if network.delay_ms.size else 1, 1)
    v0, u0 = resting_state(network)
    max_in = int(np.diff(ptr).max()) if n else 0
    firings = np.empty((duration * n, 2), dtype=np.int64)
    links = np.empty((max(duration * n * max_in, 1), 4), dtype=np.int64)
    nfir, nlink = _cascade(
        anchor_arr, steps, np.ascontiguousarray(network.post.ravel()),
        np.ascontiguousarray(network.delay_ms.ravel()), np.ascontiguousarray(weights.ravel()),
        m, network.a, network.b, network.c, network.d, v0, u0, ring, ptr, pre, in_delay, in_w,
        duration, int(cfg.psp_window_ms), np.empty(n), np.empty(n),
        np.zeros((ring, max(n * m, 1)), dtype=np.int64), np.zeros(ring, dtype=np.int64),
        np.zeros(n), np.empty(n, dtype=np.int64), np.empty(n, dtype=np.int64), firings, links)
    return firings[:nfir].copy(), links[:nlink].copy()


def find_groups(network: Network, config: PolychronyConfig | None = None, *,
                n_jobs: int = 1) -> PolychronousGroups:
    """All polychronous groups of a (trained) network, mother neurons ascending.

    Parameters
    ----------
    network : Network
        The network; its weights are read, never changed.
    config : PolychronyConfig, optional
        Search criteria (default: Izhikevich's, see the module docstring).
    n_jobs : int
        Threads over mother neurons (−1: all cores); the result does not depend on it.

    Returns
    -------
    PolychronousGroups
        Firing times are relative to each group's first firing.

    Examples
    --------
    A network whose weights are all below the strong threshold has no group:

    >>> from cttm.config import NetworkConfig
    >>> from cttm.snn.topology import build_network
    >>> net = build_network(NetworkConfig(), np.random.default_rng(0))
    >>> len(find_groups(net))
    0
    """
    cfg = PolychronyConfig() if config is None else config
    if not isinstance(cfg, PolychronyConfig):
        raise DataError(f"config must be a PolychronyConfig. Got {type(cfg).__name__}.")
    if not isinstance(network, Network):
        raise DataError(f"network must be a Network. Got {type(network).__name__}.")
    n_jobs = resolve_n_jobs(n_jobs)
    weights = search_network(network, cfg)
    ptr, pre, in_delay, in_w = _incoming(network, weights)
    threshold = strong_threshold(network, cfg)
    n, m = network.post.shape
    ring = max(int(network.delay_ms.max()) if network.delay_ms.size else 1, 1)
    post = np.ascontiguousarray(network.post.ravel(), dtype=np.int64)
    delay = np.ascontiguousarray(network.delay_ms.ravel(), dtype=np.int64)
    w_flat = np.ascontiguousarray(weights.ravel())
    v0, u0 = resting_state(network)
    args = (threshold, cfg.anchor_width, cfg.min_path_length, cfg.max_group_ms,
            cfg.psp_window_ms, cfg.min_anchor_links, post, delay, w_flat, m, network.a,
            network.b, network.c, network.d, v0, u0, ring, ptr, pre, in_delay, in_w,
            network.n_excitatory)
    # only mothers with enough strong candidates cost anything; skip the rest up front
    strong = (pre < network.n_excitatory) & (in_w > threshold)
    counts = np.add.reduceat(strong.astype(np.int64), ptr[:-1]) if pre.size else np.zeros(
        n, dtype=np.int64)
    counts[np.diff(ptr) == 0] = 0
    mothers = [i for i in range(network.n_excitatory) if counts[i] >= cfg.anchor_width]
    results = thread_map(_mother_groups, [(i, *args) for i in mothers], n_jobs)
    return _assemble(mothers, results, cfg.anchor_width, n)


def _assemble(mothers: list[int], results: list[Any], width: int, n: int) -> PolychronousGroups:
    mother, anchors, paths, f_ptr, f_t, f_n, l_ptr, links = [], [], [], [0], [], [], [0], []
    for i, (anc, pth, fir, lnk) in zip(mothers, results, strict=True):
        f_cut = np.searchsorted(fir[:, 0], np.arange(anc.shape[0] + 1))
        l_cut = np.searchsorted(lnk[:, 0], np.arange(anc.shape[0] + 1))
        for g in range(anc.shape[0]):
            rows = fir[f_cut[g]:f_cut[g + 1]]
            start = int(rows[:, 1].min())
            mother.append(i)
            anchors.append(anc[g])
            paths.append(int(pth[g]))
            f_t.append(rows[:, 1] - start)
            f_n.append(rows[:, 2])
            f_ptr.append(f_ptr[-1] + rows.shape[0])
            lr = lnk[l_cut[g]:l_cut[g + 1], 1:].copy()
            lr[:, 1] -= start
            lr[:, 3] -= start
            links.append(lr)
            l_ptr.append(l_ptr[-1] + lr.shape[0])
    empty = np.zeros(0, dtype=np.int64)
    return PolychronousGroups(
        mother=np.array(mother, dtype=np.int64),
        anchors=np.array(anchors, dtype=np.int64).reshape(len(mother), width),
        longest_path=np.array(paths, dtype=np.int64), firing_ptr=np.array(f_ptr),
        firing_time_ms=np.concatenate(f_t) if f_t else empty,
        firing_neuron=np.concatenate(f_n) if f_n else empty, link_ptr=np.array(l_ptr),
        links=np.concatenate(links) if links else np.zeros((0, 4), dtype=np.int64),
        n_neurons=n)


def anchor_set_count(network: Network, config: PolychronyConfig | None = None) -> int:
    """Σ over mothers of C(k_i, W): how many anchor sets `find_groups` simulates."""
    cfg = PolychronyConfig() if config is None else config
    _, pre, _, in_w = _incoming(network, search_network(network, cfg))
    strong = (pre < network.n_excitatory) & (in_w > strong_threshold(network, cfg))
    post_sorted = np.sort(network.post.ravel(), kind="stable")
    k = np.bincount(post_sorted[strong], minlength=network.n_neurons)[:network.n_excitatory]
    return int(sum(math.comb(int(c), cfg.anchor_width) for c in k))
