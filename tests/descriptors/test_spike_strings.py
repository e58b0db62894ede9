"""Spike strings and the Jaccard-weighted LCS: hand-computed values, θ, identity, symmetry."""

import numpy as np
import pytest

from cttm.descriptors.spike_strings import (
    similarity_matrix,
    spike_strings,
    string_similarity,
    strings_from_sets,
    weighted_lcs,
)
from cttm.exceptions import ConfigError, DataError


def _reference_lcs(a, b, theta):
    """Textbook O(n·m) table, sets as Python sets: the oracle of the compiled kernel."""
    L = np.zeros((len(a) + 1, len(b) + 1))
    for i, x in enumerate(a, 1):
        for j, z in enumerate(b, 1):
            L[i, j] = max(L[i - 1, j], L[i, j - 1])
            jac = len(x & z) / len(x | z)
            if jac >= theta:
                L[i, j] = max(L[i, j], L[i - 1, j - 1] + jac)
    return L[-1, -1]


def _random_strings(rng, n_strings, n_neurons=250, max_len=60, max_set=4):
    out = []
    for _ in range(n_strings):
        length = int(rng.integers(0, max_len))
        # A small alphabet of neurons makes matches (and partial overlaps) common.
        pool = rng.choice(n_neurons, size=8, replace=False)
        out.append([set(rng.choice(pool, size=int(rng.integers(1, max_set + 1)),
                                   replace=False).tolist()) for _ in range(length)])
    return out


# -- hand-computed values ------------------------------------------------------------------
def test_hand_computed_weighted_lcs():
    # {1,2}~{1,2,5} (J = 2/3) then {4}~{4} (J = 1); {3} has no partner.
    assert weighted_lcs([{1, 2}, {3}, {4}], [{1, 2, 5}, {4}]) == pytest.approx(2 / 3 + 1)
    # Crossing matches: only one of the two can be in a common subsequence.
    assert weighted_lcs([{1}, {2}], [{2}, {1}]) == 1.0
    # A match scores its Jaccard, not 1.
    assert weighted_lcs([{1, 2, 3, 4}], [{1, 2, 3}]) == pytest.approx(0.75)
    # The heavier of two candidate partners wins.
    assert weighted_lcs([{1, 2, 3}], [{1, 2}, {1, 2, 3}]) == 1.0
    # Two light matches (0.6 + 0.6) beat one exact match that crosses them (1).
    a = [{1, 2, 3}, {7, 8, 9}, {4}]
    b = [{4}, {1, 2, 3, 5, 6}, {7, 8, 9, 10, 11}]
    assert weighted_lcs(a, b) == pytest.approx(1.2)


def test_similarity_divides_by_the_longer_string():
    assert string_similarity([{1}, {2}, {3}, {4}], [{2}, {4}]) == 0.5
    assert string_similarity([{2}, {4}], [{1}, {2}, {3}, {4}]) == 0.5
    assert string_similarity([{1, 2}, {3}], [{1}, {7}, {3}]) == pytest.approx(1.5 / 3)


def test_jaccard_threshold_is_inclusive_and_sharp():
    half = ([{1, 2}], [{1, 2, 3, 4}])  # J = 0.5 exactly
    assert weighted_lcs(*half, threshold=0.5) == 0.5
    assert weighted_lcs(*half, threshold=0.5 + 1e-9) == 0.0
    below = ([{1, 2, 3, 4, 5}], [{1, 2}])  # J = 0.4
    assert weighted_lcs(*below, threshold=0.5) == 0.0
    assert weighted_lcs(*below, threshold=0.4) == pytest.approx(0.4)
    assert weighted_lcs(*below, threshold=0.41) == 0.0
    # θ = 1: only identical characters match.
    assert weighted_lcs([{1, 2}, {3}], [{1, 2, 9}, {3}], threshold=1.0) == 1.0


def test_disjoint_sets_never_match_whatever_the_threshold():
    assert weighted_lcs([{1}, {2}], [{3}, {4}], threshold=1e-6) == 0.0


# -- identity, empty strings, symmetry -----------------------------------------------------
def test_identical_responses_have_similarity_one():
    rng = np.random.default_rng(0)
    strings = strings_from_sets(_random_strings(rng, 12), n_neurons=250)
    S = similarity_matrix(strings, strings)
    nonempty = strings.lengths > 0
    assert np.allclose(np.diag(S)[nonempty], 1.0)
    assert np.all(S <= 1.0 + 1e-12) and np.all(S >= 0.0)


