"""SNN-strings variant: sklearn contract, CTTM's networks, prefixes, sanity on simulated data."""

import numpy as np
import pytest
from sklearn.base import clone

from cttm._prefix import prefix_length, truncate_events
from cttm.config import CTTMConfig, FeatureConfig, TrainingConfig
from cttm.exceptions import ConfigError, DataError, NotFittedError
from cttm.models.snn_strings import SNNStringsClassifier

FAST = CTTMConfig(features=FeatureConfig(n_selected=3),
                  training=TrainingConfig(n_presentations=100))
TAUS = (0.5, 1.0)


@pytest.fixture(scope="module")
def split(one_trial_split):
    return one_trial_split


@pytest.fixture(scope="module")
def fitted(split):
    X, y, _, _ = split
    return SNNStringsClassifier(FAST, taus=TAUS, random_state=0).fit(X, y)


def test_held_out_subject_beats_chance_at_full_observation(fitted, split):
    _, _, X_test, y_test = split
    pred = fitted.predict(X_test, tau=1.0)
    recall = [np.mean(pred[y_test == c] == c) for c in (0, 1)]
    assert np.mean(pred == y_test) > 0.5
    assert np.mean(recall) > 0.5  # balanced accuracy: not just the majority class


def test_probabilities_are_the_similarity_ratio_and_agree_with_predict(fitted, split):
    _, _, X_test, _ = split
    s = fitted.class_similarities(X_test, tau=1.0)
    proba = fitted.predict_proba(X_test, tau=1.0)
    assert np.allclose(proba.sum(axis=1), 1.0)
    assert np.allclose(proba[:, 1], s[:, 1] / s.sum(axis=1))
    assert np.array_equal(fitted.predict(X_test), (proba[:, 1] > 0.5).astype(int))
    # 1-NN: the class score is the best template similarity of that class, in [0, m].
    S = fitted.similarities(X_test)
    assert np.allclose(s[:, 1], S[:, fitted.template_labels_ == 1].max(axis=1))
    assert S.min() >= 0.0 and S.max() <= fitted.bank_.n_features + 1e-9


def test_templates_are_seeded_training_events_of_each_class(fitted, split):
    X, y, _, _ = split
    idx = fitted.template_indices_
    assert np.all((idx >= 0) & (idx < len(X)))
    assert np.array_equal(fitted.template_labels_, y[idx])
    assert np.bincount(fitted.template_labels_).tolist() == [20, 20]
    assert len(fitted.template_strings_) == len(TAUS)
    assert all(len(per_tau) == fitted.bank_.n_features for per_tau in fitted.template_strings_)


def test_template_prefixes_are_encoded_from_their_own_samples(fitted, split):
    # A template's τ-prefix given as a query is identical to its stored τ-string on every
    # network (similarity m), which holds only if stored strings saw nothing past the cut.
    X, _, _, _ = split
    cut = truncate_events([X[i] for i in fitted.template_indices_[:4]], 0.5)
    S = fitted.similarities(cut, tau=0.5)
    assert np.allclose(S[np.arange(4), np.arange(4)], fitted.bank_.n_features)
    # The τ = 0.5 strings differ from the full ones: the template side really was cut.
    full = fitted.template_strings_[1][0].lengths[:4]
    half = fitted.template_strings_[0][0].lengths[:4]
    assert np.all(half <= full) and np.any(half < full)


def test_prediction_of_a_prefix_ignores_samples_after_the_cut(fitted, split):
    _, _, X_test, _ = split
    rng = np.random.default_rng(0)
    changed = []
    for x in X_test[:6]:
        x2 = x.copy()
        n = prefix_length(x.shape[0], 0.5)
        x2[n:] = rng.normal(scale=5.0, size=x2[n:].shape)
        changed.append(x2)
    before = fitted.predict_proba(truncate_events(X_test[:6], 0.5), tau=0.5)
    after = fitted.predict_proba(truncate_events(changed, 0.5), tau=0.5)
    assert np.array_equal(before, after)


def test_same_networks_as_cttm_and_deterministic(fitted, split):
    from cttm.models.cttm import CTTMClassifier

    X, y, X_test, _ = split
    cttm = CTTMClassifier(FAST, taus=(1.0,), random_state=0).fit(X, y)
    assert all(a == b for a, b in zip(cttm.bank_.networks, fitted.bank_.networks, strict=True))
    again = SNNStringsClassifier(FAST, taus=TAUS, random_state=0).fit(X, y)
    assert np.array_equal(again.template_indices_, fitted.template_indices_)
    assert np.array_equal(again.predict_proba(X_test[:5]), fitted.predict_proba(X_test[:5]))


def test_clone_and_get_params_round_trip():
    clf = SNNStringsClassifier(FAST, taus=TAUS, n_templates=7, jaccard_threshold=0.6,
                           random_state=3)
    params = clf.get_params()
    assert params["n_templates"] == 7 and params["jaccard_threshold"] == 0.6
    twin = clone(clf)
    assert twin.get_params() == params and twin is not clf
    assert not hasattr(twin, "bank_")


def test_unfitted_use_names_the_estimator():
    with pytest.raises(NotFittedError,
                       match="This SNNStringsClassifier instance is not fitted yet"):
        SNNStringsClassifier().predict([np.zeros((5, 2))])


def test_wrong_channel_count_names_the_event_and_both_counts(fitted, split):
    _, _, X_test, _ = split
    bad = [X_test[0], X_test[1][:, :-1]]
    with pytest.raises(DataError, match="Event 1 has 49 channels but the model was fitted on 50"):
        fitted.predict(bad)


def test_unknown_tau_and_bad_parameters_are_config_errors(fitted, split):
    X, y, X_test, _ = split
    with pytest.raises(ConfigError, match="0.3"):
        fitted.predict(X_test[:2], tau=0.3)
    with pytest.raises(ConfigError, match="n_neighbors"):
        SNNStringsClassifier(n_templates=2, n_neighbors=3).fit(X, y)
    with pytest.raises(ConfigError, match="jaccard_threshold"):
        SNNStringsClassifier(jaccard_threshold=1.5).fit(X, y)
    with pytest.raises(ConfigError, match="config"):
        SNNStringsClassifier(config="paper").fit(X, y)
