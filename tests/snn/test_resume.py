"""A response advanced in pieces (`advance_response`) equals the response run at once."""

from __future__ import annotations

import numpy as np
import pytest

from cttm.config import NetworkConfig, TrainingConfig
from cttm.exceptions import ConfigError, DataError
from cttm.snn.simulate import (
    advance_response,
    simulate_responses,
    start_response,
    train_network,
)
from cttm.snn.topology import build_network

TAIL_MS = 50


@pytest.fixture(scope="module")
def trained_net():
    rng = np.random.default_rng(21)
    net = build_network(NetworkConfig(), rng)
    pool = [np.clip(np.cumsum(rng.integers(-2, 3, 30)) + 20, 0, 39) for _ in range(8)]
    level_neurons = rng.permutation(200).reshape(40, 5)
    trained = train_network(net, pool, level_neurons, rng.integers(0, 8, 40),
                            training_config=TrainingConfig(n_presentations=40))
    return trained, level_neurons


def _counts(net, levels, level_neurons):
    raster = simulate_responses(net, [levels], level_neurons, tail_ms=TAIL_MS)
    return np.bincount(raster.spikes[:, 2], minlength=net.n_neurons), int(
        raster.durations_ms[0])


def test_a_growing_prefix_extended_sample_by_sample_equals_each_prefix_run_from_rest(
        helpers, trained_net):
    net, level_neurons = trained_net
    rng = np.random.default_rng(5)
    levels = helpers.random_levels(rng, 1, low=39, high=40)[0]
    trunk = start_response(net, level_neurons)
    active = 0
    for n in range(1, levels.size + 1):
        # the trunk takes sample n - 1 for good; each prefix runs its tail from a copy
        trunk = advance_response(trunk, levels[n - 1:n])
        tail = advance_response(trunk, levels[:0], silent_ms=TAIL_MS)
        expected, duration = _counts(net, levels[:n], level_neurons)
        assert tail.time_ms == duration == 5 * n + TAIL_MS
        np.testing.assert_array_equal(tail.counts, expected)
        active += int(expected.sum() > 0)
    assert active > 30  # the network responds: the comparison is not between zeros
    assert trunk.time_ms == 5 * levels.size and trunk.n_samples == levels.size


def test_pieces_of_any_size_and_a_branch_leave_their_source_unchanged(helpers, trained_net):
    net, level_neurons = trained_net
    levels = helpers.random_levels(np.random.default_rng(8), 1, low=30, high=31)[0]
    start = start_response(net, level_neurons)
    before = start.counts.copy(), start.neurons.v.copy(), start.neurons.pending_cnt.copy()
    first = advance_response(start, levels[:7])
    # a branch two samples early (as with centred filters) and one at the end
    early = advance_response(first, levels[7:28])
    branch = advance_response(early, levels[28:], silent_ms=TAIL_MS)
    again = advance_response(early, levels[28:], silent_ms=TAIL_MS)
    expected, _ = _counts(net, levels, level_neurons)
    np.testing.assert_array_equal(branch.counts, expected)
    np.testing.assert_array_equal(again.counts, expected)  # `early` was not advanced in place
    np.testing.assert_array_equal(start.counts, before[0])
    np.testing.assert_array_equal(start.neurons.v, before[1])
    np.testing.assert_array_equal(start.neurons.pending_cnt, before[2])


def test_a_state_reused_through_into_gives_the_same_responses(helpers, trained_net):
    net, level_neurons = trained_net
    levels = helpers.random_levels(np.random.default_rng(9), 1, low=25, high=26)[0]
    expected, _ = _counts(net, levels, level_neurons)
    trunk, branch = start_response(net, level_neurons), start_response(net, level_neurons)
    for _ in range(2):  # the second pass starts from states used by the first
        trunk = start_response(net, level_neurons, into=trunk)
        for n in range(1, levels.size + 1):
            trunk = advance_response(trunk, levels[n - 1:n], into=trunk)
            branch = advance_response(trunk, levels[:0], silent_ms=TAIL_MS,
                                      into=branch)
        np.testing.assert_array_equal(branch.counts, expected)
        assert branch.neurons is not trunk.neurons
    other = start_response(build_network(NetworkConfig(), np.random.default_rng(1)),
                           level_neurons)
    with pytest.raises(DataError, match="same network"):
        advance_response(trunk, levels[:1], into=other)
    with pytest.raises(DataError, match="same network"):
        start_response(net, level_neurons, into=other)


def test_bad_input_is_refused_with_a_named_cause(trained_net):
    net, level_neurons = trained_net
    start = start_response(net, level_neurons)
    with pytest.raises(DataError, match=r"outside \[0, 40\)"):
        advance_response(start, [40])
    with pytest.raises(DataError, match="silent_ms"):
        advance_response(start, [-1])
    with pytest.raises(DataError, match="int array"):
        advance_response(start, [1.5])
    with pytest.raises(ConfigError, match="silent_ms"):
        advance_response(start, [1], silent_ms=-1)
    with pytest.raises(DataError, match="ResponseState"):
        advance_response("state", [1])
    with pytest.raises(DataError, match="level_neurons"):
        start_response(net, level_neurons[:, :1] + 1000)
