"""NHNF by hand on small rasters: bins of consecutive neurons, division by T."""

import numpy as np
import pytest

from cttm.descriptors import bin_edges, concatenate_descriptors, nhnf, nhnf_from_counts
from cttm.exceptions import ConfigError, DataError


def test_nhnf_by_hand():
    # N = 10 neurons in B = 5 bins of 2; two responses of T = 20 and 40 ms
    spikes = np.array([
        [0, 1, 0], [0, 2, 1], [0, 3, 1],  # bin 0: 3 spikes
        [0, 5, 9],                         # bin 4: 1 spike
        [1, 0, 4], [1, 39, 5],             # bin 2: 2 spikes
    ])
    h = nhnf(spikes, np.array([20, 40]), n_neurons=10, n_bins=5)
    np.testing.assert_allclose(h, [[3 / 20, 0, 0, 0, 1 / 20], [0, 0, 2 / 40, 0, 0]])


def test_normalisation_by_duration_makes_rates_comparable():
    # the same firing rate over twice the time gives the same descriptor
    short = np.array([[0, t, 3] for t in range(0, 100, 10)])
    long = np.array([[0, t, 3] for t in range(0, 200, 10)])
    a = nhnf(short, np.array([100]), n_neurons=250, n_bins=50)
    b = nhnf(long, np.array([200]), n_neurons=250, n_bins=50)
    np.testing.assert_allclose(a, b)
    assert a[0, 0] == pytest.approx(0.1)


def test_paper_shapes_and_bins():
    edges = bin_edges(250, 50)
    assert edges[0] == 0 and edges[-1] == 250 and np.all(np.diff(edges) == 5)
    counts = np.ones((3, 250), dtype=int)
    h = nhnf_from_counts(counts, np.array([100, 200, 250]))
    assert h.shape == (3, 50)
    np.testing.assert_allclose(h[:, 0], [5 / 100, 5 / 200, 5 / 250])
    H = concatenate_descriptors([h] * 10)
    assert H.shape == (3, 500)


def test_empty_responses_and_errors():
    h = nhnf(np.zeros((0, 3), int), np.array([50, 60]), n_neurons=10, n_bins=5)
    assert h.shape == (2, 5) and not h.any()
    with pytest.raises(DataError, match="neuron indices"):
        nhnf(np.array([[0, 1, 10]]), np.array([5]), n_neurons=10, n_bins=5)
    with pytest.raises(DataError, match="positive duration"):
        nhnf_from_counts(np.ones((1, 10)), np.array([0]), n_bins=5)
    with pytest.raises(ConfigError, match="n_bins <= n_neurons"):
        bin_edges(4, 5)


def test_a_stack_of_networks_gives_each_networks_nhnf_to_the_bit():
    rng = np.random.default_rng(5)
    counts = rng.integers(0, 9, size=(4, 7, 250))
    durations = rng.integers(60, 250, size=(4, 7))
    stacked = nhnf_from_counts(counts, durations)
    assert stacked.shape == (4, 7, 50)
    for i in range(4):
        np.testing.assert_array_equal(stacked[i], nhnf_from_counts(counts[i], durations[i]))
    with pytest.raises(DataError, match=r"one duration per response.*\(4, 7, 250\) and \(4, 6\)"):
        nhnf_from_counts(counts, durations[:, :6])
