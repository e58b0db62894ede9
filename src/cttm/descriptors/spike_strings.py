"""Spike strings and their weighted-LCS similarity (SNN-strings, docs/methods.md §8).

Following Rekabdar et al. (2017), a response of a network is read as a string of
"characters", one per millisecond in which at least one neuron fired; a character is the
*set* of neurons firing in that millisecond. Two strings are compared by a weighted
longest common subsequence (LCS): characters a_i and b_j may be matched when their
Jaccard index J(a_i, b_j) = |a_i ∩ b_j| / |a_i ∪ b_j| is at least θ (default 0.5), and a
match scores J(a_i, b_j) instead of 1. The similarity is that score divided by the
length of the longer string, so it lies in [0, 1] and is 1 for identical strings.

Sets are stored as bitsets, one row of ``ceil(N / 64)`` uint64 words per character
(250 neurons → 4 words), so a Jaccard index costs a few AND + popcount instructions.
The dynamic programme is numba-compiled and releases the GIL, so batches are split
over threads without copying.

This module knows nothing of networks, events or labels: it takes spike lists as plain
integer arrays (docs/architecture.md, descriptors layer).
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from typing import Any

import numba
import numpy as np
from numba import types
from numba.extending import intrinsic

from cttm._parallel import chunk_bounds, resolve_n_jobs, thread_map
from cttm._types import FloatArray, IntArray
from cttm._validation import check_fraction, check_positive_int
from cttm.exceptions import DataError

__all__ = [
    "DEFAULT_JACCARD_THRESHOLD",
    "SpikeStrings",
    "spike_strings",
    "strings_from_sets",
    "weighted_lcs",
    "string_similarity",
    "similarity_matrix",
]

#: θ of docs/methods.md §8 (Rekabdar 2017): two firing sets match when Jaccard ≥ 0.5.
DEFAULT_JACCARD_THRESHOLD = 0.5

_WORD_BITS = 64


# -- kernels -------------------------------------------------------------------------------
@intrinsic
def _popcount(typingctx, x):  # pragma: no cover - compiled
    """LLVM's ctpop on a uint64: numba has no popcount intrinsic, the CPU has one."""
    if x != types.uint64:
        return None

    def codegen(context, builder, signature, args):
        return builder.ctpop(args[0])

    return types.uint64(types.uint64), codegen


@intrinsic
def _trailing_zeros(typingctx, x):  # pragma: no cover - compiled
    """LLVM's cttz on a uint64: the index of its lowest set bit (x ≠ 0)."""
    if x != types.uint64:
        return None

    def codegen(context, builder, signature, args):
        return builder.cttz(args[0], context.get_constant(types.boolean, True))

    return types.uint64(types.uint64), codegen


@intrinsic
def _leading_zeros(typingctx, x):  # pragma: no cover - compiled
    """LLVM's ctlz on a uint64: 63 − the index of its highest set bit (x ≠ 0)."""
    if x != types.uint64:
        return None

    def codegen(context, builder, signature, args):
        return builder.ctlz(args[0], context.get_constant(types.boolean, True))

    return types.uint64(types.uint64), codegen


@numba.njit(cache=True, nogil=True)
def _signatures(words):
    """One word per character: the OR of its words, a superset sketch of the set.

    Disjoint sketches prove an empty intersection with one AND, which rejects most
    character pairs of sparse responses before any popcount.
    """
    out = np.zeros(words.shape[0], dtype=np.uint64)
    for c in range(words.shape[0]):
        acc = np.uint64(0)
        for k in range(words.shape[1]):
            acc |= words[c, k]
        out[c] = acc
    return out


