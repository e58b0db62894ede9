"""The fast engine agrees with the reference loop, and prefix reuse with separate runs."""

from __future__ import annotations

import numpy as np
import pytest

from cttm.config import NetworkConfig, STDPConfig, TrainingConfig
from cttm.exceptions import DataError
from cttm.snn import (
    build_network,
    run_stdp,
    simulate_prefix_counts,
    simulate_prefix_responses,
    simulate_responses,
    train_network,
    train_networks,
)
from cttm.snn.reference import reference_responses, reference_run

PRESENT_MS = 250


def _training_workload(helpers, seed, n_presentations=80):
    rng = np.random.default_rng(seed)
    pool = helpers.random_levels(rng, 12)
    level_neurons = helpers.random_level_neurons(rng)
    order = rng.integers(0, len(pool), size=n_presentations)
    schedule = np.concatenate(
        [helpers.encode_schedule(pool[k], level_neurons, PRESENT_MS) for k in order]
    )
    return pool, level_neurons, order, schedule


@pytest.mark.parametrize(
    ("seed", "inhibitory_targets"), [(11, "excitatory"), (12, "any")]
)
def test_fast_training_matches_reference_for_20_s(helpers, seed, inhibitory_targets):
    cfg = NetworkConfig(inhibitory_targets=inhibitory_targets)
    net = build_network(cfg, np.random.default_rng(seed))
    pool, level_neurons, order, schedule = _training_workload(helpers, seed)
    ref = reference_run(net, schedule, stdp=STDPConfig())
    fast = run_stdp(net, schedule, stdp_config=STDPConfig())
    trained = train_network(
        net, pool, level_neurons, order, training_config=TrainingConfig(n_presentations=80)
    )
    assert ref.spikes.shape[0] > 1000  # the network is active, the test is not vacuous
    np.testing.assert_array_equal(fast.spikes, ref.spikes)
    np.testing.assert_allclose(fast.network.weights, ref.weights, rtol=0, atol=1e-12)
    np.testing.assert_allclose(trained.weights, ref.weights, rtol=0, atol=1e-12)
    assert not np.array_equal(ref.weights, net.weights)  # STDP did change weights


def test_fast_training_with_background_noise_matches_reference(helpers):
    net = build_network(NetworkConfig(), np.random.default_rng(5))
    _, _, _, schedule = _training_workload(helpers, 5, n_presentations=12)
    noise = np.random.default_rng(6).integers(0, net.n_neurons, size=schedule.shape[0])
    ref = reference_run(net, schedule, stdp=STDPConfig(), noise_neuron_per_ms=noise)
    fast = run_stdp(net, schedule, noise_neuron_per_ms=noise)
    np.testing.assert_array_equal(fast.spikes, ref.spikes)
    np.testing.assert_allclose(fast.network.weights, ref.weights, rtol=0, atol=1e-12)


@pytest.fixture(scope="module")
def trained_net():
    """A network trained for 10 s on random patterns, so that responses are varied."""
    rng = np.random.default_rng(21)
    net = build_network(NetworkConfig(), rng)
    pool = [np.clip(np.cumsum(rng.integers(-2, 3, 30)) + 20, 0, 39) for _ in range(8)]
    level_neurons = rng.permutation(200).reshape(40, 5)
    trained = train_network(
        net, pool, level_neurons, rng.integers(0, 8, 40),
        training_config=TrainingConfig(n_presentations=40),
    )
    return trained, level_neurons


def test_fast_inference_matches_reference_on_120_events(helpers, trained_net):
    net, level_neurons = trained_net
    events = helpers.random_levels(np.random.default_rng(3), 120, low=1, high=40)
    batch = simulate_responses(net, events, level_neurons)
    schedules = [
        helpers.encode_schedule(ev, level_neurons, 5 * len(ev) + 50) for ev in events
    ]
    expected = reference_responses(net, schedules)
    assert expected.shape[0] > 500
    np.testing.assert_array_equal(batch.spikes, expected)
    np.testing.assert_array_equal(batch.durations_ms, [5 * len(ev) + 50 for ev in events])


