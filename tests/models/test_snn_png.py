"""SNN-PNG: groups found in CTTM's own networks, template matching of activated groups,
determinism, stored groups, and the spike-string variant kept apart."""

import numpy as np
import pytest
from sklearn.base import clone

from cttm._prefix import truncate_events
from cttm.config import CTTMConfig, FeatureConfig, PolychronyConfig, TrainingConfig
from cttm.descriptors.group_sequences import activated_groups, group_similarity_matrix
from cttm.exceptions import ConfigError
from cttm.models.cttm import CTTMClassifier
from cttm.models.persist import load_model, save_model
from cttm.models.snn_png import SNNPNGClassifier
from cttm.snn.polychrony import find_groups

FAST = CTTMConfig(features=FeatureConfig(n_selected=3),
                  training=TrainingConfig(n_presentations=150))
TAUS = (0.3, 1.0)


@pytest.fixture(scope="module")
def split(two_trial_split):
    return two_trial_split


@pytest.fixture(scope="module")
def fitted(split):
    X, y, _, _ = split
    return SNNPNGClassifier(FAST, taus=TAUS, n_templates=6, random_state=0, n_jobs=2).fit(X, y)


def test_groups_come_from_the_same_networks_as_cttm(fitted, split):
    X, y, _, _ = split
    cttm = CTTMClassifier(FAST, taus=TAUS, random_state=0).fit(X, y)
    for net_png, net_cttm in zip(fitted.bank_.networks, cttm.bank_.networks, strict=True):
        assert np.array_equal(net_png.weights, net_cttm.weights)
    assert all(n > 0 for n in fitted.n_groups_)
    again = find_groups(fitted.bank_.networks[0], PolychronyConfig())
    assert np.array_equal(again.firing_neuron, fitted.groups_[0].firing_neuron)


def test_similarities_are_the_summed_group_similarities_of_the_responses(fitted, split):
    _, _, X_test, _ = split
    events = X_test[:3]
    S = fitted.similarities(events, tau=1.0)
    expected = np.zeros_like(S)
    levels = fitted.quantizer_.transform(fitted.feature_extractor_.transform(events))
    cfg = PolychronyConfig()
    for i in range(fitted.bank_.n_features):
        batch = fitted.bank_.responses([[lv] for lv in levels], i)
        seq = activated_groups(batch, fitted.groups_[i], jitter_ms=cfg.jitter_ms,
                               min_activation=cfg.min_activation)
        expected += group_similarity_matrix(seq, fitted.template_descriptors_[1][i])
    assert np.allclose(S, expected)
    assert S.shape == (3, fitted.template_indices_.size)
    assert np.all((S >= 0) & (S <= fitted.bank_.n_features))


def test_a_prefix_is_scored_from_its_own_samples_only(fitted, split):
    _, _, X_test, _ = split
    cut = truncate_events(X_test[:4], 0.3)
    tampered = [np.vstack([c, np.full((x.shape[0] - c.shape[0], x.shape[1]), 1e3)])
                for c, x in zip(cut, X_test[:4], strict=True)]
    a = fitted.predict_with_proba_taus(X_test[:4], (0.3,))[1]
    b = fitted.predict_with_proba_taus(tampered, (0.3,))[1]
    assert np.array_equal(a, b)
    assert np.array_equal(a[0], fitted.predict_proba(cut, tau=0.3))


def test_same_seed_same_model_and_stored_groups_round_trip(fitted, split, tmp_path):
    X, y, X_test, _ = split
    again = clone(fitted).fit(X, y)
    for g1, g2 in zip(fitted.groups_, again.groups_, strict=True):
        assert np.array_equal(g1.firing_time_ms, g2.firing_time_ms)
    path = save_model(fitted, tmp_path / "png.cttm.npz")
    loaded = load_model(path)
    assert loaded.n_groups_ == fitted.n_groups_
    p1 = fitted.predict_with_proba_taus(X_test, TAUS)
    p2 = loaded.predict_with_proba_taus(X_test, TAUS)
    assert np.array_equal(p1[0], p2[0]) and np.array_equal(p1[1], p2[1])


def test_bad_polychrony_parameter_is_named(split):
    X, y, _, _ = split
    with pytest.raises(ConfigError, match="'polychrony' parameter must be a PolychronyConfig"):
        SNNPNGClassifier(polychrony={"jitter_ms": 1}).fit(X, y)
    with pytest.raises(ConfigError, match="'min_activation' parameter must be in \\(0, 1\\]"):
        PolychronyConfig(min_activation=0.0)