@numba.njit(cache=True, nogil=True)
def _lcs_score_sig(a_words, a_sizes, a_sig, a0, n, b_words, b_sizes, b_sig, b0, m, threshold):
    """Weighted LCS score of strings a = rows a0 … a0+n−1 and b = rows b0 … b0+m−1.

    Whole packed arrays and row ranges are passed rather than slices, so numba sees
    C-contiguous arrays and compiles the scan without stride arithmetic.

    The score is the heaviest chain of matches (i_1 < i_2 < …, j_1 < j_2 < …), the same
    value as the table L[i, j] = max(L[i−1, j], L[i, j−1], L[i−1, j−1] + J(a_i, b_j) if
    J ≥ θ). Matches of spike strings are rare (most character pairs share no neuron), so
    instead of filling L cell by cell (a serial chain of max operations) each row is
    scanned for its matches, which are then chained through a Fenwick tree holding the
    best chain ending in columns ≤ j: O(n·m) independent ANDs plus O(P log m) for P matches.
    """
    w = a_words.shape[1]
    if n == 0 or m == 0:
        return 0.0
    tree = np.zeros(m + 1)  # 1-based Fenwick tree of prefix maxima over columns
    cols = np.empty(m, dtype=np.int64)
    gains = np.empty(m)
    total = 0.0
    for i in range(n):
        sa = a_sizes[a0 + i]
        ga = a_sig[a0 + i]
        count = 0
        for j in range(m):
            if (ga & b_sig[b0 + j]) != 0:
                sb = b_sizes[b0 + j]
                # J ≤ min/max of the set sizes: skip the popcounts when even that is below θ.
                small = sa if sa < sb else sb
                large = sb if sa < sb else sa
                if small >= threshold * large:
                    inter = 0
                    for k in range(w):
                        inter += _popcount(a_words[a0 + i, k] & b_words[b0 + j, k])
                    if inter > 0:
                        jac = inter / (sa + sb - inter)
                        if jac >= threshold:
                            cols[count] = j
                            gains[count] = jac
                            count += 1
        # Right to left, so a match never chains onto another match of the same row.
        for c in range(count - 1, -1, -1):
            j = cols[c]
            before = 0.0
            k = j  # columns < j are Fenwick indices 1 … j
            while k > 0:
                if tree[k] > before:
                    before = tree[k]
                k -= k & (-k)
            value = before + gains[c]
            if value > total:
                total = value
            k = j + 1
            while k <= m:
                if value > tree[k]:
                    tree[k] = value
                k += k & (-k)
    return total


@numba.njit(cache=True, nogil=True)
def _lcs_score(a_words, a_sizes, b_words, b_sizes, threshold):
    """Weighted LCS score of two bitset strings (sketches computed here)."""
    return _lcs_score_sig(a_words, a_sizes, _signatures(a_words), 0, a_words.shape[0],
                          b_words, b_sizes, _signatures(b_words), 0, b_words.shape[0],
                          threshold)


@numba.njit(cache=True, nogil=True)
def _similarity(a_words, a_sizes, b_words, b_sizes, threshold, normalize):
    n, m = a_words.shape[0], b_words.shape[0]
    if n == 0 and m == 0:
        # Two silent responses are identical responses: similarity 1 (see module doc).
        return 1.0 if normalize else 0.0
    score = _lcs_score(a_words, a_sizes, b_words, b_sizes, threshold)
    if normalize:
        return score / (n if n > m else m)
    return score


