"""The early-prediction contract, the same for every method.

One answer to "what does method m say about event k at τ": `predict_with_proba_taus` on
full events equals `predict` / `predict_proba` on the cut prefixes, equals what
`evaluate_early` and a reloaded model file report; channels are matched by name, and a
missing channel, an unknown one or another rate is one clear error.
"""

import numpy as np
import pytest

from cttm._prefix import truncate_events
from cttm.anchors import (
    AEON_METHODS,
    MiniRocketRidgeClassifier,
    NonMyopicClassifier,
    TEASERClassifier,
    anchor_available,
)
from cttm.config import CTTMConfig, FeatureConfig, TrainingConfig
from cttm.evaluation import evaluate_early
from cttm.exceptions import ConfigError, DataError
from cttm.experiment import ANCHOR_METHODS, METHODS
from cttm.models import (
    CTTMClassifier,
    CTTMJointClassifier,
    CTTMPlusClassifier,
    DTWClassifier,
    IshiiClassifier,
    PrefixLogisticClassifier,
    SNNPNGClassifier,
    SNNStringsClassifier,
    load_model,
    save_model,
)
from cttm.models._contract import resolve_seed

TAUS = (0.3, 0.6, 1.0)
NAMES = ["a", "b", "c"]
SMALL = CTTMConfig(features=FeatureConfig(n_selected=2),
                   training=TrainingConfig(n_presentations=20))
GRID = ((-1, 1), (-2, 0))
# aeon's anchors join every test here where their environment exists (CI builds it with
# `make anchors`); without it they are skipped, saying so.
AEON_HERE = all(anchor_available(m) for m in AEON_METHODS)
AEON_SKIP = "the aeon anchors (minirocket, teaser) need .venv-aeon: make anchors"


def _events(seed=0, n_subjects=3, per=12):
    rng = np.random.default_rng(seed)
    X, y, g = [], [], []
    for s in range(n_subjects):
        for i in range(per):
            label = i % 2
            L = int(rng.integers(8, 16))
            x = rng.normal(size=(L, 3))
            x[:, 1] += 2.0 * label * np.linspace(0, 1, L)  # the class grows over the event
            X.append(x)
            y.append(label)
            g.append(f"S{s}")
    return X, np.array(y), np.array(g)


def _estimators():
    kw = {"channel_names": NAMES, "sample_rate_hz": 20.0, "random_state": 0}
    return {
        "cttm": CTTMClassifier(SMALL, taus=TAUS, grid=GRID, **kw),
        "dtw": DTWClassifier(n_templates=4, n_features=2, **kw),
        "ishii": IshiiClassifier(taus=TAUS, n_features=2, grid=GRID, inner_folds=2, **kw),
        "snn-png": SNNPNGClassifier(SMALL, taus=TAUS, n_templates=3, **kw),
        "snn-strings": SNNStringsClassifier(SMALL, taus=TAUS, n_templates=3, **kw),
        "prefix-lr": PrefixLogisticClassifier(taus=TAUS, **kw),
        "cttm-plus": CTTMPlusClassifier(SMALL, taus=TAUS, n_features=2,
                                        readout=("svm-macro", "lr"), grid=GRID, **kw),
        "cttm-joint": CTTMJointClassifier(SMALL, taus=TAUS, early_taus=(0.3,), **kw),
        "nonmyopic": NonMyopicClassifier(taus=TAUS, **kw),
        **({"minirocket": MiniRocketRidgeClassifier(taus=TAUS, n_kernels=84, **kw),
            "teaser": TEASERClassifier(taus=TAUS, n_kernels=84, **kw)} if AEON_HERE else {}),
    }


def _model(models, name):
    if name not in models:
        pytest.skip(AEON_SKIP)
    return models[name]


def test_every_method_is_here():
    assert set(_estimators()) | (set() if AEON_HERE else set(AEON_METHODS)) == set(METHODS)


@pytest.fixture(scope="module")
def fitted():
    X, y, g = _events()
    train = g != "S2"
    X_train = [x for x, t in zip(X, train, strict=True) if t]
    X_test = [x for x, t in zip(X, train, strict=True) if not t]
    models = {name: est.fit(X_train, y[train], groups=g[train])
              for name, est in _estimators().items()}
    return models, X_test


@pytest.mark.parametrize("name", METHODS)
def test_all_taus_at_once_equal_predict_on_each_cut_prefix(fitted, name):
    models, X_test = fitted
    model = _model(models, name)
    labels, proba = model.predict_with_proba_taus(X_test, TAUS)
    assert labels.shape == (3, len(X_test)) and proba.shape == (3, len(X_test), 2)
    np.testing.assert_allclose(proba.sum(axis=2), 1.0)
    for t, tau in enumerate(TAUS):
        cut = truncate_events(X_test, tau)
        np.testing.assert_array_equal(model.predict(cut, tau=tau), labels[t])
        np.testing.assert_array_equal(model.predict_proba(cut, tau=tau), proba[t])
    np.testing.assert_array_equal(model.predict_proba_taus(X_test, TAUS), proba)


