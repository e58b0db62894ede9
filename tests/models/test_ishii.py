"""Ishii baseline: the three features on known sines, the clipping, and the estimator contract."""

import copy

import numpy as np
import pytest
from sklearn.base import clone
from toy import bump_events

from cttm._prefix import prefix_length
from cttm.config import FeatureConfig
from cttm.exceptions import ConfigError, DataError, NotFittedError
from cttm.features import FeatureExtractor
from cttm.models.ishii import IshiiClassifier, ishii_features

SMALL_GRID = {"grid": ((-1, 3), (-3, -1)), "inner_folds": 3}
SEEDED = {**SMALL_GRID, "random_state": 0}


def _bump_events(seed=0, n=36, m=4, bump=3.0, subjects=4):
    return bump_events(seed, n, m, bump, subjects)


# -- features ----------------------------------------------------------------------------
@pytest.mark.parametrize(("amplitude", "freq_hz"), [(1.0, 1.0), (0.5, 2.0), (0.8, 0.5)])
def test_sines_of_known_amplitude_and_frequency(amplitude, freq_hz):
    rate, seconds = 200.0, 10.0  # dense sampling, so the sampled crests are the true ones
    t = np.arange(int(rate * seconds)) / rate
    x = amplitude * np.sin(2 * np.pi * freq_hz * t + 0.1)
    movement, amp, freq = ishii_features(x[:, None], rate)
    # Total variation of a sine is 4A per period.
    assert movement == pytest.approx(4 * amplitude * freq_hz / rate, rel=0.05)
    # Successive extrema of a sine are a crest and a trough: 2A apart.
    assert amp == pytest.approx(2 * amplitude, rel=0.02)
    # 2 mean crossings per period, ± one crossing at the ends.
    assert abs(freq - freq_hz) <= 1 / (2 * seconds) + 1e-12


def test_features_are_per_column_and_ordered_by_kind():
    t = np.arange(200) / 20.0
    Z = np.column_stack([np.sin(2 * np.pi * 1.0 * t), 0.5 * np.sin(2 * np.pi * 2.0 * t + 1)])
    f = ishii_features(Z, 20.0)
    assert f.shape == (6,)
    assert f[2] == pytest.approx(2.0, rel=0.02) and f[3] == pytest.approx(1.0, rel=0.02)
    assert f[4] == pytest.approx(1.0, abs=0.05) and f[5] == pytest.approx(2.0, abs=0.05)


def test_degenerate_series():
    # One sample: no movement, no extrema (max − min = 0), no crossing.
    np.testing.assert_array_equal(ishii_features([[3.0]], 20.0), [0.0, 0.0, 0.0])
    # Monotone ramp: no interior extrema, so amplitude is max − min.
    assert ishii_features([0.0, 1.0, 3.0], 20.0)[1] == 3.0
    # A clipped (flat-topped) crest is one extremum, not none.
    clipped = np.array([-1.0, 0.0, 1.0, 1.0, 1.0, 0.0, -1.0, -1.0, 0.0, 1.0])
    assert ishii_features(clipped, 20.0)[1] == pytest.approx(2.0)


# -- estimator ---------------------------------------------------------------------------
def test_clipping_statistics_come_from_training_frames_and_bound_the_signal():
    X, y, g = _bump_events()
    clf = IshiiClassifier(taus=(0.5, 1.0), n_features=3, **SEEDED).fit(X, y, g)
    frames = np.concatenate(clf.feature_extractor_.transform(X))
    np.testing.assert_allclose(clf.clip_mean_, frames.mean(axis=0))
    np.testing.assert_allclose(clf.clip_scale_, frames.std(axis=0))
    wild = [x * 50.0 for x in X[:3]]
    desc = clf.transform_descriptors(wild)
    m = 3
    # Values live in [−1, 1]: movement ≤ 2, amplitude ≤ 2.
    assert np.all(desc[:, : 2 * m] <= 2.0 + 1e-12)


def test_separable_bumps_are_classified_at_full_and_early_tau():
    X, y, g = _bump_events(seed=0, n=48)
    Xt, yt, _ = _bump_events(seed=1, n=40)
    clf = IshiiClassifier(taus=(0.5, 1.0), n_features=3, random_state=0, **SMALL_GRID)
    clf.fit(X, y, g)
    assert clf.cv_strategy_ == "group"
    assert [s["cv"] for s in clf.search_] == ["GroupKFold(3)"] * 2
    assert (clf.predict(Xt) == yt).mean() >= 0.85
    half = [x[: prefix_length(len(x), 0.5)] for x in Xt]
    assert (clf.predict(half, tau=0.5) == yt).mean() >= 0.75
    margin = clf.decision_function(Xt)
    np.testing.assert_array_equal(margin > 0, clf.predict(Xt) == 1)


def test_each_tau_has_its_own_grid_searched_svm():
    X, y, g = _bump_events(seed=2)
    clf = IshiiClassifier(taus=(0.3, 1.0), n_features=2, **SEEDED).fit(X, y, g)
    assert len(clf.models_) == len(clf.search_) == 2
    for model, search in zip(clf.models_, clf.search_, strict=True):
        assert np.log2(search["C"]) in (-1, 3) and np.log2(search["gamma"]) in (-3, -1)
        assert (model.C, model.gamma) == (search["C"], search["gamma"])
        assert np.array(search["grid_f1"]).shape == (2, 2)
    # The τ = 0.3 SVM was trained on 0.3-prefixes: its support vectors differ from τ = 1's.
    sv = [m.support_vectors for m in clf.models_]
    assert sv[0].shape[1] == sv[1].shape[1] == 6
    assert not (sv[0].shape == sv[1].shape and np.allclose(sv[0], sv[1]))