def test_results_do_not_depend_on_n_jobs(helpers, trained_net):
    net, level_neurons = trained_net
    events = helpers.random_levels(np.random.default_rng(4), 40)
    one = simulate_responses(net, events, level_neurons, duration_ms=250, n_jobs=1)
    two = simulate_responses(net, events, level_neurons, duration_ms=250, n_jobs=2)
    np.testing.assert_array_equal(one.spikes, two.spikes)


def test_train_networks_in_parallel_equals_one_by_one(helpers):
    nets, pools, maps, orders = [], [], [], []
    for seed in (31, 32, 33):
        nets.append(build_network(NetworkConfig(), np.random.default_rng(seed)))
        pool, lv, order, _ = _training_workload(helpers, seed, n_presentations=8)
        pools.append(pool)
        maps.append(lv)
        orders.append(order)
    cfg = TrainingConfig(n_presentations=8)
    parallel = train_networks(nets, pools, maps, orders, training_config=cfg, n_jobs=2)
    for i, net in enumerate(nets):
        alone = train_network(net, pools[i], maps[i], orders[i], training_config=cfg)
        np.testing.assert_array_equal(parallel[i].weights, alone.weights)


def test_training_is_deterministic_given_a_seed(helpers):
    net = build_network(NetworkConfig(), np.random.default_rng(8))
    pool, lv, _, _ = _training_workload(helpers, 8)
    cfg = TrainingConfig(n_presentations=8, background_noise=True)
    first = train_network(net, pool, lv, rng=np.random.default_rng(99), training_config=cfg)
    again = train_network(net, pool, lv, rng=np.random.default_rng(99), training_config=cfg)
    other = train_network(net, pool, lv, rng=np.random.default_rng(100), training_config=cfg)
    np.testing.assert_array_equal(first.weights, again.weights)
    assert not np.array_equal(first.weights, other.weights)


def _prefixes(events, taus, rng, centred):
    """τ-prefixes; with centred filters the last 2 samples of a cut prefix differ."""
    out, shared = [], []
    for ev in events:
        ps, js = [], []
        for tau in taus:
            n = max(1, int(np.ceil(tau * len(ev))))
            p = ev[:n].copy()
            cut = n < len(ev)
            if centred and cut:
                p[-2:] = (p[-2:] + 1 + rng.integers(0, 38, size=p[-2:].shape)) % 40
            ps.append(p)
            js.append(max(n - 2, 0) if (centred and cut) else n)
        out.append(ps)
        shared.append(js)
    return out, shared


@pytest.mark.parametrize("centred", [True, False])
@pytest.mark.parametrize("duration_ms", [None, 250])
def test_prefix_reuse_equals_separate_simulation(helpers, trained_net, centred, duration_ms):
    net, level_neurons = trained_net
    rng = np.random.default_rng(7)
    events = helpers.random_levels(rng, 30, low=1, high=40)
    taus = np.arange(1, 11) / 10
    prefixes, shared = _prefixes(events, taus, rng, centred)
    flat = [p for ps in prefixes for p in ps]
    separate = simulate_responses(net, flat, level_neurons, duration_ms=duration_ms)
    for kwargs in ({}, {"shared_samples": shared}, {"n_jobs": 2}):
        reused = simulate_prefix_responses(
            net, prefixes, level_neurons, duration_ms=duration_ms, **kwargs
        )
        np.testing.assert_array_equal(reused.spikes, separate.spikes)
        np.testing.assert_array_equal(reused.durations_ms, separate.durations_ms)
    assert reused.event_index.tolist() == [e for e in range(30) for _ in taus]
    assert reused.prefix_index.tolist() == list(range(10)) * 30


