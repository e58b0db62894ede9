"""CTTMClassifier's documented readout options do what docs/methods.md §6–§7 say.

- ``fusion="average"``: one SVM per selected feature on that feature's 50 NHNF bins, and
  the prediction is the mean of their probabilities (label: the larger mean).
- ``per_tau=False``: one SVM, trained on full events (τ = 1), classifies every prefix;
  it is the very SVM the per-τ model trains for τ = 1.
Both keep the front end (features, quantiser, networks) of the default model.
"""

import dataclasses

import numpy as np
import pytest

from cttm._prefix import truncate_events
from cttm.config import CTTMConfig, FeatureConfig, TrainingConfig
from cttm.data.synthetic import SimulatorConfig, simulate
from cttm.models import CTTMClassifier

TAUS = (0.3, 0.6, 1.0)
SMALL = CTTMConfig(features=FeatureConfig(n_selected=2),
                   training=TrainingConfig(n_presentations=60))
GRID = ((-1, 1), (-2, 0))
B = SMALL.descriptor.n_bins


def _events():
    ev = simulate(SimulatorConfig(n_subjects=3, n_trials=1), seed=11).events
    return list(ev.X), ev.y, ev.subjects


@pytest.fixture(scope="module")
def models():
    X, y, g = _events()
    train = g != "P03"
    X_train = [x for x, keep in zip(X, train, strict=True) if keep]
    kw = {"taus": TAUS, "grid": GRID, "random_state": 0}
    fitted = {name: CTTMClassifier(SMALL, **kw, **opts).fit(X_train, y[train], groups=g[train])
              for name, opts in {"default": {}, "average": {"fusion": "average"},
                                 "one-svm": {"per_tau": False}}.items()}
    X_test = [x for x, keep in zip(X, train, strict=True) if not keep]
    return fitted, X_test


def _state_arrays(state):
    # The state's fields (not derived caches such as the transposed support vectors).
    return {f.name: np.asarray(getattr(state, f.name)) for f in dataclasses.fields(state)}


def test_the_options_keep_the_front_end(models):
    fitted, _ = models
    base = fitted["default"]
    for name in ("average", "one-svm"):
        other = fitted[name]
        assert other.feature_extractor_.selected_names_ == base.feature_extractor_.selected_names_
        for a, b in zip(base.bank_.networks, other.bank_.networks, strict=True):
            np.testing.assert_array_equal(a.weights, b.weights)


def test_average_fusion_averages_one_svm_per_feature(models):
    fitted, X_test = models
    avg, base = fitted["average"], fitted["default"]
    m = avg.bank_.n_features
    assert [len(row) for row in avg.svms_] == [m] * len(TAUS)
    assert all(s.mean.shape == (B,) for row in avg.svms_ for s in row)
    assert all(row[0].mean.shape == (m * B,) for row in base.svms_)

    labels, proba = avg.predict_with_proba_taus(X_test, TAUS)
    H = base._descriptors(X_test, np.asarray(TAUS))  # same front end, same descriptors
    for t in range(len(TAUS)):
        expected = np.mean([svm.predict_proba(H[t][:, i * B:(i + 1) * B])
                            for i, svm in enumerate(avg.svms_[t])], axis=0)
        np.testing.assert_allclose(proba[t], expected, rtol=0, atol=1e-12)
        np.testing.assert_array_equal(labels[t], (expected[:, 1] > expected[:, 0]))
    _, base_proba = base.predict_with_proba_taus(X_test, TAUS)
    assert not np.allclose(proba, base_proba)  # a different readout, not the default


def test_one_svm_for_all_taus_is_the_full_event_svm(models):
    fitted, X_test = models
    one, base = fitted["one-svm"], fitted["default"]
    assert one.taus_.tolist() == [1.0] and [len(row) for row in one.svms_] == [1]
    got, want = _state_arrays(one.svms_[0][0]), _state_arrays(base.svms_[-1][0])
    assert got.keys() == want.keys()
    for key in got:
        np.testing.assert_array_equal(got[key], want[key], err_msg=key)

    labels, proba = one.predict_with_proba_taus(X_test, TAUS)
    H = base._descriptors(X_test, np.asarray(TAUS))
    full_svm = base.svms_[-1][0]
    for t in range(len(TAUS)):
        decision = full_svm.decision_function(H[t])
        np.testing.assert_array_equal(labels[t], (decision > 0).astype(np.int64))
        np.testing.assert_allclose(proba[t], full_svm.proba_from_decision(decision),
                                   rtol=0, atol=1e-12)


def test_tau_chooses_the_svm_only_when_there_is_one_per_tau(models):
    fitted, X_test = models
    observed = truncate_events(X_test, 0.6)
    one = fitted["one-svm"]
    np.testing.assert_array_equal(one.predict_proba(observed, tau=0.3),
                                  one.predict_proba(observed, tau=1.0))
    # The per-τ model uses the SVM of the τ asked for. (Its Platt sigmoids can both be
    # flat at the give share here, two training subjects giving no usable out-of-fold
    # signal, so compare the SVMs' decisions rather than the probabilities.)
    base = fitted["default"]
    H = base._descriptors(observed, np.array([1.0]))[0]
    decisions = {}
    for tau in (0.3, 1.0):
        svm = base.svms_[base._svm_index(tau)][0]
        decisions[tau] = svm.decision_function(H)
        np.testing.assert_array_equal(base.predict_proba(observed, tau=tau),
                                      svm.proba_from_decision(decisions[tau]))
        np.testing.assert_array_equal(base.predict(observed, tau=tau),
                                      (decisions[tau] > 0).astype(np.int64))
    assert not np.allclose(decisions[0.3], decisions[1.0])
