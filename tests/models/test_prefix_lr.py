"""Prefix-statistics logistic regression: the statistics, per-τ models, the estimator contract."""

import copy

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from sklearn.base import clone
from toy import bump_events

from cttm._prefix import prefix_length
from cttm.config import PreprocessConfig
from cttm.exceptions import ConfigError, DataError, NotFittedError
from cttm.models.prefix_lr import PrefixLogisticClassifier, prefix_statistics

NO_SMOOTHING = PreprocessConfig(ewma_weight=1.0)


def _bump_events(seed=0, n=40, m=4, bump=3.0):
    return bump_events(seed, n, m, bump)


def test_prefix_statistics_by_hand():
    Z = np.array([[1.0, 10.0], [2.0, 10.0], [6.0, 4.0]])
    np.testing.assert_allclose(
        prefix_statistics(Z),
        [3.0, 8.0, np.std([1, 2, 6]), np.std([10, 10, 4]), 6.0, 4.0, 5.0, -6.0])
    np.testing.assert_array_equal(prefix_statistics([[2.0]]), [2.0, 0.0, 2.0, 0.0])


def test_statistics_use_all_channels_z_scored_with_training_statistics():
    X, y = _bump_events()
    clf = PrefixLogisticClassifier(taus=(1.0,), preprocess=NO_SMOOTHING).fit(X, y)
    frames = np.concatenate(X)
    mean, sd = frames.mean(axis=0), frames.std(axis=0)
    np.testing.assert_allclose(clf.feature_extractor_.mean_, mean)
    stats = clf.transform_statistics(X[:2])
    assert stats.shape == (2, 16)
    np.testing.assert_allclose(stats[0], prefix_statistics((X[0] - mean) / sd))
    assert clf.statistic_names_[:2] == ["mean:ch0_identity", "mean:ch1_identity"]
    assert clf.statistic_names_[-1] == "last_minus_first:ch3_identity"


def test_selected_channels_option():
    X, y = _bump_events()
    clf = PrefixLogisticClassifier(taus=(1.0,), channels="selected", n_features=3).fit(X, y)
    assert clf.transform_statistics(X[:1]).shape == (1, 12)
    assert len(clf.feature_extractor_.selected_names_) == 3
    with pytest.raises(ConfigError, match="'channels' parameter must be one of"):
        PrefixLogisticClassifier(channels="some").fit(X, y)


def test_separable_bumps_are_classified_at_full_and_early_tau():
    X, y = _bump_events(seed=0, n=60)
    Xt, yt = _bump_events(seed=1, n=40)
    clf = PrefixLogisticClassifier(taus=(0.5, 1.0)).fit(X, y)
    assert (clf.predict(Xt) == yt).mean() >= 0.9
    half = [x[: prefix_length(len(x), 0.5)] for x in Xt]
    assert (clf.predict(half, tau=0.5) == yt).mean() >= 0.85
    proba = clf.predict_proba(Xt)
    np.testing.assert_array_equal(proba.argmax(axis=1), clf.predict(Xt))
    np.testing.assert_array_equal(clf.decision_function(Xt) > 0, clf.predict(Xt) == 1)


def test_one_balanced_model_per_tau_trained_on_prefixes():
    X, y = _bump_events(seed=2)
    clf = PrefixLogisticClassifier(taus=(0.2, 1.0)).fit(X, y)
    assert len(clf.models_) == 2
    early = [x[: prefix_length(len(x), 0.2)] for x in X]
    stats = clf.transform_statistics(early)
    np.testing.assert_allclose(clf.models_[0].mean, stats.mean(axis=0))
    # the stored coefficients are those of a balanced logistic regression on z-scored stats
    from sklearn.linear_model import LogisticRegression
    z = (stats - stats.mean(axis=0)) / stats.std(axis=0)
    ref = LogisticRegression(class_weight="balanced", max_iter=1000).fit(z, y)
    np.testing.assert_allclose(clf.models_[0].coef, ref.coef_, rtol=1e-4, atol=1e-6)
    assert not np.allclose(clf.models_[0].coef, clf.models_[1].coef)
    with pytest.raises(ConfigError, match=r"no model for τ = 0\.5; it was fitted for τ in "
                                          r"\[0\.2, 1\]"):
        clf.predict(X, tau=0.5)


