"""P(give) runs with the decision, never against it, for every method.

- A method whose probability is a function of its decision value (the Platt sigmoid of
  CTTM's and Ishii's SVMs, prefix-lr's logistic link) must make P(give) non-decreasing in
  that value: checked on every fitted readout over a grid of decision values, and across
  the tiny dataset's events.
- Where a method defines its label by the same threshold as its probability (prefix-lr:
  P(give) > 0.5; the nearest-template vote of DTW and SNN-PNG: e_give > e_keep, i.e.
  P(give) > 0.5), labels and probabilities agree at 0.5. The SVM methods take the label
  from the sign of the margin and the Platt sigmoid need not pass 0.5 at 0, so there only
  the monotonicity is required.
"""

from __future__ import annotations

import numpy as np
import pytest
from _kit import write_tiny_dataset
from test_api_calls import make

from cttm._prefix import truncate_events
from cttm.data.tables import load_dataset

METHODS = ["cttm", "cttm-single", "dtw", "ishii", "snn-png", "prefix-lr"]
# Ishii's rows reproduce the defect "probabilities that run against the decision": with an
# unconstrained Platt slope its fit on this tiny dataset came out at -7.8 (svm.py now
# constrains the slope to >= 0).
ISHII = "ishii"
TAUS = (0.5, 1.0)


@pytest.fixture(scope="module")
def fitted(tmp_path_factory):
    events = load_dataset(write_tiny_dataset(tmp_path_factory.mktemp("agree") / "ds")).events
    X, y, groups = list(events.X), events.y, events.groups
    return X, {m: make(m).fit(X, y, groups=groups) for m in METHODS}


def svm_states(model) -> list:
    if hasattr(model, "svms_"):
        return [s for states in model.svms_ for s in states]
    return list(getattr(model, "models_", []))


@pytest.mark.parametrize("method", ["cttm", "cttm-single", ISHII])
def test_platt_probability_is_non_decreasing_in_the_svm_margin(method, fitted):
    grid = np.linspace(-10, 10, 201)
    states = svm_states(fitted[1][method])
    assert states
    for state in states:
        give = state.proba_from_decision(grid)[:, 1]
        assert np.all(np.diff(give) >= -1e-12), (
            f"P(give) falls as the margin rises (Platt slope {state.platt_a:.3g})")


@pytest.mark.parametrize("tau", TAUS)
@pytest.mark.parametrize("method", [ISHII, "prefix-lr", "dtw", "snn-png"])
def test_probability_and_decision_agree_across_events(method, tau, fitted):
    X, models = fitted
    model = models[method]
    decision = model.decision_function(X, tau=tau)
    labels, proba = model.predict(X, tau=tau), model.predict_proba(X, tau=tau)
    give = proba[:, 1]
    assert np.allclose(proba.sum(axis=1), 1.0) and np.all((give >= 0) & (give <= 1))
    if method in ("ishii", "prefix-lr"):  # P(give) is a function of the decision value
        order = np.argsort(decision, kind="stable")
        assert np.all(np.diff(give[order]) >= -1e-12)
    if method in ("prefix-lr", "dtw", "snn-png"):  # labels by the 0.5 threshold
        assert np.array_equal(labels, (give > 0.5).astype(int))
        assert np.array_equal(labels, (decision > 0).astype(int))
    else:  # the SVM's own rule: the sign of the margin
        assert np.array_equal(labels, (decision > 0).astype(int))


@pytest.mark.parametrize("method", ["cttm", "cttm-single"])
def test_cttm_labels_follow_its_margin_and_probabilities_its_sigmoid(method, fitted):
    X, models = fitted
    model = models[method]
    labels, proba = model.predict_with_proba_taus(X, TAUS)
    for t, tau in enumerate(TAUS):
        assert np.array_equal(labels[t], model.predict(truncate_events(X, tau), tau=tau))
        assert np.allclose(proba[t].sum(axis=1), 1.0)