@pytest.mark.parametrize("name", METHODS)
def test_reordered_channels_give_identical_predictions_by_name(fitted, name):
    models, X_test = fitted
    model = _model(models, name)
    base = model.predict_with_proba_taus(X_test, TAUS)
    data_names = ["c", "a", "b"]  # the same channels in another column order
    shuffled = [x[:, [2, 0, 1]] for x in X_test]
    order = model.column_order(data_names, sample_rate_hz=20.0)
    again = model.predict_with_proba_taus([x[:, order] for x in shuffled], TAUS)
    np.testing.assert_array_equal(again[0], base[0])
    np.testing.assert_array_equal(again[1], base[1])
    # without the mapping the same columns would silently mean other channels (a tiny
    # model may be flat, with every probability equal; then nothing can differ)
    if np.ptp(base[1]) > 0:
        assert not np.array_equal(model.predict_proba_taus(shuffled, TAUS), base[1])


def test_missing_unknown_channels_and_another_rate_are_clear_errors(fitted):
    model = fitted[0]["prefix-lr"]
    with pytest.raises(DataError, match=r"lack channel\(s\) 'c' that this "
                                        r"PrefixLogisticClassifier was fitted on"):
        model.column_order(["a", "b"])
    with pytest.raises(DataError, match=r"have channel\(s\) 'zz' that this "
                                        r"PrefixLogisticClassifier was not fitted on"):
        model.column_order(["a", "b", "c", "zz"])
    np.testing.assert_array_equal(model.column_order(["zz", "c", "b", "a"], allow_extra=True),
                                  [3, 2, 1])
    with pytest.raises(DataError, match=r"sampled at 10 Hz but this PrefixLogisticClassifier "
                                        r"was fitted on 20 Hz data"):
        model.column_order(NAMES, sample_rate_hz=10.0)
    with pytest.raises(DataError, match=r"name channel\(s\) \['a'\] more than once"):
        model.column_order(["a", "a", "b", "c"])


def test_channel_count_mismatch_names_the_fit(fitted):
    models, X_test = fitted
    with pytest.raises(DataError, match="channels"):
        models["ishii"].predict([x[:, :2] for x in X_test], tau=1.0)


@pytest.mark.parametrize("name", [
    # aeon's anchors refit in the worker about 12 times here (a minute): slow for them
    pytest.param(m, marks=pytest.mark.slow) if m in AEON_METHODS else m for m in METHODS])
def test_labels_agree_across_evaluate_early_predict_and_a_reloaded_file(fitted, name,
                                                                          tmp_path):
    X, y, g = _events()
    est = _model(_estimators(), name)
    ev = evaluate_early(est, X, y, g, taus=TAUS, keep_estimators="all")
    for fold in ev.folds:
        model = fold.estimator
        X_test = [X[i] for i in fold.test_index]
        labels, proba = model.predict_with_proba_taus(X_test, TAUS)
        np.testing.assert_array_equal(labels, fold.pred)
        np.testing.assert_array_equal(proba, fold.proba)
    if name in ANCHOR_METHODS:
        return  # not saved as model files: `cttm train` refuses them (tests/anchors)
    path = save_model(ev.folds[0].estimator, tmp_path / f"{name}.cttm.npz")
    back = load_model(path)
    X_test = [X[i] for i in ev.folds[0].test_index]
    labels, proba = back.predict_with_proba_taus(X_test, TAUS)
    np.testing.assert_array_equal(labels, ev.folds[0].pred)
    np.testing.assert_array_equal(proba, ev.folds[0].proba)
    assert list(back.channel_names_in_) == NAMES and back.sample_rate_hz_ == 20.0


def test_a_tau_without_a_readout_is_refused_before_anything_runs(fitted):
    models, X_test = fitted
    for name in ("cttm", "ishii", "snn-png", "prefix-lr"):
        with pytest.raises(ConfigError, match=r"has no model for τ = 0\.5; it was fitted for τ "
                                              r"in \[0\.3, 0\.6, 1\]"):
            models[name].predict_with_proba_taus(X_test, (0.5, 1.0))
    # DTW compares with template prefixes at any τ; a τ outside (0, 1] is still refused
    assert models["dtw"].predict(X_test, tau=0.5).shape == (len(X_test),)
    for bad in (float("nan"), 7, 0.0):
        with pytest.raises(ConfigError, match="'tau' parameter"):
            models["dtw"].predict(X_test, tau=bad)


def test_one_svm_for_all_tau_serves_any_tau_and_refuses_nonsense():
    X, y, g = _events()
    model = CTTMClassifier(SMALL, taus=TAUS, grid=GRID, per_tau=False,
                           random_state=0).fit(X, y, groups=g)
    assert model.predict(X[:4], tau=0.45).shape == (4,)  # not a fitted τ, yet served
    for bad in (float("nan"), 7, -0.1):
        with pytest.raises(ConfigError, match="'tau' parameter"):
            model.predict(X[:4], tau=bad)


def test_random_state_rule_is_the_same_everywhere():
    assert resolve_seed(3) == 3
    draws = {resolve_seed(None) for _ in range(5)}
    assert len(draws) > 1  # None is fresh entropy
    for bad in ("1", 1.5, True, -1):
        with pytest.raises(ConfigError, match="'random_state' parameter"):
            resolve_seed(bad)
    for est in _estimators().values():
        assert type(est)().get_params()["random_state"] is None
