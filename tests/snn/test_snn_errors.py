"""Bad input to the simulators fails early with a cttm error that says what is wrong."""

from __future__ import annotations

import numpy as np
import pytest

from cttm.config import NetworkConfig, TrainingConfig
from cttm.exceptions import ConfigError, DataError
from cttm.snn import (
    build_network,
    run_stdp,
    simulate_prefix_responses,
    simulate_responses,
    simulate_schedules,
    train_network,
)


@pytest.fixture(scope="module")
def net():
    return build_network(NetworkConfig(), np.random.default_rng(0))


@pytest.fixture(scope="module")
def level_neurons():
    return np.random.default_rng(0).permutation(200).reshape(40, 5)


def test_level_out_of_range(net, level_neurons):
    with pytest.raises(DataError, match=r"levels\[1\] has level 40 at sample 2.*\[0, 40\)"):
        simulate_responses(net, [np.array([1, 2]), np.array([0, 1, 40])], level_neurons)
    with pytest.raises(DataError, match="level -2"):
        simulate_responses(net, [np.array([-2])], level_neurons)


def test_levels_of_wrong_shape_or_type(net, level_neurons):
    with pytest.raises(DataError, match=r"levels\[0\] must be a 1-D sequence"):
        simulate_responses(net, [np.zeros((3, 2), dtype=int)], level_neurons)
    with pytest.raises(DataError, match="integer levels"):
        simulate_responses(net, [np.array([0.5, 1.0])], level_neurons)
    with pytest.raises(DataError, match="sequence of 1-D level sequences"):
        simulate_responses(net, np.zeros(5, dtype=int), level_neurons)


def test_level_neurons_of_wrong_shape_or_range(net):
    with pytest.raises(DataError, match=r"level_neurons must have shape \(V, neurons_per_level\)"):
        simulate_responses(net, [np.array([0])], np.arange(5))
    with pytest.raises(DataError, match=r"neuron indices in \[0, 250\)"):
        simulate_responses(net, [np.array([0])], np.full((40, 5), 250))
    with pytest.raises(DataError, match="a sample lasts only 5 ms"):
        simulate_responses(net, [np.array([0])], np.zeros((40, 6), dtype=int))


def test_input_longer_than_a_fixed_duration(net, level_neurons):
    with pytest.raises(DataError, match=r"39 samples \(195 ms\).*duration_ms=100"):
        simulate_responses(net, [np.zeros(39, dtype=int)], level_neurons, duration_ms=100)


def test_bad_schedules(net):
    with pytest.raises(DataError, match=r"stimulus_neuron_per_ms\[0\] must hold neuron indices"):
        simulate_schedules(net, [np.array([0, 300])])
    with pytest.raises(DataError, match="must be a 1-D int array"):
        run_stdp(net, np.zeros(10))


def test_not_a_network(level_neurons):
    with pytest.raises(DataError, match="must be a cttm.snn.Network"):
        simulate_responses("net", [np.array([0])], level_neurons)


def test_training_order_problems(net, level_neurons):
    pool = [np.array([0, 1, 2])]
    with pytest.raises(ConfigError, match="order has 3 presentations but .*n_presentations is 2"):
        train_network(net, pool, level_neurons, np.zeros(3, dtype=int),
                      training_config=TrainingConfig(n_presentations=2))
    with pytest.raises(DataError, match=r"order must index presentation_levels \(0..0\)"):
        train_network(net, pool, level_neurons, np.array([0, 1]),
                      training_config=TrainingConfig(n_presentations=2))
    with pytest.raises(ConfigError, match="explicit 'order' or an 'rng'"):
        train_network(net, pool, level_neurons, training_config=TrainingConfig(n_presentations=2))
    with pytest.raises(DataError, match="longer than a presentation"):
        train_network(net, [np.zeros(60, dtype=int)], level_neurons, np.zeros(2, dtype=int),
                      training_config=TrainingConfig(n_presentations=2))


def test_bad_n_jobs(net, level_neurons):
    with pytest.raises(ConfigError, match="'n_jobs' parameter must be an int >= 1"):
        simulate_responses(net, [np.array([0])], level_neurons, n_jobs=0)


def test_prefix_input_shapes(net, level_neurons):
    with pytest.raises(DataError, match=r"shared_samples\[0\] must have one count per prefix"):
        simulate_prefix_responses(net, [[np.array([0, 1])]], level_neurons,
                                  shared_samples=[[1, 2]])
    with pytest.raises(DataError, match=r"prefix_levels\[0\] holds no prefixes"):
        simulate_prefix_responses(net, [[]], level_neurons)


def test_prefix_level_errors_name_event_and_prefix(net, level_neurons):
    with pytest.raises(DataError, match=r"prefix_levels\[1\]\[2\] has level 45 at sample 0"):
        simulate_prefix_responses(
            net, [[np.array([0])], [np.array([1]), np.array([2]), np.array([45])]], level_neurons
        )
