"""Both simulators reproduce the outside oracle snn_v1.npz bit for bit."""

from __future__ import annotations

import numpy as np

from cttm.config import STDPConfig, TrainingConfig
from cttm.snn import run_stdp, simulate_responses, simulate_schedules, train_network
from cttm.snn.reference import reference_responses, reference_run


def test_fast_training_reproduces_oracle_spikes_and_weights(oracle, oracle_network):
    run = run_stdp(oracle_network, oracle["train_ext"], stdp_config=STDPConfig())
    np.testing.assert_array_equal(run.spikes, oracle["train_spikes"])
    np.testing.assert_array_equal(run.network.weights, oracle["train_w_final"])


def test_train_network_from_levels_reproduces_oracle_weights(oracle, oracle_network):
    # builds the 20 s schedule itself from the pattern pool, the order and the level map
    trained = train_network(
        oracle_network, oracle["train_pool_levels"], oracle["level_neurons"],
        oracle["train_order"], training_config=TrainingConfig(n_presentations=80),
    )
    np.testing.assert_array_equal(trained.weights, oracle["train_w_final"])
    # the input network is unchanged (records are immutable)
    np.testing.assert_array_equal(oracle_network.weights, oracle["w_initial"])


def test_fast_inference_reproduces_oracle_responses(oracle, oracle_network):
    trained = oracle_network.with_weights(oracle["train_w_final"])
    batch = simulate_responses(
        trained, oracle["infer_levels"], oracle["level_neurons"], duration_ms=250
    )
    np.testing.assert_array_equal(batch.spikes, oracle["infer_spikes"])
    assert batch.durations_ms.tolist() == [250] * 50
    by_schedule = simulate_schedules(trained, list(oracle["infer_ext"]))
    np.testing.assert_array_equal(by_schedule.spikes, oracle["infer_spikes"])


def test_reference_reproduces_oracle_training(oracle, oracle_network):
    run = reference_run(oracle_network, oracle["train_ext"], stdp=STDPConfig())
    np.testing.assert_array_equal(run.spikes, oracle["train_spikes"])
    np.testing.assert_array_equal(run.weights, oracle["train_w_final"])


def test_reference_reproduces_oracle_inference_subset(oracle, oracle_network):
    trained = oracle_network.with_weights(oracle["train_w_final"])
    spikes = reference_responses(trained, list(oracle["infer_ext"][:15]))
    expected = oracle["infer_spikes"][oracle["infer_spikes"][:, 0] < 15]
    np.testing.assert_array_equal(spikes, expected)


def test_oracle_is_a_discriminating_check(oracle, oracle_network):
    # one ulp less on the initial excitatory weights survives into the trained weights, so
    # the exact weight comparison above catches a single misplaced rounding
    w = oracle["w_initial"].copy()
    w[:200] = np.nextafter(w[:200], 0.0)
    run = run_stdp(oracle_network.with_weights(w), oracle["train_ext"])
    assert not np.array_equal(run.network.weights, oracle["train_w_final"])
