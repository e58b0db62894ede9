"""Polychronous-group search: planted groups found exactly, none below threshold, the cascade
shifts with its anchors and reproduces in the full simulator."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from cttm.config import NetworkConfig, PolychronyConfig
from cttm.exceptions import DataError
from cttm.snn.izhikevich import neuron_parameter_arrays
from cttm.snn.polychrony import (
    PolychronousGroups,
    anchor_schedule,
    anchor_set_count,
    cascade,
    find_groups,
    resting_state,
)
from cttm.snn.simulate import simulate_schedules
from cttm.snn.topology import Network, build_network

N = 16
SLOTS = 4
SINK = N - 1  # unused slots point here with weight 0
LEAD_MS = 1000  # the full simulator starts at reset; this long a silence brings it to rest
PLANTED = PolychronyConfig(min_path_length=3)


def _network(synapses, n=N):
    """A network from (pre, post, delay, weight) tuples; every neuron excitatory RS."""
    post = np.full((n, SLOTS), SINK)
    delay = np.ones((n, SLOTS), dtype=int)
    weight = np.zeros((n, SLOTS))
    used = np.zeros(n, dtype=int)
    for p, q, d, w in synapses:
        post[p, used[p]], delay[p, used[p]], weight[p, used[p]] = q, d, w
        used[p] += 1
    a, b, c, d = neuron_parameter_arrays(NetworkConfig(n_excitatory=n, n_inhibitory=0,
                                                       n_synapses=SLOTS))
    return Network(post=post, delay_ms=delay, weights=weight, a=a, b=b, c=c, d=d,
                   n_excitatory=n)


def _full_raster(net, anchors, steps, duration=150):
    """The full simulator (`simulate_schedules`, from reset) with the anchors forced by
    I = 1000 after LEAD_MS of silence; spikes (t, neuron) from the first anchor step on."""
    schedule = np.full(LEAD_MS + duration, -1)
    for neuron, step in zip(anchors, steps, strict=True):
        assert schedule[LEAD_MS + step] == -1  # one driven neuron per ms
        schedule[LEAD_MS + step] = neuron
    batch = simulate_schedules(net, [schedule], stimulus_current=1000.0)
    spikes = batch.spikes[:, 1:]
    spikes = spikes[spikes[:, 0] >= LEAD_MS].copy()
    spikes[:, 0] -= LEAD_MS
    return spikes


def _first_spike(raster, neuron):
    times = raster[raster[:, 1] == neuron, 0]
    assert times.size, f"neuron {neuron} never fired"
    return int(times[0])


def _planted_synapses(base, weight=10.0):
    """Anchors base..base+2 → mother base+3 (delays 5, 3, 1), then a chain base+4, base+5
    each fired by two or three coincident arrivals; delays found with the full simulator."""
    a0, a1, a2, m, n2, n3 = range(base, base + 6)
    syn = [(a0, m, 5, weight), (a1, m, 3, weight), (a2, m, 1, weight)]
    anchors, steps = [a0, a1, a2], anchor_schedule([5, 3, 1]).tolist()
    t_m = _first_spike(_full_raster(_network(syn), anchors, steps), m)
    # a0 fires at step 1: its spike arrives in step 1 + D − 1 = t_m, with m's (delay 1)
    syn += [(m, n2, 1, weight), (a0, n2, t_m, weight)]
    t_n2 = _first_spike(_full_raster(_network(syn), anchors, steps), n2)
    syn += [(n2, n3, 1, weight), (a1, n3, t_n2 - 2, weight), (a2, n3, t_n2 - 4, weight)]
    return syn, anchors, steps


@pytest.fixture(scope="module")
def planted():
    syn0, anchors0, steps0 = _planted_synapses(0)
    syn1, anchors1, _ = _planted_synapses(6)
    return _network(syn0 + syn1), [anchors0, anchors1], steps0


def test_planted_groups_are_found_exactly_and_nothing_else(planted):
    net, anchors, steps = planted
    groups = find_groups(net, PLANTED)
    assert len(groups) == 2
    assert groups.mother.tolist() == [3, 9]
    assert groups.anchors.tolist() == anchors
    assert groups.longest_path.tolist() == [3, 3]
    for g, base in enumerate((0, 6)):
        fir = groups.firings(g)
        assert sorted(set(fir[:, 1].tolist())) == list(range(base, base + 6))
        # the group's pattern is the full simulator's response to the same anchors
        full = _full_raster(net, anchors[g], steps)
        full[:, 0] -= full[:, 0].min()
        assert np.array_equal(fir, full)
        links = groups.group_links(g)
        assert {(p, q) for p, _, q, _ in links.tolist()} == {
            (base, base + 3), (base + 1, base + 3), (base + 2, base + 3), (base + 3, base + 4),
            (base, base + 4), (base + 4, base + 5), (base + 1, base + 5), (base + 2, base + 5)}


def test_stricter_criteria_reject_the_planted_groups(planted):
    net, _, _ = planted
    assert len(find_groups(net, PolychronyConfig(min_path_length=4))) == 0
    assert len(find_groups(net, PolychronyConfig(min_path_length=3, min_anchor_links=3))) == 0
    assert len(find_groups(net, PLANTED, n_jobs=2)) == 2  # threads change nothing


def test_weights_below_the_strong_threshold_give_no_group():
    syn, _, _ = _planted_synapses(0, weight=10.0)
    weak = _network([(p, q, d, 9.4) for p, q, d, _ in syn])  # 9.4 < 0.95 · 10
    assert anchor_set_count(weak, PLANTED) == 0
    assert len(find_groups(weak, PLANTED)) == 0


@settings(max_examples=15, deadline=None)
@given(shift=st.integers(min_value=1, max_value=40))
def test_shifting_the_anchors_shifts_the_cascade(planted, shift):
    net, anchors, steps = planted
    base_fir, base_links = cascade(net, anchors[0], steps, config=PLANTED, duration_ms=120)
    fir, links = cascade(net, anchors[0], np.asarray(steps) + shift, config=PLANTED,
                         duration_ms=120 + shift)
    shifted = base_fir.copy()
    shifted[:, 0] += shift
    assert np.array_equal(fir, shifted)
    moved = base_links.copy()
    moved[:, [1, 3]] += shift
    assert np.array_equal(links, moved)


def test_groups_of_a_trained_network_reproduce_in_the_full_simulator(trained_network):
    # without pruning the search simulates the very network the simulator runs
    cfg = PolychronyConfig(prune_weak_excitatory=False)
    groups = find_groups(trained_network, cfg, n_jobs=2)
    assert len(groups) > 10
    checked = 0
    for g in range(0, len(groups), max(1, len(groups) // 25)):
        fir = groups.firings(g)
        anchors = groups.anchors[g]
        anchor_rows = [np.flatnonzero(fir[:, 1] == a)[0] for a in anchors]
        steps = fir[anchor_rows, 0] - 1 + 2  # fired at t → forced in t − 1; keep ≥ 0
        if len(set(steps.tolist())) < len(steps):
            continue  # the full simulator drives one neuron per ms
        full = _full_raster(trained_network, anchors, steps, duration=cfg.max_group_ms)
        full = full[full[:, 0] < cfg.max_group_ms]
        full[:, 0] -= full[:, 0].min()
        assert np.array_equal(full[:fir.shape[0]], fir), g
        checked += 1
    assert checked >= 5


def test_resting_state_is_a_fixed_point_of_the_step():
    net = build_network(NetworkConfig(), np.random.default_rng(1))
    v, u = resting_state(net)
    dv = 0.04 * v * v + 5 * v + 140 - u
    assert np.allclose(dv, 0.0, atol=1e-9)
    assert np.allclose(u, net.b * v)


def test_stored_groups_round_trip_and_are_checked(planted):
    net, _, _ = planted
    groups = find_groups(net, PLANTED)
    back = PolychronousGroups.from_arrays(groups.to_arrays())
    for name, arr in groups.to_arrays().items():
        assert np.array_equal(arr, back.to_arrays()[name]), name
    bad = groups.to_arrays()
    bad["firing_neuron"] = bad["firing_neuron"].copy()
    bad["firing_neuron"][0] = 99
    with pytest.raises(DataError, match="neuron indices in \\[0, 16\\)"):
        PolychronousGroups.from_arrays(bad)
    del bad["links"]
    with pytest.raises(DataError, match="lack \\['links'\\]"):
        PolychronousGroups.from_arrays(bad)
    assert len(groups.take([1])) == 1 and groups.take([1]).mother.tolist() == [9]
