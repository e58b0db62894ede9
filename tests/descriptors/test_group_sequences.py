"""Activated polychronous groups of a response and their Jaccard + LCS similarity."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from cttm.descriptors.group_sequences import (
    GroupSequences,
    activated_groups,
    group_similarity_matrix,
)
from cttm.exceptions import DataError
from cttm.snn.polychrony import PolychronousGroups
from cttm.snn.raster import RasterBatch

N = 30


def _groups(patterns):
    """PolychronousGroups from lists of (t, neuron) firings (t relative, ascending)."""
    ptr = np.concatenate([[0], np.cumsum([len(p) for p in patterns])])
    flat = np.array([f for p in patterns for f in p], dtype=np.int64).reshape(-1, 2)
    g = len(patterns)
    return PolychronousGroups(
        mother=np.zeros(g, dtype=int), anchors=np.zeros((g, 3), dtype=int),
        longest_path=np.full(g, 3), firing_ptr=ptr, firing_time_ms=flat[:, 0],
        firing_neuron=flat[:, 1], link_ptr=np.zeros(g + 1, dtype=int),
        links=np.zeros((0, 4), dtype=int), n_neurons=N)


def _batch(responses, duration=200):
    rows = [(r, t, n) for r, spikes in enumerate(responses) for t, n in spikes]
    spikes = np.array(rows, dtype=np.int64).reshape(-1, 3)
    return RasterBatch(spikes=spikes, durations_ms=np.full(len(responses), duration),
                       n_neurons=N)


PATTERN = [(0, 1), (0, 2), (3, 5), (7, 9), (12, 4), (15, 11)]  # 6 firings
OTHER = [(0, 20), (4, 21), (9, 22), (10, 23)]


def test_a_group_is_found_where_its_pattern_recurs_within_the_jitter():
    groups = _groups([PATTERN, OTHER])
    exact = [(30 + t, n) for t, n in PATTERN]
    jittered = [(80 + t + (1 if k % 2 else -1), n) for k, (t, n) in enumerate(PATTERN)]
    partial = [(150 + t, n) for t, n in PATTERN[:2]]  # 2 of 6 < half
    noise = [(5, 27), (60, 28)]
    seq = activated_groups(_batch([exact + jittered + partial + noise]), groups,
                           jitter_ms=1, min_activation=0.5)
    assert seq.activations(0).tolist() == [[30, 0], [80, 0]]
    # without jitter only the exact copy (and half of the jittered one's even firings) count
    strict = activated_groups(_batch([exact + jittered]), groups, jitter_ms=0,
                              min_activation=1.0)
    assert strict.activations(0).tolist() == [[30, 0]]


def test_the_activation_threshold_is_a_fraction_of_the_group_rounded_up():
    groups = _groups([PATTERN])
    three = [(40 + t, n) for t, n in PATTERN[:3]]  # exactly half of 6
    two = [(40 + t, n) for t, n in PATTERN[:2]]
    assert len(activated_groups(_batch([three]), groups, min_activation=0.5).sequence(0)) == 1
    assert len(activated_groups(_batch([two]), groups, min_activation=0.5).sequence(0)) == 0
    assert len(activated_groups(_batch([three]), groups, min_activation=0.51).sequence(0)) == 0


def test_activations_are_ordered_by_time_then_group_and_per_response():
    groups = _groups([PATTERN, OTHER])
    first = [(50 + t, n) for t, n in PATTERN] + [(10 + t, n) for t, n in OTHER]
    second = [(20 + t, n) for t, n in PATTERN] + [(20 + t, n) for t, n in OTHER]
    seq = activated_groups(_batch([first, [], second]), groups, n_jobs=2)
    assert seq.activations(0).tolist() == [[10, 1], [50, 0]]
    assert seq.activations(1).tolist() == []
    assert seq.activations(2).tolist() == [[20, 0], [20, 1]]
    again = activated_groups(_batch([first, [], second]), groups, n_jobs=1)
    assert np.array_equal(again.group, seq.group) and np.array_equal(again.ptr, seq.ptr)


def test_groups_from_another_network_size_are_refused():
    groups = _groups([PATTERN])
    batch = RasterBatch(spikes=np.zeros((0, 3), dtype=int), durations_ms=np.array([10]),
                        n_neurons=N + 1)
    with pytest.raises(DataError, match="30 neurons; the responses have 31"):
        activated_groups(batch, groups)


def _lcs(a, b):
    table = np.zeros((len(a) + 1, len(b) + 1), dtype=int)
    for i, x in enumerate(a):
        for j, y in enumerate(b):
            table[i + 1, j + 1] = table[i, j] + 1 if x == y else max(table[i, j + 1],
                                                                      table[i + 1, j])
    return table[-1, -1]


def _reference(a, b):
    if not a and not b:
        return 1.0
    if not a or not b:
        return 0.0
    sa, sb = set(a), set(b)
    return 0.5 * (len(sa & sb) / len(sa | sb) + _lcs(a, b) / max(len(a), len(b)))


def _sequences(lists, n_groups=8):
    ptr = np.concatenate([[0], np.cumsum([len(x) for x in lists])]).astype(int)
    flat = np.array([g for x in lists for g in x], dtype=int)
    return GroupSequences(ptr=ptr, group=flat, time_ms=np.arange(flat.size), n_groups=n_groups)


seq_lists = st.lists(st.lists(st.integers(0, 7), max_size=12), min_size=1, max_size=6)


@settings(max_examples=60, deadline=None)
@given(queries=seq_lists, templates=seq_lists)
def test_similarity_equals_jaccard_plus_lcs_computed_directly(queries, templates):
    S = group_similarity_matrix(_sequences(queries), _sequences(templates))
    expected = np.array([[_reference(q, t) for t in templates] for q in queries])
    assert np.allclose(S, expected, rtol=0, atol=1e-12)


def test_similarity_edge_cases_and_symmetry():
    s = _sequences([[], [1, 2, 3], [3, 2, 1]])
    S = group_similarity_matrix(s, s)
    assert S[0, 0] == 1.0 and S[0, 1] == 0.0
    assert S[1, 1] == 1.0
    assert np.isclose(S[1, 2], 0.5 * (1.0 + 1 / 3))  # same set, LCS 1 of 3
    assert np.allclose(S, S.T)
    with pytest.raises(DataError, match="different networks"):
        group_similarity_matrix(s, _sequences([[1]], n_groups=9))


def test_sequences_round_trip_and_take():
    s = _sequences([[4, 1], [], [2]])
    back = GroupSequences.from_arrays(s.to_arrays())
    assert [back.sequence(r).tolist() for r in range(3)] == [[4, 1], [], [2]]
    assert [s.take([2, 0]).sequence(r).tolist() for r in range(2)] == [[2], [4, 1]]
    bad = s.to_arrays()
    bad["group"] = np.array([4, 9, 2])
    with pytest.raises(DataError, match="outside \\[0, 8\\)"):
        GroupSequences.from_arrays(bad)


def _reference_activations(spikes, duration, pattern, jitter, fraction):
    """Every offset o in [−jitter, duration) scored directly, runs chained as documented."""
    fired = {(t, n) for t, n in spikes}
    need = max(1, int(np.ceil(fraction * len(pattern) - 1e-9)))
    matches = []
    for o in range(-jitter, duration):
        count = error = 0
        for t, n in pattern:
            dists = [d for d in range(jitter + 1)
                     if any((c, n) in fired and 0 <= c < duration
                            for c in (o + t - d, o + t + d))]
            if dists:
                count += 1
                error += dists[0]
        if count >= need:
            matches.append((o, count * (jitter * len(pattern) + 1) - error))
    out, run = [], []
    for o, score in matches:
        if run and o > run[-1][0] + 2 * jitter:
            out.append(max(run, key=lambda r: (r[1], -r[0]))[0])
            run = []
        run.append((o, score))
    if run:
        out.append(max(run, key=lambda r: (r[1], -r[0]))[0])
    return out


@settings(max_examples=25, deadline=None)
@given(data=st.data(), jitter=st.integers(0, 2),
       fraction=st.sampled_from([0.3, 0.5, 0.75, 1.0]))
def test_activations_equal_scoring_every_offset_directly(data, jitter, fraction):
    size = data.draw(st.integers(1, 6))
    times = sorted(data.draw(st.lists(st.integers(0, 20), min_size=size, max_size=size)))
    neurons = data.draw(st.lists(st.integers(0, 5), min_size=size, max_size=size))
    pattern = [(t - times[0], n) for t, n in zip(times, neurons, strict=True)]
    spikes = sorted(set(data.draw(st.lists(st.tuples(st.integers(0, 59), st.integers(0, 5)),
                                           max_size=40))))
    groups = _groups([pattern])
    seq = activated_groups(_batch([spikes], duration=60), groups, jitter_ms=jitter,
                           min_activation=fraction)
    assert seq.activations(0)[:, 0].tolist() == _reference_activations(
        spikes, 60, pattern, jitter, fraction)


def _prefix_batch(events, duration):
    """Responses of events' prefixes, adjacent per event: [(event, spikes), ...]."""
    rows = [(r, t, n) for r, (_, spikes) in enumerate(events) for t, n in spikes]
    spikes = np.array(rows, dtype=np.int64).reshape(-1, 3)
    return RasterBatch(spikes=spikes, durations_ms=np.full(len(events), duration),
                       n_neurons=N, event_index=np.array([e for e, _ in events]),
                       prefix_index=np.zeros(len(events), dtype=int))


