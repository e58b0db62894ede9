"""build_network draws the wiring of §IV-A; Network records validate and stay immutable."""

from __future__ import annotations

import numpy as np
import pytest

from cttm.config import LOW_THRESHOLD_SPIKING, REGULAR_SPIKING, NetworkConfig
from cttm.exceptions import ConfigError, DataError
from cttm.snn import Network, build_network


@pytest.fixture(scope="module")
def net():
    return build_network(NetworkConfig(), np.random.default_rng(42))


def test_shapes_and_counts(net):
    assert net.post.shape == net.delay_ms.shape == net.weights.shape == (250, 25)
    assert net.n_neurons == 250 and net.n_synapses == 25 and net.n_excitatory == 200


def test_targets_are_distinct_and_never_the_neuron_itself(net):
    for i in range(net.n_neurons):
        assert len(set(net.post[i].tolist())) == 25
        assert i not in net.post[i]


def test_inhibitory_neurons_target_only_excitatory_ones_by_default(net):
    assert net.post[200:].max() < 200
    assert net.post[:200].max() >= 200  # excitatory neurons do reach inhibitory ones


def test_inhibitory_targets_any_reaches_inhibitory_neurons():
    net = build_network(NetworkConfig(inhibitory_targets="any"), np.random.default_rng(1))
    assert net.post[200:].max() >= 200
    assert all(i not in net.post[i] for i in range(250))


def test_delays_are_uniform_over_1_to_20_ms(net):
    counts = np.bincount(net.delay_ms.ravel(), minlength=21)
    assert counts[0] == 0 and net.delay_ms.max() == 20
    # 6250 draws, 312.5 expected per value: all present, none far off
    assert counts[1:].min() > 230 and counts[1:].max() < 400


def test_initial_weights_and_neuron_parameters(net):
    assert np.all(net.weights[:200] == 6.0) and np.all(net.weights[200:] == -5.0)
    for name in "abcd":
        values = getattr(net, name)
        assert np.all(values[:200] == getattr(REGULAR_SPIKING, name))
        assert np.all(values[200:] == getattr(LOW_THRESHOLD_SPIKING, name))
    assert net.w_max == 10.0 and net.v_init_mv == -65.0


def test_same_seed_same_network_other_seed_other_network(net):
    assert build_network(NetworkConfig(), np.random.default_rng(42)) == net
    assert build_network(NetworkConfig(), np.random.default_rng(43)) != net


def test_network_arrays_are_read_only(net):
    with pytest.raises(ValueError, match="read-only"):
        net.weights[0, 0] = 1.0
    changed = net.with_weights(np.zeros((250, 25)))
    assert np.all(changed.weights == 0) and np.all(net.weights[:200] == 6.0)


def test_build_network_rejects_a_non_generator():
    with pytest.raises(ConfigError, match="numpy.random.Generator"):
        build_network(NetworkConfig(), 42)


@pytest.mark.parametrize(
    ("change", "message"),
    [
        ({"delay_ms": np.zeros((3, 2))}, "'delay_ms' must be >= 1 ms"),
        ({"weights": np.zeros((3, 3))}, r"'weights' must have the shape of 'post' \(3, 2\)"),
        ({"post": np.full((3, 2), 5)}, r"neuron indices in \[0, 3\)"),
        ({"a": np.zeros(2)}, r"'a' must have shape \(3,\)"),
        ({"n_excitatory": 4}, r"'n_excitatory' must be an int in \[0, 3\]"),
        ({"weights": np.full((3, 2), np.nan)}, "must be finite"),
    ],
)
def test_network_validation_messages(change, message):
    fields = {
        "post": np.array([[1, 2], [0, 2], [0, 1]]),
        "delay_ms": np.ones((3, 2)),
        "weights": np.ones((3, 2)),
        "a": np.full(3, 0.02), "b": np.full(3, 0.2), "c": np.full(3, -65.0), "d": np.full(3, 8.0),
        "n_excitatory": 3,
    }
    fields.update(change)
    with pytest.raises(DataError, match=message):
        Network(**fields)