@numba.njit(cache=True, nogil=True)
def _neuron_columns(t_words):
    """Inverted index of a batch of characters: bit c of row k is set when character c
    holds neuron k. Shape (64·W, ceil(C / 64)) uint64."""
    n_chars, n_words = t_words.shape
    index = np.zeros((64 * n_words, (n_chars + 63) // 64), dtype=np.uint64)
    one = np.uint64(1)
    for c in range(n_chars):
        bit = one << np.uint64(c % 64)
        for k in range(n_words):
            word = t_words[c, k]
            while word != 0:
                index[64 * k + _trailing_zeros(word), c // 64] |= bit
                word &= word - one
    return index


@numba.njit(cache=True, nogil=True)
def _similarity_block(q_words, q_sizes, q_off, t_words, t_sizes, t_off, t_owner, t_index,
                      threshold, normalize, q_start, q_stop, out):
    """out[q, t] for queries q in [q_start, q_stop) and every template t.

    The same chains as `_lcs_score_sig` (the same matches, chained in the same order, so
    the same scores to the bit), for all templates at once: row i of a query finds its
    candidate template characters, those sharing a neuron with it, as the OR of the
    inverted index `t_index` over its neurons, keeps those whose size allows J ≥ θ
    (J ≤ min/max of the set sizes, the pair kernel's skip), and visits them from the last column of
    all templates back to the first, so within each template right to left. Each
    template keeps its own Fenwick tree of prefix maxima (template t's node k at
    ``tree[t_off[t] + t + k]``).
    """
    n_t = t_off.shape[0] - 1
    n_words = q_words.shape[1]
    n_blocks = t_index.shape[1]
    # sizes[s]: the template characters whose size passes the size test below against a
    # query character of size s (the same test, so the same candidates survive).
    top = 1
    for i in range(q_off[q_start], q_off[q_stop]):
        top = max(top, q_sizes[i])
    sizes = np.zeros((top + 1, n_blocks), dtype=np.uint64)
    for s in range(1, top + 1):
        for col in range(t_sizes.shape[0]):
            sb = t_sizes[col]
            small = s if s < sb else sb
            large = sb if s < sb else s
            if small >= threshold * large:
                sizes[s, col // 64] |= np.uint64(1) << np.uint64(col % 64)
    tree = np.zeros(t_off[n_t] + n_t + 1)
    total = np.zeros(n_t)
    cand = np.zeros(n_blocks, dtype=np.uint64)
    one = np.uint64(1)
    for q in range(q_start, q_stop):
        a0, a1 = q_off[q], q_off[q + 1]
        n = a1 - a0
        tree[:] = 0.0
        total[:] = 0.0
        for i in range(a0, a1):
            sa = q_sizes[i]
            cand[:] = 0
            for k in range(n_words):
                word = q_words[i, k]
                while word != 0:
                    row = 64 * k + _trailing_zeros(word)
                    for b in range(n_blocks):
                        cand[b] |= t_index[row, b]
                    word &= word - one
            for b in range(n_blocks - 1, -1, -1):
                word = cand[b] & sizes[sa, b]
                while word != 0:
                    bit = np.uint64(63) - _leading_zeros(word)
                    word ^= one << bit
                    col = 64 * b + np.int64(bit)
                    sb = t_sizes[col]
                    inter = 0
                    for k in range(n_words):
                        inter += _popcount(q_words[i, k] & t_words[col, k])
                    if inter == 0:
                        continue
                    jac = inter / (sa + sb - inter)
                    if jac < threshold:
                        continue
                    t = t_owner[col]
                    j = col - t_off[t]
                    m = t_off[t + 1] - t_off[t]
                    base = t_off[t] + t
                    before = 0.0
                    k = j  # columns < j are Fenwick indices 1 … j
                    while k > 0:
                        if tree[base + k] > before:
                            before = tree[base + k]
                        k -= k & (-k)
                    value = before + jac
                    if value > total[t]:
                        total[t] = value
                    k = j + 1
                    while k <= m:
                        if value > tree[base + k]:
                            tree[base + k] = value
                        k += k & (-k)
        for t in range(n_t):
            m = t_off[t + 1] - t_off[t]
            if n == 0 and m == 0:
                out[q, t] = 1.0 if normalize else 0.0
            elif normalize:
                out[q, t] = total[t] / (n if n > m else m)
            else:
                out[q, t] = total[t]


@numba.njit(cache=True)
def _pack_spikes(response, t_ms, neuron, n_responses, n_words):
    """Bitset characters of responses from spikes sorted by (response, t_ms).

    Returns (words (C, W) uint64, sizes (C,) int64, offsets (R + 1,) int64).
    """
    k = response.shape[0]
    # Count characters: distinct (response, t_ms) pairs.
    n_chars = 0
    for s in range(k):
        if s == 0 or response[s] != response[s - 1] or t_ms[s] != t_ms[s - 1]:
            n_chars += 1
    words = np.zeros((n_chars, n_words), dtype=np.uint64)
    sizes = np.zeros(n_chars, dtype=np.int64)
    counts = np.zeros(n_responses, dtype=np.int64)
    c = -1
    for s in range(k):
        if s == 0 or response[s] != response[s - 1] or t_ms[s] != t_ms[s - 1]:
            c += 1
            counts[response[s]] += 1
        word = neuron[s] // 64
        bit = np.uint64(1) << np.uint64(neuron[s] % 64)
        if (words[c, word] & bit) == 0:
            words[c, word] |= bit
            sizes[c] += 1
    offsets = np.zeros(n_responses + 1, dtype=np.int64)
    for r in range(n_responses):
        offsets[r + 1] = offsets[r] + counts[r]
    return words, sizes, offsets


# -- the string record ---------------------------------------------------------------------
@dataclass(frozen=True, eq=False)
class SpikeStrings:
    """R spike strings packed as bitsets.

    Parameters
    ----------
    words : ndarray of shape (C, W), uint64
        Character c as a bitset over N neurons, W = ceil(N / 64); C = Σ_r n_r.
    sizes : ndarray of shape (C,), int64
        |character c|, the number of neurons in it (≥ 1).
    offsets : ndarray of shape (R + 1,), int64
        String r is characters offsets[r] … offsets[r + 1] − 1, in time order.
    n_neurons : int
        N, the size of the neuron alphabet.
    """

    words: np.ndarray
    sizes: IntArray
    offsets: IntArray
    n_neurons: int

    def __post_init__(self) -> None:
        n_words = max(1, math.ceil(self.n_neurons / _WORD_BITS))
        words = np.ascontiguousarray(self.words, dtype=np.uint64).reshape(-1, n_words)
        sizes = np.ascontiguousarray(self.sizes, dtype=np.int64).ravel()
        offsets = np.ascontiguousarray(self.offsets, dtype=np.int64).ravel()
        if (sizes.shape[0] != words.shape[0] or offsets.size == 0 or offsets[0] != 0
                or offsets[-1] != words.shape[0] or np.any(np.diff(offsets) < 0)):
            raise DataError(
                f"SpikeStrings needs sizes (C,) and offsets (R + 1,) from 0 to C for "
                f"words (C, {n_words}). Got words {words.shape}, sizes {sizes.shape}, "
                f"offsets {offsets.shape}."
            )
        for name, arr in (("words", words), ("sizes", sizes), ("offsets", offsets)):
            arr.setflags(write=False)
            object.__setattr__(self, name, arr)

    def __len__(self) -> int:
        return int(self.offsets.shape[0] - 1)

    @property
    def lengths(self) -> IntArray:
        """n_r, the number of characters (ms with firing) of each string, shape (R,)."""
        return np.diff(self.offsets)

    def string(self, r: int) -> list[tuple[int, ...]]:
        """String r as a list of characters, each a sorted tuple of neuron indices."""
        if not 0 <= r < len(self):
            raise IndexError(f"string {r} out of range for {len(self)} strings.")
        out = []
        for c in range(self.offsets[r], self.offsets[r + 1]):
            bits = np.unpackbits(self.words[c].view(np.uint8), bitorder="little")
            out.append(tuple(int(i) for i in np.flatnonzero(bits[: self.n_neurons])))
        return out

    def take(self, indices: Sequence[int] | IntArray) -> SpikeStrings:
        """The strings at `indices`, in that order (a new record)."""
        idx = np.asarray(indices, dtype=np.int64).ravel()
        if idx.size and (idx.min() < 0 or idx.max() >= len(self)):
            raise IndexError(f"indices must lie in [0, {len(self)}).")
        lengths = self.lengths[idx]
        offsets = np.zeros(idx.size + 1, dtype=np.int64)
        offsets[1:] = np.cumsum(lengths)
        rows = (np.concatenate([np.arange(self.offsets[i], self.offsets[i + 1]) for i in idx])
                if idx.size else np.zeros(0, dtype=np.int64))
        return SpikeStrings(self.words[rows], self.sizes[rows], offsets, self.n_neurons)

    # -- stored state (model files) ------------------------------------------------------
    def to_arrays(self) -> dict[str, np.ndarray]:
        """The strings as named arrays (``words`` as uint64 bitsets), for model files."""
        return {"words": self.words, "sizes": self.sizes, "offsets": self.offsets,
                "n_neurons": np.array([self.n_neurons], dtype=np.int64)}

    @classmethod
    def from_arrays(cls, arrays: Any) -> SpikeStrings:
        """The strings stored by `to_arrays`, checked (DataError): every character's size
        equals its number of set bits, and no bit lies beyond N."""
        from cttm._validation import stored_array

        owner = "spike strings"
        n = stored_array(arrays, "n_neurons", kind="i", shape=(1,), owner=owner)[0]
        if not 1 <= n <= 1_000_000:
            raise DataError(f"The stored spike strings need 1 <= N <= 1000000. Got {int(n)}.")
        n_words = _n_words(int(n))
        words = stored_array(arrays, "words", kind="i", shape=(None, n_words), owner=owner)
        words = np.asarray(arrays["words"]).astype(np.uint64)
        sizes = stored_array(arrays, "sizes", kind="i", shape=(words.shape[0],), owner=owner)
        bits = np.unpackbits(words.view(np.uint8), bitorder="little").reshape(
            words.shape[0], -1)
        if np.any(bits[:, int(n):]) or not np.array_equal(bits.sum(axis=1), sizes) or \
                np.any(sizes < 1):
            raise DataError("The stored spike strings' character sizes do not match their "
                            "bitsets.")
        offsets = stored_array(arrays, "offsets", kind="i", shape=(None,), owner=owner)
        return cls(words, sizes, offsets, int(n))


def _n_words(n_neurons: int) -> int:
    return max(1, math.ceil(n_neurons / _WORD_BITS))


def spike_strings(spikes: Any, n_responses: int, n_neurons: int) -> SpikeStrings:
    """The spike string of each of R responses of one network.

    Parameters
    ----------
    spikes : array-like of int, shape (K, 3)
        (response, t_ms, neuron) of every spike, as `cttm.snn.raster.RasterBatch.spikes`.
    n_responses : int
        R; responses without any spike get the empty string.
    n_neurons : int
        N.

    Returns
    -------
    SpikeStrings
        String r holds one character per ms of response r with at least one spike.

    Examples
    --------
    >>> s = spike_strings([[0, 3, 1], [0, 3, 4], [0, 9, 1], [1, 2, 0]], 3, 5)
    >>> s.string(0), s.string(1), s.string(2)
    ([(1, 4), (1,)], [(0,)], [])
    """
    n_resp = check_positive_int(n_responses, "n_responses", minimum=0)
    n = check_positive_int(n_neurons, "n_neurons")
    arr = np.asarray(spikes)
    if arr.size == 0:
        arr = np.zeros((0, 3), dtype=np.int64)
    if arr.ndim != 2 or arr.shape[1] != 3 or arr.dtype.kind not in "iu":
        raise DataError(f"spikes must be an int array of shape (K, 3) (response, t_ms, neuron). "
                        f"Got shape {arr.shape}, dtype {arr.dtype}.")
    arr = arr.astype(np.int64)
    if arr.size and (arr[:, 0].min() < 0 or arr[:, 0].max() >= n_resp
                     or arr[:, 2].min() < 0 or arr[:, 2].max() >= n or arr[:, 1].min() < 0):
        raise DataError(f"spikes must have response in [0, {n_resp}), t_ms ≥ 0 and neuron in "
                        f"[0, {n}).")
    order = np.lexsort((arr[:, 1], arr[:, 0]))
    arr = arr[order]
    words, sizes, offsets = _pack_spikes(np.ascontiguousarray(arr[:, 0]),
                                         np.ascontiguousarray(arr[:, 1]),
                                         np.ascontiguousarray(arr[:, 2]), n_resp, _n_words(n))
    return SpikeStrings(words, sizes, offsets, n)


def strings_from_sets(strings: Sequence[Sequence[Iterable[int]]],
                      n_neurons: int | None = None) -> SpikeStrings:
    """Pack hand-made strings, each a sequence of non-empty sets of neuron indices.

    Parameters
    ----------
    strings : sequence of sequences of iterables of int
        ``strings[r][c]`` is character c of string r.
    n_neurons : int, optional
        N; default one more than the largest index.

    Examples
    --------
    >>> strings_from_sets([[{0, 1}, {2}], []]).lengths.tolist()
    [2, 0]
    """
    rows: list[list[int]] = []
    offsets = [0]
    for r, string in enumerate(strings):
        for c, char in enumerate(string):
            members = sorted({int(v) for v in char})
            if not members:
                raise DataError(f"Character {c} of string {r} is empty; a character is the "
                                "non-empty set of neurons firing in one ms.")
            if members[0] < 0:
                raise DataError(f"Character {c} of string {r} has a negative neuron index.")
            rows.append(members)
        offsets.append(len(rows))
    top = max((m[-1] for m in rows), default=-1) + 1
    n = top if n_neurons is None else check_positive_int(n_neurons, "n_neurons")
    if top > n:
        raise DataError(f"A character holds neuron {top - 1} but n_neurons is {n}.")
    n = max(n, 1)
    words = np.zeros((len(rows), _n_words(n)), dtype=np.uint64)
    for c, members in enumerate(rows):
        for v in members:
            words[c, v // _WORD_BITS] |= np.uint64(1) << np.uint64(v % _WORD_BITS)
    sizes = np.array([len(m) for m in rows], dtype=np.int64)
    return SpikeStrings(words, sizes, np.array(offsets, dtype=np.int64), n)


def _check_threshold(threshold: Any) -> float:
    return check_fraction(threshold, "jaccard_threshold")


def _as_strings(a: Any, b: Any) -> tuple[SpikeStrings, SpikeStrings]:
    if isinstance(a, SpikeStrings) and isinstance(b, SpikeStrings):
        return a, b
    both = strings_from_sets([list(a), list(b)])
    return both.take([0]), both.take([1])


def weighted_lcs(a: Any, b: Any, threshold: float = DEFAULT_JACCARD_THRESHOLD) -> float:
    """Weighted LCS score of two strings: Σ of J over the best chain of matched characters.

    Parameters
    ----------
    a, b : sequence of iterables of int, or SpikeStrings holding one string each
        The two strings (characters are sets of neuron indices).
    threshold : float in (0, 1]
        θ: characters match when their Jaccard index is at least θ.

    Returns
    -------
    float
        max over common subsequences (i_1 < … < i_p, j_1 < … < j_p) with J(a_i, b_j) ≥ θ
        of Σ J(a_i, b_j); 0 when either string is empty.

    Examples
    --------
    >>> weighted_lcs([{1, 2}, {3}, {4}], [{1, 2, 5}, {4}])
    1.6666666666666665
    """
    theta = _check_threshold(threshold)
    sa, sb = _as_strings(a, b)
    return float(_lcs_score(sa.words, sa.sizes, sb.words, sb.sizes, theta))


def string_similarity(a: Any, b: Any, threshold: float = DEFAULT_JACCARD_THRESHOLD) -> float:
    """Normalised similarity: weighted LCS / length of the longer string (docs/methods.md §8).

    In [0, 1]; 1 for identical strings, and (by convention) for two empty strings, which
    are two identical silent responses; 0 when exactly one string is empty. Symmetric.

    Examples
    --------
    >>> string_similarity([{1, 2}, {3}], [{1, 2}, {3}])
    1.0
    >>> string_similarity([{1, 2}, {3}], [{1}, {7}, {3}])
    0.5
    """
    theta = _check_threshold(threshold)
    sa, sb = _as_strings(a, b)
    return float(_similarity(sa.words, sa.sizes, sb.words, sb.sizes, theta, True))


def similarity_matrix(queries: SpikeStrings, templates: SpikeStrings,
                      threshold: float = DEFAULT_JACCARD_THRESHOLD, *, normalize: bool = True,
                      n_jobs: int = 1) -> FloatArray:
    """Similarity of every query string with every template string.

    Parameters
    ----------
    queries : SpikeStrings of Q strings
    templates : SpikeStrings of T strings
        Over the same neuron alphabet.
    threshold : float in (0, 1]
        θ of the Jaccard match.
    normalize : bool
        Divide by the longer length (`string_similarity`, default) or return the raw
        weighted LCS score (`weighted_lcs`).
    n_jobs : int
        Threads (−1: all cores); the kernel releases the GIL, results do not depend on it.

    Returns
    -------
    ndarray of shape (Q, T), float64
    """
    theta = _check_threshold(threshold)
    if queries.words.shape[1] != templates.words.shape[1]:
        raise DataError(f"queries have {queries.n_neurons} neurons but templates "
                        f"{templates.n_neurons}; strings must share the neuron alphabet.")
    n_q, n_t = len(queries), len(templates)
    out = np.zeros((n_q, n_t))
    if n_q == 0 or n_t == 0:
        return out
    workers = resolve_n_jobs(n_jobs)
    owner = np.repeat(np.arange(n_t, dtype=np.int64), templates.lengths)
    args = (queries.words, queries.sizes, queries.offsets, templates.words, templates.sizes,
            templates.offsets, owner, _neuron_columns(templates.words), theta,
            bool(normalize))
    workers = min(workers, n_q)
    # Each block writes its own rows of `out`; 4 blocks per thread balance uneven rows.
    blocks = chunk_bounds(n_q, 4 * workers if workers > 1 else 1)
    thread_map(lambda lo, hi: _similarity_block(*args, lo, hi, out), blocks, workers)
    return out
