"""Cross-check against Brian2: the same network and input give the same spike trains.

Slow (Brian2 generates and compiles code) and skipped when Brian2 is not installed or
cannot be imported with this NumPy (Brian2 2.9 needs NumPy < 2 for ndarray.ptp).
"""

from __future__ import annotations

import numpy as np
import pytest

from cttm.snn import simulate_schedules

pytestmark = pytest.mark.slow


@pytest.fixture(scope="module")
def brian2_responses():
    try:
        import brian2  # noqa: F401
    except Exception as exc:  # a broken install (wrong NumPy) raises AttributeError
        pytest.skip(f"Brian2 is not usable here: {type(exc).__name__}: {exc}")
    from cttm.snn.brian2_bridge import brian2_responses

    return brian2_responses


def test_brian2_reproduces_the_oracle_responses(brian2_responses, oracle, oracle_network):
    trained = oracle_network.with_weights(oracle["train_w_final"])
    n_events = 20
    batch, _ = brian2_responses(trained, list(oracle["infer_ext"][:n_events]), [250] * n_events)
    expected = oracle["infer_spikes"][oracle["infer_spikes"][:, 0] < n_events]
    counts_ours = np.bincount(expected[:, 0], minlength=n_events)
    counts_b2 = np.bincount(batch.spikes[:, 0], minlength=n_events)
    assert np.array_equal(batch.spikes, expected), (
        f"Brian2 spike trains differ; spike counts per event: brian2 {counts_b2.tolist()}, "
        f"cttm {counts_ours.tolist()}"
    )


def test_brian2_agrees_with_the_fast_engine_on_a_seeded_network(brian2_responses, helpers):
    from cttm.config import NetworkConfig
    from cttm.snn import build_network

    rng = np.random.default_rng(77)
    net = build_network(NetworkConfig(inhibitory_targets="any"), rng)
    level_neurons = helpers.random_level_neurons(rng)
    events = helpers.random_levels(rng, 12)
    schedules = [helpers.encode_schedule(ev, level_neurons, 5 * len(ev)) for ev in events]
    durations = [5 * len(ev) + 50 for ev in events]
    ours = simulate_schedules(net, schedules, durations_ms=durations)
    theirs, _ = brian2_responses(net, schedules, durations)
    assert ours.spikes.shape[0] > 100
    np.testing.assert_array_equal(theirs.spikes, ours.spikes)