def test_determinism_and_clone_round_trip():
    X, y = _bump_events(seed=3)
    params = dict(taus=(0.5, 1.0), C=0.5, random_state=2)
    a = PrefixLogisticClassifier(**params).fit(X, y)
    b = PrefixLogisticClassifier(**params).fit(X, y)
    np.testing.assert_array_equal(a.predict_proba(X, tau=0.5), b.predict_proba(X, tau=0.5))
    twin = clone(a)
    assert twin.get_params() == a.get_params()
    assert not hasattr(twin, "models_")
    assert PrefixLogisticClassifier(**twin.get_params()).get_params() == twin.get_params()


def test_clear_errors():
    with pytest.raises(NotFittedError,
                       match="This PrefixLogisticClassifier instance is not fitted yet"):
        PrefixLogisticClassifier().predict([np.zeros((3, 2))])
    X, y = _bump_events(m=4)
    clf = PrefixLogisticClassifier(taus=(1.0,)).fit(X, y)
    with pytest.raises(DataError, match=r"Event 0 has 2 channels but the model was fitted on 4"):
        clf.predict([np.zeros((4, 2))])
    with pytest.raises(ConfigError, match="'C' parameter must be a float in the range"):
        PrefixLogisticClassifier(C=0).fit(X, y)
    with pytest.raises(DataError, match="has 3 labels but there are 40 events"):
        PrefixLogisticClassifier().fit(X, y[:3])


def test_fitted_state_comes_from_training_events_only():
    X, y = _bump_events(seed=4)
    other, _ = _bump_events(seed=5, bump=9.0)
    clf = PrefixLogisticClassifier(taus=(0.5, 1.0), preprocess=NO_SMOOTHING).fit(X, y)
    before = copy.deepcopy(clf)
    clf.predict(other)
    clf.predict_proba(other, tau=0.5)
    np.testing.assert_array_equal(before.feature_extractor_.mean_, clf.feature_extractor_.mean_)
    np.testing.assert_array_equal(before.feature_extractor_.scale_,
                                  clf.feature_extractor_.scale_)
    for m0, m1 in zip(before.models_, clf.models_, strict=True):
        np.testing.assert_array_equal(m0.coef, m1.coef)
    np.testing.assert_allclose(clf.feature_extractor_.mean_, np.concatenate(X).mean(axis=0))


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(seed=st.integers(0, 2**32 - 1), n_columns=st.sampled_from([1, 2, 3, 7, 50]),
       lengths=st.lists(st.sampled_from([1, 2, 3, 5, 9, 17, 130, 300, 1000]), min_size=1,
                        max_size=25))
def test_batched_statistics_equal_each_prefix_bit_for_bit(seed, n_columns, lengths):
    # Shapes repeat (stacked together), C- and Fortran-ordered, strided and constant
    # prefixes: every row must be exactly prefix_statistics of its prefix.
    rng = np.random.default_rng(seed)
    encoded = []
    for n in lengths:
        z = rng.standard_normal((n, n_columns)) * 10.0 ** rng.integers(-3, 4)
        kind = rng.integers(0, 4)
        if kind == 1:
            z = np.asfortranarray(z)
        elif kind == 2:
            z = np.repeat(z[:1], n, axis=0)
        elif kind == 3:
            z = np.column_stack([z, z])[:, ::2]
        encoded.append(z)
    new = PrefixLogisticClassifier()._statistics(encoded)
    old = np.vstack([prefix_statistics(z) for z in encoded])
    np.testing.assert_array_equal(new.view(np.uint64), old.view(np.uint64))