def test_prefix_reuse_in_any_order_and_against_reference(helpers, trained_net):
    net, level_neurons = trained_net
    rng = np.random.default_rng(17)
    events = helpers.random_levels(rng, 4, low=20, high=40)
    prefixes, _ = _prefixes(events, [0.9, 0.2, 1.0, 0.5, 0.5], rng, centred=True)
    reused = simulate_prefix_responses(net, prefixes, level_neurons)
    flat = [p for ps in prefixes for p in ps]
    schedules = [helpers.encode_schedule(p, level_neurons, 5 * len(p) + 50) for p in flat]
    np.testing.assert_array_equal(reused.spikes, reference_responses(net, schedules))


@pytest.mark.parametrize("duration_ms", [None, 250])
def test_one_prefix_per_event_plans_and_simulates_as_the_general_rule(helpers, trained_net,
                                                                       duration_ms):
    """The single-response plan (a live window) is the general plan, to the array."""
    from cttm.snn.simulate import (
        _general_prefix_plan,
        _level_batch,
        _prefix_plan,
        response_durations_ms,
    )

    net, level_neurons = trained_net
    rng = np.random.default_rng(23)
    events = helpers.random_levels(rng, 9, low=1, high=30)
    events[4] = np.full(6, -1, dtype=np.int64)  # an all-padding input: an empty response
    batch = _level_batch(events, level_neurons.shape[0], "levels")
    event_ptr = np.arange(len(events) + 1, dtype=np.int64)
    durations = response_durations_ms(batch.lengths, duration_ms=duration_ms)
    fast = _prefix_plan(batch, event_ptr, None, durations, 5)
    general = _general_prefix_plan(batch, event_ptr, None, durations.copy(), 5)
    for a, b in zip(fast, general, strict=True):
        np.testing.assert_array_equal(a, b)
        assert a.dtype == b.dtype
    reused = simulate_prefix_responses(net, [[e] for e in events], level_neurons,
                                       duration_ms=duration_ms)
    separate = simulate_responses(net, events, level_neurons, duration_ms=duration_ms)
    np.testing.assert_array_equal(reused.spikes, separate.spikes)
    assert separate.spikes.shape[0] > 50


def test_prefix_reuse_rejects_an_overclaimed_branch_point(trained_net):
    net, level_neurons = trained_net
    full = np.arange(20) % 40
    cut = full[:10].copy()
    cut[-2:] = [39, 39]  # centred filters: the last 2 samples differ from the full event
    with pytest.raises(DataError, match=r"shares only 8 leading samples.*centred filters"):
        simulate_prefix_responses(net, [[cut, full]], level_neurons, shared_samples=[[10, 20]])


@pytest.mark.parametrize("duration_ms", [None, 250])
def test_bank_prefix_counts_equal_each_networks_prefix_responses(helpers, duration_ms):
    """simulate_prefix_counts (one call, column i to network i) = per-network responses."""
    rng = np.random.default_rng(41)
    nets = [build_network(NetworkConfig(), np.random.default_rng(s)) for s in (42, 43, 44)]
    maps = [helpers.random_level_neurons(rng) for _ in nets]
    events = [np.stack([ev, ev[::-1], (ev + 7) % 40], axis=1)
              for ev in helpers.random_levels(rng, 12, low=8, high=30)]
    events[3][-3:, 1] = -1  # trailing padding in one column only: a shorter input there
    prefixes, _ = _prefixes(events, [0.3, 1.0, 0.6, 0.6], rng, centred=True)
    counts = simulate_prefix_counts(nets, prefixes, maps, duration_ms=duration_ms)
    assert counts.event_index.tolist() == [e for e in range(12) for _ in range(4)]
    assert counts.prefix_index.tolist() == [0, 1, 2, 3] * 12
    for i, (net, lv) in enumerate(zip(nets, maps, strict=True)):
        column = [[p[:, i] for p in ps] for ps in prefixes]
        alone = simulate_prefix_responses(net, column, lv, duration_ms=duration_ms)
        np.testing.assert_array_equal(counts.counts[i], alone.counts())
        np.testing.assert_array_equal(counts.durations_ms[i], alone.durations_ms)
        assert alone.spikes.shape[0] > 100
    if duration_ms is None:  # the padded column's input is 3 samples shorter
        assert counts.durations_ms[1][3 * 4 + 1] == counts.durations_ms[0][3 * 4 + 1] - 15