def test_empty_strings():
    assert weighted_lcs([], [{1}]) == 0.0
    assert string_similarity([], [{1}, {2}]) == 0.0
    assert string_similarity([{1}], []) == 0.0
    # Two silent responses are identical responses.
    assert string_similarity([], []) == 1.0
    both = strings_from_sets([[], [{3}]], n_neurons=5)
    assert similarity_matrix(both, both).tolist() == [[1.0, 0.0], [0.0, 1.0]]


def test_similarity_is_symmetric_and_matches_the_reference_table():
    rng = np.random.default_rng(1)
    raw_a, raw_b = _random_strings(rng, 9), _random_strings(rng, 7)
    A, B = strings_from_sets(raw_a, 250), strings_from_sets(raw_b, 250)
    S = similarity_matrix(A, B, normalize=False)
    assert np.allclose(S, similarity_matrix(B, A, normalize=False).T)
    for p, a in enumerate(raw_a):
        for q, b in enumerate(raw_b):
            assert S[p, q] == pytest.approx(_reference_lcs(a, b, 0.5))
    normalised = similarity_matrix(A, B)
    longer = np.maximum(A.lengths[:, None], B.lengths[None, :])
    expected = np.where(longer > 0, S / np.maximum(longer, 1), 1.0)
    assert np.allclose(normalised, expected)


def test_threads_do_not_change_the_result():
    rng = np.random.default_rng(2)
    A = strings_from_sets(_random_strings(rng, 20), 250)
    assert np.array_equal(similarity_matrix(A, A, n_jobs=1), similarity_matrix(A, A, n_jobs=3))


# -- building strings from spikes ----------------------------------------------------------
def test_spike_strings_group_spikes_by_millisecond_in_time_order():
    # Unsorted input, a duplicated spike, neurons in different uint64 words, a silent response.
    spikes = np.array([[0, 9, 1], [0, 3, 200], [0, 3, 1], [0, 3, 1], [2, 0, 64], [2, 5, 63]])
    s = spike_strings(spikes, n_responses=3, n_neurons=250)
    assert s.string(0) == [(1, 200), (1,)]
    assert s.string(1) == []
    assert s.string(2) == [(64,), (63,)]
    assert s.sizes.tolist() == [2, 1, 1, 1]
    assert s.take([2, 0]).string(0) == [(64,), (63,)]


def test_multi_word_sets_use_every_word():
    # Neurons 5 and 69 share a bit position in different words: they must not match.
    assert weighted_lcs([{5}], [{69}], threshold=0.1) == 0.0
    assert weighted_lcs([{5, 69, 133, 197}], [{5, 69, 133, 197}]) == 1.0


def test_bad_inputs_are_clear_errors():
    with pytest.raises(ConfigError, match="jaccard_threshold"):
        weighted_lcs([{1}], [{1}], threshold=0.0)
    with pytest.raises(DataError, match=r"shape \(K, 3\)"):
        spike_strings(np.zeros((4, 2), dtype=int), 1, 10)
    with pytest.raises(DataError, match="neuron in"):
        spike_strings([[0, 1, 10]], 1, 10)
    with pytest.raises(DataError, match="Character 1 of string 0 is empty"):
        strings_from_sets([[{1}, set()]])
    with pytest.raises(DataError, match="neuron alphabet"):
        similarity_matrix(strings_from_sets([[{1}]], 10), strings_from_sets([[{1}]], 100))


@pytest.mark.parametrize("theta", [0.5, 0.2, 1.0, 0.7])
@pytest.mark.parametrize("seed", [3, 4])
def test_matrix_equals_the_pairwise_kernel_bit_for_bit(theta, seed):
    # The batched kernel (inverted index over all templates) and the one-pair kernel chain
    # the same matches in the same order: same bits, raw and normalised, empty strings and
    # neurons in every word included.
    rng = np.random.default_rng(seed)
    raw_q = _random_strings(rng, 11, max_len=90, max_set=6) + [[]]
    raw_t = _random_strings(rng, 13, max_len=90, max_set=6) + [[], [{0, 63, 64, 249}]]
    Q, T = strings_from_sets(raw_q, 250), strings_from_sets(raw_t, 250)
    for normalize in (True, False):
        S = similarity_matrix(Q, T, theta, normalize=normalize, n_jobs=2)
        pair = string_similarity if normalize else weighted_lcs
        expected = np.array([[pair(Q.take([p]), T.take([q]), theta) for q in range(len(T))]
                             for p in range(len(Q))])
        np.testing.assert_array_equal(S.view(np.uint64), expected.view(np.uint64))