@settings(max_examples=30, deadline=None)
@given(data=st.data(), jitter=st.integers(0, 2), fraction=st.sampled_from([0.5, 0.75, 1.0]))
def test_prefixes_of_one_event_screened_together_lose_no_activation(data, jitter, fraction):
    # τ-prefix responses share their trunk and differ in their tails; the screen over an
    # event's union of spikes must give each response exactly what it gets on its own.
    patterns = []
    for _ in range(data.draw(st.integers(1, 3))):
        size = data.draw(st.integers(2, 6))
        times = sorted(data.draw(st.lists(st.integers(0, 15), min_size=size, max_size=size)))
        neurons = data.draw(st.lists(st.integers(0, 6), min_size=size, max_size=size))
        patterns.append([(t - times[0], n) for t, n in zip(times, neurons, strict=True)])
    spike = st.tuples(st.integers(0, 69), st.integers(0, 6))
    responses = []
    for event in range(2):
        trunk = data.draw(st.lists(spike, max_size=30))
        for p in patterns:  # plant copies so that activations occur
            at = data.draw(st.integers(0, 50))
            trunk += [(at + t, n) for t, n in p if at + t < 70]
        for _ in range(data.draw(st.integers(1, 4))):
            cut = data.draw(st.integers(0, 70))
            tail = [(t, n) for t, n in data.draw(st.lists(spike, max_size=10)) if t >= cut]
            responses.append((event, sorted({s for s in trunk if s[0] < cut} | set(tail))))
    groups = _groups(patterns)
    together = activated_groups(_prefix_batch(responses, 70), groups, jitter_ms=jitter,
                                min_activation=fraction)
    for r, (_, spikes) in enumerate(responses):
        alone = activated_groups(_batch([spikes], duration=70), groups, jitter_ms=jitter,
                                 min_activation=fraction)
        assert together.activations(r).tolist() == alone.activations(0).tolist()
        expected = sorted((o, g) for g, p in enumerate(patterns)
                          for o in _reference_activations(spikes, 70, p, jitter, fraction))
        assert together.activations(r).tolist() == [list(x) for x in expected]