def test_bank_prefix_counts_with_level_maps_of_other_shapes(helpers):
    """Networks whose level maps differ in V and neurons per level: still each network's
    own responses (the bank's schedules are made for all networks at once)."""
    rng = np.random.default_rng(7)
    nets = [build_network(NetworkConfig(), np.random.default_rng(s)) for s in (3, 4, 5)]
    maps = [helpers.random_level_neurons(rng, n_levels=40, per_level=5),
            helpers.random_level_neurons(rng, n_levels=30, per_level=3),
            helpers.random_level_neurons(rng, n_levels=12, per_level=4)]
    events = [np.stack([ev, ev % 30, ev % 12], axis=1)
              for ev in helpers.random_levels(rng, 5, low=6, high=20)]
    events[2][-2:, 2] = -1
    prefixes = [[ev, ev[: len(ev) // 2]] for ev in events]
    counts = simulate_prefix_counts(nets, prefixes, maps)
    for i, (net, lv) in enumerate(zip(nets, maps, strict=True)):
        alone = simulate_prefix_responses(net, [[p[:, i] for p in ps] for ps in prefixes], lv)
        np.testing.assert_array_equal(counts.counts[i], alone.counts())
        np.testing.assert_array_equal(counts.durations_ms[i], alone.durations_ms)
        assert alone.spikes.shape[0] > 50


def test_bank_prefix_counts_reject_bad_inputs(helpers, trained_net):
    net, lv = trained_net
    good = np.zeros((5, 2), dtype=np.int64)
    with pytest.raises(DataError, match=r"prefix_levels\[0\]\[1\].*shape \(n, 2\)"):
        simulate_prefix_counts([net, net], [[good, good[:, :1]]], [lv, lv])
    bad = good.copy()
    bad[3, 1] = 40
    with pytest.raises(DataError, match=r"prefix_levels\[1\]\[0\] column 1 has level 40"):
        simulate_prefix_counts([net, net], [[good], [bad]], [lv, lv])
    with pytest.raises(DataError, match="level_neurons has 1 entries"):
        simulate_prefix_counts([net, net], [[good]], [lv])


def test_training_leaves_the_input_network_and_its_responses_unchanged(helpers):
    """The engine layout is reused across calls; STDP must train a copy of its weights."""
    net = build_network(NetworkConfig(), np.random.default_rng(51))
    pool, lv, order, _ = _training_workload(helpers, 51, n_presentations=8)
    events = helpers.random_levels(np.random.default_rng(52), 10)
    before = simulate_responses(net, events, lv).spikes
    weights = net.weights.copy()
    trained = train_network(net, pool, lv, order, training_config=TrainingConfig(n_presentations=8))
    assert not np.array_equal(trained.weights, weights)
    np.testing.assert_array_equal(net.weights, weights)
    np.testing.assert_array_equal(simulate_responses(net, events, lv).spikes, before)
    assert not np.array_equal(simulate_responses(trained, events, lv).spikes, before)


def test_simulating_a_network_does_not_keep_it_alive(helpers):
    import gc
    import weakref

    net = build_network(NetworkConfig(), np.random.default_rng(61))
    simulate_responses(net, helpers.random_levels(np.random.default_rng(62), 2),
                       helpers.random_level_neurons(np.random.default_rng(63)))
    ref = weakref.ref(net)
    del net
    gc.collect()
    assert ref() is None
