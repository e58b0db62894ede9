"""CTTMClassifier: estimator contract, determinism, no leakage, learning, model round trip.

Damaged and forged model files: tests/models/test_persist.py.
"""

import itertools

import numpy as np
import pytest
from sklearn.base import clone

from cttm.config import CTTMConfig, FeatureConfig, TrainingConfig
from cttm.data.synthetic import SimulatorConfig, simulate
from cttm.evaluation import all_give_f1, evaluate_early
from cttm.exceptions import ConfigError, DataError, NotFittedError
from cttm.models.cttm import CTTMClassifier
from cttm.models.persist import load_model, save_model

FAST = CTTMConfig(features=FeatureConfig(n_selected=4),
                  training=TrainingConfig(n_presentations=120))
TAUS = (0.2, 0.6, 1.0)


@pytest.fixture(scope="module")
def events():
    return simulate(SimulatorConfig(n_subjects=4, n_trials=1), seed=11).events


@pytest.fixture(scope="module")
def fitted(events):
    train = events.subjects != "P04"
    X = [x for x, keep in zip(events.X, train, strict=True) if keep]
    model = CTTMClassifier(FAST, taus=TAUS, channel_names=events.channel_names,
                           random_state=3)
    return model.fit(X, events.y[train], groups=events.subjects[train])


def test_params_clone_and_set_params():
    model = CTTMClassifier(FAST, taus=TAUS, grid="paper", random_state=5)
    params = model.get_params()
    assert params["grid"] == "paper" and params["random_state"] == 5
    twin = clone(model)
    assert twin.get_params() == params
    twin.set_params(random_state=9)
    assert twin.random_state == 9 and model.random_state == 5


def test_unfitted_use_is_a_clear_error(events):
    with pytest.raises(NotFittedError, match="CTTMClassifier instance is not fitted yet"):
        CTTMClassifier().predict(list(events.X[:2]))


def test_wrong_channel_count_names_the_event(fitted, events):
    bad = [events.X[0][:, :10]]
    with pytest.raises(DataError, match="Event 0 has 10 channels but the model was fitted on 50"):
        fitted.predict(bad)


def test_tau_without_svm_is_an_error(fitted, events):
    with pytest.raises(ConfigError, match=r"has no model for τ = 0.5"):
        fitted.predict(list(events.X[:2]), tau=0.5)


def test_same_seed_same_predictions_different_seed_different_networks(events, fitted):
    train = events.subjects != "P04"
    X = [x for x, keep in zip(events.X, train, strict=True) if keep]
    twin = clone(fitted).fit(X, events.y[train], groups=events.subjects[train])
    test = [x for x, keep in zip(events.X, ~train, strict=True) if keep]
    np.testing.assert_array_equal(twin.predict_proba_taus(test, TAUS),
                                  fitted.predict_proba_taus(test, TAUS))
    other = clone(fitted).set_params(random_state=4).fit(X, events.y[train],
                                                         groups=events.subjects[train])
    assert not np.array_equal(other.bank_.networks[0].weights, fitted.bank_.networks[0].weights)


def test_predictions_do_not_depend_on_other_events_in_the_batch(fitted, events):
    test = [x for x, s in zip(events.X, events.subjects, strict=True) if s == "P04"]
    alone = fitted.predict_proba_taus(test[:5], TAUS)
    together = fitted.predict_proba_taus(test[:5] + list(events.X[:20]), TAUS)
    np.testing.assert_array_equal(alone, together[:, :5])


def test_samples_after_the_cut_never_change_a_prefix_prediction(fitted, events):
    rng = np.random.default_rng(0)
    test = [x for x, s in zip(events.X, events.subjects, strict=True) if s == "P04"][:8]
    base = fitted.predict_proba_taus(test, TAUS)
    for t, tau in enumerate(TAUS[:-1]):
        altered = []
        for x in test:
            n = max(1, int(np.ceil(tau * len(x) - 1e-9)))
            y = x.copy()
            y[n:] = rng.normal(scale=50.0, size=y[n:].shape)
            altered.append(y)
        np.testing.assert_array_equal(fitted.predict_proba_taus(altered, TAUS)[t], base[t])


def test_predict_proba_of_a_prefix_equals_the_tau_path(fitted, events):
    test = [x for x, s in zip(events.X, events.subjects, strict=True) if s == "P04"][:6]
    via_taus = fitted.predict_proba_taus(test, TAUS)
    cut = [x[: max(1, int(np.ceil(0.6 * len(x) - 1e-9)))] for x in test]
    np.testing.assert_allclose(fitted.predict_proba(cut, tau=0.6), via_taus[1], atol=1e-12)
    labels, proba = fitted.predict_with_proba_taus(test, TAUS)
    np.testing.assert_array_equal(proba, via_taus)
    assert fitted.predict(test).tolist() == labels[2].tolist()
    # labels follow the SVM's sign: they agree with P(give) > 0.5 only where Platt does
    decision = fitted.svms_[2][0].decision_function(fitted._descriptors(test, np.array([1.0]))[0])
    assert labels[2].tolist() == (decision > 0).astype(int).tolist()


def test_model_file_round_trip_gives_identical_predictions(tmp_path, fitted, events):
    path = save_model(fitted, tmp_path / "m.cttm.npz")
    back = load_model(path)
    test = list(events.X[:12])
    np.testing.assert_array_equal(back.predict_proba_taus(test, TAUS),
                                  fitted.predict_proba_taus(test, TAUS))
    assert back.fold_info()["selected_features"] == fitted.fold_info()["selected_features"]


def test_learns_on_simulated_data_and_improves_with_tau():
    ev = simulate(SimulatorConfig(n_subjects=4, n_trials=2), seed=2).events
    model = CTTMClassifier(CTTMConfig(training=TrainingConfig(n_presentations=200)),
                           taus=(0.2, 0.6, 1.0), channel_names=ev.channel_names,
                           random_state=0)
    result = evaluate_early(model, list(ev.X), ev.y, ev.groups, taus=(0.2, 0.6, 1.0))
    f1 = [row["f1_give"] for row in result.per_tau()]
    bacc = [row["balanced_accuracy"] for row in result.per_tau()]
    # well above the all-give floor at τ = 1, and non-decreasing in τ within 0.05
    assert f1[-1] > all_give_f1(ev.y) + 0.1
    assert bacc[-1] > 0.75
    assert all(b >= a - 0.05 for a, b in itertools.pairwise(f1))
