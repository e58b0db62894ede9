"""Activated polychronous groups of a response, and their similarity (SNN-PNG, §V-C).

A response (the firing map G of one network for one presentation, §IV-C.2) *activates* a
polychronous group (`cttm.snn.polychrony`) at offset o when at least a fraction
``min_activation`` of the group's firings (t_j, n_j) recur in G: neuron n_j fires within
±``jitter_ms`` of o + t_j. Candidate offsets are o = t − t_j + δ, |δ| ≤ jitter, for every
spike (t, n_j) of a group neuron, so every alignment that could match is tried. Matching
offsets each within 2·jitter of the previous one form a run, one activation (the same
cascade seen at shifted alignments), placed at the run's best alignment: most firings
matched, then the smallest summed timing error, then the earliest. Each response becomes
the sequence of its activated groups in order of activation (offset, then group index):
`GroupSequences`.

Two responses are compared as Rekabdar et al. compare presentations (§V-C: "PNG extracted
from G_ki were used as features, and the Jaccard similarity and Longest Common Sequence
(LCS) algorithm are used"): the Jaccard index of their sets of activated groups and the
LCS of their activation sequences divided by the longer sequence's length, averaged:
sim = (J + LCS/max(len)) / 2 in [0, 1]. Two responses that activate nothing are identical
(sim = 1); one empty and one not score 0. docs/methods.md §8 records what the papers leave
open and what was chosen.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from numba import njit

from cttm._parallel import chunk_bounds, resolve_n_jobs, thread_map
from cttm._types import FloatArray, IntArray
from cttm.exceptions import DataError
from cttm.snn.polychrony import PolychronousGroups
from cttm.snn.raster import RasterBatch

__all__ = ["GroupSequences", "activated_groups", "group_similarity_matrix"]

MAX_STORED_ACTIVATIONS = 50_000_000


@dataclass(frozen=True, kw_only=True, eq=False)
class GroupSequences:
    """The activated groups of R responses, each in order of activation (CSR layout).

    Parameters
    ----------
    ptr : ndarray of shape (R + 1,), int
        Response r's activations are entries ``ptr[r]:ptr[r+1]``.
    group : ndarray of shape (A,), int
        Index of the activated group (into the network's `PolychronousGroups`).
    time_ms : ndarray of shape (A,), int
        Activation offset o (where the group's first firing falls in the response).
    n_groups : int
        Number of groups of the network the indices refer to.
    """

    ptr: IntArray
    group: IntArray
    time_ms: IntArray
    n_groups: int

    def __post_init__(self) -> None:
        set_ = object.__setattr__
        for name in ("ptr", "group", "time_ms"):
            arr = np.asarray(getattr(self, name))
            if arr.size and arr.dtype.kind not in "iu":
                raise DataError(f"Group sequences field '{name}' must be integer. "
                                f"Got dtype {arr.dtype}.")
            arr = np.array(arr, dtype=np.int64, copy=True).ravel()
            arr.setflags(write=False)
            set_(self, name, arr)
        set_(self, "n_groups", int(self.n_groups))
        a = self.group.shape[0]
        if self.ptr.size < 1 or self.ptr[0] != 0 or self.ptr[-1] != a or np.any(
                np.diff(self.ptr) < 0):
            raise DataError(f"Group sequences 'ptr' must be non-decreasing offsets from 0 to "
                            f"{a}.")
        if self.time_ms.shape != (a,) or a > MAX_STORED_ACTIVATIONS:
            raise DataError(f"Group sequences need one time per activation (at most "
                            f"{MAX_STORED_ACTIVATIONS}).")
        if a and (self.group.min() < 0 or self.group.max() >= self.n_groups):
            raise DataError(f"Group sequences hold group indices outside [0, {self.n_groups}).")

    def __len__(self) -> int:
        return int(self.ptr.shape[0] - 1)

    def sequence(self, r: int) -> IntArray:
        """Group indices activated by response r, in order of activation."""
        return self.group[self.ptr[r]:self.ptr[r + 1]]

    def activations(self, r: int) -> IntArray:
        """(time_ms, group) of response r's activations, shape (A_r, 2)."""
        s, e = self.ptr[r], self.ptr[r + 1]
        return np.column_stack([self.time_ms[s:e], self.group[s:e]])

    @property
    def lengths(self) -> IntArray:
        return np.diff(self.ptr)

    def take(self, order: Any) -> GroupSequences:
        """The sequences of responses `order`, in that order."""
        idx = np.asarray(order, dtype=np.int64).ravel()
        parts = [np.arange(self.ptr[r], self.ptr[r + 1]) for r in idx]
        rows = np.concatenate(parts) if parts else np.zeros(0, dtype=np.int64)
        ptr = np.zeros(idx.size + 1, dtype=np.int64)
        np.cumsum([p.size for p in parts], out=ptr[1:])
        return GroupSequences(ptr=ptr, group=self.group[rows], time_ms=self.time_ms[rows],
                              n_groups=self.n_groups)

    def to_arrays(self) -> dict[str, np.ndarray]:
        return {"ptr": self.ptr, "group": self.group, "time_ms": self.time_ms,
                "n_groups": np.array([self.n_groups], dtype=np.int64)}

    @classmethod
    def from_arrays(cls, arrays: dict[str, np.ndarray]) -> GroupSequences:
        missing = [k for k in ("ptr", "group", "time_ms", "n_groups") if k not in arrays]
        if missing:
            raise DataError(f"The stored group sequences lack {missing}.")
        n = np.asarray(arrays["n_groups"])
        if n.shape != (1,) or n.dtype.kind not in "iu" or int(n[0]) < 0:
            raise DataError("The stored group sequences have an invalid 'n_groups'.")
        return cls(ptr=arrays["ptr"], group=arrays["group"], time_ms=arrays["time_ms"],
                   n_groups=int(n[0]))


@njit(cache=True, nogil=True)
def _by_neuron(times, neurons, n_spikes, n_neurons, n_ptr, n_times, fill):  # pragma: no cover
    """Spike times grouped by neuron (CSR in n_ptr/n_times), in the given order."""
    n_ptr[:] = 0
    for k in range(n_spikes):
        n_ptr[neurons[k] + 1] += 1
    for i in range(n_neurons):
        n_ptr[i + 1] += n_ptr[i]
        fill[i] = n_ptr[i]
    for k in range(n_spikes):
        i = neurons[k]
        n_times[fill[i]] = times[k]
        fill[i] += 1


@njit(cache=True, nogil=True)
def _may_activate(a, b, need, g_t, g_n, n_ptr, n_times, shift, jitter, bound,
                  pair_base):  # pragma: no cover - compiled
    """False when no offset can collect `need` votes: an upper bound first.

    Each spike of a group neuron adds one to every offset it could match, without the
    once-per-firing rule, so bound[o] ≥ the votes of o. The pass has no data-dependent
    branch; most groups peak far below `need` and are done after it. Returns
    (possible, pair_base) — the scratch array may grow.
    """
    n_pairs = 0
    for j in range(a, b):
        i = g_n[j]
        n_pairs += n_ptr[i + 1] - n_ptr[i]
    if n_pairs < need:
        return False, pair_base
    if n_pairs > pair_base.shape[0]:
        pair_base = np.empty(2 * n_pairs, dtype=np.int64)
    n_pairs = 0
    peak = 0
    for j in range(a, b):
        i = g_n[j]
        tj = g_t[j]
        for q in range(n_ptr[i], n_ptr[i + 1]):
            idx = n_times[q] - tj + shift
            pair_base[n_pairs] = idx
            n_pairs += 1
            for delta in range(-jitter, jitter + 1):
                v = bound[idx + delta] + 1
                bound[idx + delta] = v
                peak = max(peak, v)
    for q in range(n_pairs):
        idx = pair_base[q]
        for delta in range(-jitter, jitter + 1):
            bound[idx + delta] = 0
    return peak >= need, pair_base


@njit(cache=True, nogil=True)
def _activate(spikes, bounds, durations, events, n_neurons, g_ptr, g_t, g_n, need, jitter,
              r0, r1):  # pragma: no cover - compiled
    """Activations of responses r0..r1−1: rows (response, offset, group), sorted.

    Per group, every spike (t, n_j) of a group neuron votes for the offsets
    o = t − t_j + δ (|δ| ≤ jitter) once per firing j, so an offset's votes are the number
    of the group's firings matched there; only offsets with at least `need` votes are
    scored for their timing error and chained into runs.

    Consecutive responses of one event (its τ-prefixes, which share the trunk of their
    simulation) are screened together first: a group that cannot collect `need` votes in
    the union of their spikes (`_may_activate`, each distinct spike once) cannot in any of
    them, so only the groups that pass are voted on per response. The screen removes
    work, never an activation.
    """
    n_groups = g_ptr.shape[0] - 1
    max_t = 1
    for r in range(r0, r1):
        max_t = max(max_t, durations[r])
    max_span = 0
    for g in range(n_groups):
        if g_ptr[g + 1] > g_ptr[g]:
            max_span = max(max_span, g_t[g_ptr[g + 1] - 1])
    fired = np.zeros((max_t, n_neurons), dtype=np.bool_)
    n_ptr = np.zeros(n_neurons + 1, dtype=np.int64)
    n_spk = max(spikes.shape[0], 1)
    n_times = np.empty(n_spk, dtype=np.int64)
    u_times = np.empty(n_spk, dtype=np.int64)
    u_neurons = np.empty(n_spk, dtype=np.int64)
    fill = np.empty(n_neurons, dtype=np.int64)
    shift = max_span + jitter
    size = max_t + shift + jitter + 1
    votes = np.zeros(size, dtype=np.int64)
    voter = np.full(size, -1, dtype=np.int64)  # last firing j that voted for an offset
    touched = np.empty(size, dtype=np.int64)
    matched = np.empty(size, dtype=np.int64)
    bound = np.zeros(size, dtype=np.int64)
    pair_base = np.empty(1024, dtype=np.int64)
    candidates = np.empty(max(n_groups, 1), dtype=np.int64)
    out = np.empty((1024, 3), dtype=np.int64)
    n_out = 0
    run_start = r0
    while run_start < r1:
        run_end = run_start + 1
        while run_end < r1 and events[run_end] == events[run_start]:
            run_end += 1
        # the screen: the union of the run's spikes, each (t, neuron) once
        n_union = 0
        for k in range(bounds[run_start], bounds[run_end]):
            t, i = spikes[k, 1], spikes[k, 2]
            if not fired[t, i]:
                fired[t, i] = True
                u_times[n_union] = t
                u_neurons[n_union] = i
                n_union += 1
        for k in range(n_union):
            fired[u_times[k], u_neurons[k]] = False
        _by_neuron(u_times, u_neurons, n_union, n_neurons, n_ptr, n_times, fill)
        n_cand = 0
        for g in range(n_groups):
            a, b = g_ptr[g], g_ptr[g + 1]
            if b - a < need[g]:
                continue
            ok, pair_base = _may_activate(a, b, need[g], g_t, g_n, n_ptr, n_times, shift,
                                          jitter, bound, pair_base)
            if ok:
                candidates[n_cand] = g
                n_cand += 1
        for r in range(run_start, run_end):
            s0, s1 = bounds[r], bounds[r + 1]
            dur = durations[r]
            for k in range(s0, s1):
                fired[spikes[k, 1], spikes[k, 2]] = True
            _by_neuron(spikes[s0:s1, 1], spikes[s0:s1, 2], s1 - s0, n_neurons, n_ptr,
                       n_times, fill)
            rows_start = n_out
            for c in range(n_cand):
                g = candidates[c]
                a, b = g_ptr[g], g_ptr[g + 1]
                if run_end - run_start > 1:  # a run of one was screened on its own spikes
                    ok, pair_base = _may_activate(a, b, need[g], g_t, g_n, n_ptr, n_times,
                                                  shift, jitter, bound, pair_base)
                    if not ok:
                        continue
                n_touched = 0
                for j in range(a, b):
                    i = g_n[j]
                    for q in range(n_ptr[i], n_ptr[i + 1]):
                        base = n_times[q] - g_t[j]
                        for delta in range(-jitter, jitter + 1):
                            o = base + delta
                            if o < -jitter or o >= dur:
                                continue
                            idx = o + shift
                            if voter[idx] == j:
                                continue  # this firing already counted at this offset
                            if votes[idx] == 0:
                                touched[n_touched] = idx
                                n_touched += 1
                            voter[idx] = j
                            votes[idx] += 1
                n_match = 0
                for q in range(n_touched):
                    idx = touched[q]
                    if votes[idx] >= need[g]:
                        matched[n_match] = idx - shift
                        n_match += 1
                    votes[idx] = 0
                    voter[idx] = -1
                if n_match == 0:
                    continue
                offs = np.sort(matched[:n_match])
                last = -(1 << 60)  # last matching offset of the open run
                best_o = 0
                best_score = -1
                for q in range(n_match + 1):
                    if q == n_match or (best_score >= 0 and offs[q] > last + 2 * jitter):
                        if best_score >= 0:  # close the run: keep its best alignment
                            if n_out == out.shape[0]:
                                bigger = np.empty((2 * out.shape[0], 3), dtype=np.int64)
                                bigger[:n_out] = out[:n_out]
                                out = bigger
                            out[n_out, 0] = r
                            out[n_out, 1] = best_o
                            out[n_out, 2] = g
                            n_out += 1
                            best_score = -1
                        if q == n_match:
                            break
                    o = offs[q]
                    count = 0
                    error = 0
                    for j in range(a, b):
                        i = g_n[j]
                        centre = o + g_t[j]
                        for dist in range(jitter + 1):  # the nearest spike within the jitter
                            if (centre - dist >= 0 and centre - dist < dur
                                    and fired[centre - dist, i]) or (
                                    dist > 0 and centre + dist >= 0 and centre + dist < dur
                                    and fired[centre + dist, i]):
                                count += 1
                                error += dist
                                break
                    # most firings matched, then the smallest total timing error
                    score = count * (jitter * (b - a) + 1) - error
                    if score > best_score:
                        best_score = score
                        best_o = o
                    last = o
            # order this response's activations by (offset, group)
            m = n_out - rows_start
            if m > 1:
                keys = np.empty(m, dtype=np.int64)
                for q in range(m):
                    keys[q] = (out[rows_start + q, 1] + shift) * (n_groups + 1) + out[
                        rows_start + q, 2]
                order = np.argsort(keys, kind="mergesort")
                block = out[rows_start:n_out].copy()
                for q in range(m):
                    out[rows_start + q] = block[order[q]]
            for k in range(s0, s1):
                fired[spikes[k, 1], spikes[k, 2]] = False
        run_start = run_end
    return out[:n_out]


def activated_groups(batch: RasterBatch, groups: PolychronousGroups, *, jitter_ms: int = 1,
                     min_activation: float = 0.5, n_jobs: int = 1) -> GroupSequences:
    """The groups each response of `batch` activates, in order of activation.

    Parameters
    ----------
    batch : RasterBatch
        Responses of the network the groups were found in (spikes (K, 3): response,
        t_ms, neuron).
    groups : PolychronousGroups
    jitter_ms : int
        A group firing at t_j matches a spike of its neuron within ±jitter_ms of o + t_j.
    min_activation : float in (0, 1]
        Fraction of the group's firings that must match (rounded up).
    n_jobs : int
        Threads over chunks of responses; the result does not depend on it.

    Returns
    -------
    GroupSequences
        One sequence per response, in batch order.
    """
    if groups.n_neurons != batch.n_neurons:
        raise DataError(f"The groups were found in a network of {groups.n_neurons} neurons; "
                        f"the responses have {batch.n_neurons}.")
    n_jobs = resolve_n_jobs(n_jobs)
    n_resp = len(batch)
    # A RasterBatch is sorted by response, which is all the kernel needs: the order of a
    # response's own spikes changes no vote, and its activations are sorted at the end.
    spikes = np.ascontiguousarray(batch.spikes, dtype=np.int64)
    bounds = np.searchsorted(spikes[:, 0], np.arange(n_resp + 1)).astype(np.int64)
    durations = np.asarray(batch.durations_ms, dtype=np.int64)
    sizes = groups.sizes
    need = np.maximum(1, np.ceil(min_activation * np.asarray(sizes, dtype=np.float64)
                                 - 1e-9)).astype(np.int64)
    # responses of one event (its τ-prefixes) are screened together when adjacent
    events = (np.arange(n_resp, dtype=np.int64) if batch.event_index is None
              else np.asarray(batch.event_index, dtype=np.int64))
    args = (spikes, bounds, durations, events, int(batch.n_neurons), groups.firing_ptr,
            groups.firing_time_ms, groups.firing_neuron, need, int(jitter_ms))
    chunks = chunk_bounds(n_resp, n_jobs)
    parts = thread_map(_activate, [(*args, s, e) for s, e in chunks], n_jobs)
    rows = np.concatenate(parts) if parts else np.zeros((0, 3), dtype=np.int64)
    ptr = np.searchsorted(rows[:, 0], np.arange(n_resp + 1)).astype(np.int64)
    return GroupSequences(ptr=ptr, group=rows[:, 2], time_ms=rows[:, 1], n_groups=len(groups))


@njit(cache=True, nogil=True)
def _similarities(q_ptr, q_seq, q_set_ptr, q_set, t_ptr, t_seq, t_set_ptr, t_set, r0,
                  r1):  # pragma: no cover - compiled
    n_t = t_ptr.shape[0] - 1
    out = np.zeros((r1 - r0, n_t))
    longest = 1
    for k in range(t_ptr.shape[0] - 1):
        longest = max(longest, t_ptr[k + 1] - t_ptr[k])
    row = np.zeros(longest + 1, dtype=np.int64)
    for r in range(r0, r1):
        qa, qb = q_ptr[r], q_ptr[r + 1]
        sa, sb = q_set_ptr[r], q_set_ptr[r + 1]
        for k in range(n_t):
            ta, tb = t_ptr[k], t_ptr[k + 1]
            ua, ub = t_set_ptr[k], t_set_ptr[k + 1]
            nq, nt = qb - qa, tb - ta
            if nq == 0 and nt == 0:
                out[r - r0, k] = 1.0
                continue
            if nq == 0 or nt == 0:
                continue
            # Jaccard of the sorted unique sets (merge)
            i, j, inter = sa, ua, 0
            while i < sb and j < ub:
                if q_set[i] == t_set[j]:
                    inter += 1
                    i += 1
                    j += 1
                elif q_set[i] < t_set[j]:
                    i += 1
                else:
                    j += 1
            union = (sb - sa) + (ub - ua) - inter
            jac = inter / union
            # LCS of the sequences, one row of the table
            for c in range(nt + 1):
                row[c] = 0
            for i in range(nq):
                diag = 0
                sym = q_seq[qa + i]
                for c in range(1, nt + 1):
                    up = row[c]
                    if sym == t_seq[ta + c - 1]:
                        row[c] = diag + 1
                    elif row[c - 1] > up:
                        row[c] = row[c - 1]
                    diag = up
            lcs = row[nt] / max(nq, nt)
            out[r - r0, k] = 0.5 * (jac + lcs)
    return out


def _unique_sets(seqs: GroupSequences) -> tuple[IntArray, IntArray]:
    sets = [np.unique(seqs.sequence(r)) for r in range(len(seqs))]
    ptr = np.zeros(len(sets) + 1, dtype=np.int64)
    np.cumsum([s.size for s in sets], out=ptr[1:])
    flat = np.concatenate(sets) if sets else np.zeros(0, dtype=np.int64)
    return ptr, flat.astype(np.int64)


def group_similarity_matrix(queries: GroupSequences, templates: GroupSequences, *,
                            n_jobs: int = 1) -> FloatArray:
    """sim(q, t) = (Jaccard of activated sets + LCS / longer length) / 2 for every pair.

    Parameters
    ----------
    queries, templates : GroupSequences
        Sequences over the same network's groups.

    Returns
    -------
    ndarray of shape (len(queries), len(templates)), values in [0, 1]

    Examples
    --------
    >>> q = GroupSequences(ptr=np.array([0, 3]), group=np.array([0, 1, 2]),
    ...                    time_ms=np.array([0, 5, 9]), n_groups=4)
    >>> t = GroupSequences(ptr=np.array([0, 2, 2]), group=np.array([1, 2]),
    ...                    time_ms=np.array([3, 4]), n_groups=4)
    >>> group_similarity_matrix(q, t).round(4).tolist()   # J = 2/3, LCS = 2/3; empty
    [[0.6667, 0.0]]
    """
    if queries.n_groups != templates.n_groups:
        raise DataError(f"Group sequences over {queries.n_groups} and {templates.n_groups} "
                        "groups cannot be compared: they come from different networks.")
    n_jobs = resolve_n_jobs(n_jobs)
    q_set_ptr, q_set = _unique_sets(queries)
    t_set_ptr, t_set = _unique_sets(templates)
    args = (queries.ptr, queries.group, q_set_ptr, q_set, templates.ptr, templates.group,
            t_set_ptr, t_set)
    chunks = chunk_bounds(len(queries), n_jobs)
    if not chunks:
        return np.zeros((0, len(templates)))
    return np.vstack(thread_map(_similarities, [(*args, s, e) for s, e in chunks], n_jobs))