def test_unfitted_tau_is_named():
    X, y, g = _bump_events(seed=3)
    clf = IshiiClassifier(taus=(0.5,), n_features=2, **SEEDED).fit(X, y, g)
    with pytest.raises(ConfigError, match=r"has no model for τ = 0\.3; it was fitted for τ in "
                                          r"\[0\.5\]"):
        clf.predict(X, tau=0.3)
    with pytest.raises(ConfigError, match=r"τ = 1\.0 \(used when tau is None\)"):
        clf.predict(X)
    assert clf.predict(X, tau=0.2 + 0.3).shape == (len(X),)


def test_no_groups_falls_back_to_stratified_folds():
    X, y, _ = _bump_events(seed=4)
    clf = IshiiClassifier(taus=(1.0,), n_features=2, **SEEDED).fit(X, y)
    assert clf.cv_strategy_ == "stratified"
    assert clf.search_[0]["cv"].startswith("StratifiedKFold")
    one = IshiiClassifier(taus=(1.0,), n_features=2, **SEEDED).fit(X, y, np.zeros(len(y)))
    assert one.cv_strategy_ == "stratified"


def test_probabilities_and_predict_follow_the_margin():
    X, y, g = _bump_events(seed=5)
    clf = IshiiClassifier(taus=(0.5, 1.0), n_features=2, **SEEDED).fit(X, y, g)
    for tau in (0.5, 1.0):
        Xo = X if tau == 1.0 else [x[: prefix_length(len(x), tau)] for x in X]
        p = clf.predict_proba(Xo, tau=tau)
        assert p.shape == (len(X), 2)
        np.testing.assert_allclose(p.sum(axis=1), 1.0)
        assert np.all((p >= 0) & (p <= 1))
        margin = clf.decision_function(Xo, tau=tau)
        # predict is the sign of the margin (not argmax of the Platt probabilities, which
        # may disagree near the margin).
        np.testing.assert_array_equal(clf.predict(Xo, tau=tau), (margin > 0).astype(int))
        # The sigmoid is increasing in the margin for this separable toy problem.
        order = np.argsort(margin)
        assert np.all(np.diff(p[order, 1]) >= -1e-12)


def test_determinism_and_clone_round_trip():
    X, y, _ = _bump_events(seed=6)
    params = dict(taus=(0.5, 1.0), n_features=2, random_state=1, **SMALL_GRID)
    a = IshiiClassifier(**params).fit(X, y)
    b = IshiiClassifier(**params).fit(X, y)
    np.testing.assert_array_equal(a.decision_function(X), b.decision_function(X))
    np.testing.assert_array_equal(a.predict_proba(X), b.predict_proba(X))
    assert a.search_ == b.search_
    np.testing.assert_array_equal(a.predict(X, tau=0.5), b.predict(X, tau=0.5))
    twin = clone(IshiiClassifier(features=FeatureConfig(filters=("identity",)), **params))
    assert twin.get_params()["taus"] == (0.5, 1.0)
    assert IshiiClassifier(**twin.get_params()).get_params() == twin.get_params()


def test_clear_errors():
    with pytest.raises(NotFittedError, match="This IshiiClassifier instance is not fitted yet"):
        IshiiClassifier().predict([np.zeros((3, 2))])
    X, y, g = _bump_events(seed=7, m=4)
    clf = IshiiClassifier(taus=(1.0,), n_features=2, **SEEDED).fit(X, y, g)
    with pytest.raises(DataError, match=r"Event 2 has 5 channels but the model was fitted on 4"):
        clf.predict([X[0], X[1], np.zeros((4, 5))])
    with pytest.raises(ConfigError, match="taus must be strictly increasing"):
        IshiiClassifier(taus=(1.0, 0.5)).fit(X, y)
    with pytest.raises(ConfigError,
                       match=r"'sample_rate_hz' parameter must be a float in the range \(0, "):
        IshiiClassifier(sample_rate_hz=0.0).fit(X, y)
    with pytest.raises(ConfigError, match="'grid' parameter must be 'small', 'paper'"):
        IshiiClassifier(taus=(1.0,), n_features=2, grid="huge").fit(X, y, g)
    with pytest.raises(DataError, match="groups must have one entry per event"):
        IshiiClassifier(taus=(1.0,), n_features=2, **SEEDED).fit(X, y, g[:5])
    with pytest.raises(DataError, match="both classes"):
        IshiiClassifier(taus=(1.0,), n_features=2, **SEEDED).fit(X, np.ones(len(y), int), g)


def test_fitted_state_comes_from_training_events_only():
    X, y, g = _bump_events(seed=8)
    other, _, _ = _bump_events(seed=9, bump=8.0)
    clf = IshiiClassifier(taus=(0.5, 1.0), n_features=2, **SEEDED).fit(X, y, g)
    before = copy.deepcopy(clf)
    clf.predict(other)
    clf.predict(other, tau=0.5)
    np.testing.assert_array_equal(before.clip_mean_, clf.clip_mean_)
    np.testing.assert_array_equal(before.clip_scale_, clf.clip_scale_)
    np.testing.assert_array_equal(before.feature_extractor_.mean_, clf.feature_extractor_.mean_)
    for m0, m1 in zip(before.models_, clf.models_, strict=True):
        for key, value in m0.to_arrays().items():
            np.testing.assert_array_equal(value, m1.to_arrays()[key])
    ref = FeatureExtractor(features=FeatureConfig(n_selected=2)).fit(X, y)
    np.testing.assert_array_equal(clf.feature_extractor_.mean_, ref.mean_)
    assert clf.feature_extractor_.selected_names_ == ref.selected_names_
