"""Level → neuron map and stimulus schedule (§IV-B, docs/methods.md §3)."""

import numpy as np
import pytest

from cttm.encoding import level_neuron_map, stimulus_schedule
from cttm.exceptions import ConfigError, DataError


def test_map_is_a_seeded_partition_of_the_excitatory_neurons():
    m = level_neuron_map(rng=np.random.default_rng(7))
    assert m.shape == (40, 5) and m.dtype == np.int64
    assert sorted(m.ravel().tolist()) == list(range(200))
    np.testing.assert_array_equal(m, level_neuron_map(rng=np.random.default_rng(7)))
    assert not np.array_equal(m, level_neuron_map(rng=8))


def test_map_with_fewer_levels_uses_distinct_excitatory_neurons():
    m = level_neuron_map(n_levels=10, neurons_per_level=3, n_excitatory=200, rng=0)
    assert m.shape == (10, 3) and len(np.unique(m)) == 30 and m.max() < 200
    with pytest.raises(ConfigError, match="41 levels × 5 neurons need 205 excitatory neurons"):
        level_neuron_map(n_levels=41, rng=0)


def test_schedule_exact_for_three_samples():
    groups = np.arange(200).reshape(40, 5)[::-1].copy()  # level q → neurons 195-5q .. 199-5q
    got = stimulus_schedule(np.array([0, 39, 2]), groups)
    assert got.dtype == np.int64
    assert got.tolist() == [
        [0, 195], [1, 196], [2, 197], [3, 198], [4, 199],   # sample 0, level 0
        [5, 0], [6, 1], [7, 2], [8, 3], [9, 4],             # sample 1, level 39
        [10, 185], [11, 186], [12, 187], [13, 188], [14, 189],  # sample 2, level 2
    ]


def test_schedule_with_a_longer_sample_period_and_empty_input():
    groups = np.array([[3, 1], [0, 2]])
    assert stimulus_schedule([1, 0], groups, sample_period_ms=10).tolist() == [
        [0, 0], [1, 2], [10, 3], [11, 1]]
    assert stimulus_schedule(np.array([], dtype=int), groups).shape == (0, 2)


def test_schedule_rejects_bad_levels():
    groups = level_neuron_map(rng=0)
    with pytest.raises(DataError, match=r"levels must lie in \[0, 39\] \(V = 40\)\. Got level 40"):
        stimulus_schedule([3, 40], groups)
    with pytest.raises(DataError, match="levels must be integers"):
        stimulus_schedule([0.5], groups)
    with pytest.raises(ConfigError, match="5 neurons per level cannot be stimulated 1 ms apart"):
        stimulus_schedule([0], groups, sample_period_ms=4)
