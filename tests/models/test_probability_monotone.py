"""P(give) never falls as the SVM's decision value rises (CTTM and Ishii).

The Platt sigmoid is fitted on out-of-fold decisions. With few training subjects and
descriptors that carry no signal, those decisions anti-correlate with the labels and an
unconstrained fit gives a negative slope; the noise events below produce one for both
methods. The fit is constrained to a non-negative slope (see `fit_rbf_svm`).
"""

import numpy as np
import pytest
from toy import bump_events

from cttm.config import CTTMConfig, FeatureConfig, TrainingConfig
from cttm.models.cttm import CTTMClassifier
from cttm.models.ishii import IshiiClassifier
from cttm.models.svm import fit_rbf_svm

GRID = ((-1, 3), (-3, -1))
TAUS = (0.5, 1.0)
CFG = CTTMConfig(features=FeatureConfig(n_selected=2), training=TrainingConfig(n_presentations=20))


def _events(bump, seed=0, n=36, m=4, subjects=4):
    return bump_events(seed, n, m, bump, subjects)


def _states(model):
    if isinstance(model, CTTMClassifier):
        return [s for per_tau in model.svms_ for s in per_tau]
    return list(model.models_)


def _fit(method, bump):
    X, y, g = _events(bump)
    if method == "cttm":
        model = CTTMClassifier(CFG, taus=TAUS, grid=GRID, random_state=0)
    else:
        model = IshiiClassifier(taus=TAUS, n_features=2, grid=GRID, inner_folds=3,
                                random_state=0)
    return model.fit(X, y, groups=g), X


@pytest.mark.parametrize("method", ["cttm", "ishii"])
@pytest.mark.parametrize("bump", [0.0, 3.0])
def test_p_give_is_non_decreasing_in_the_decision(method, bump):
    model, _ = _fit(method, bump)
    grid = np.linspace(-5.0, 5.0, 201)
    for state in _states(model):
        give = state.proba_from_decision(grid)[:, 1]
        assert np.all(np.diff(give) >= 0), (state.platt_a, state.platt_b)
        assert state.platt_a >= 0


def test_ishii_probabilities_follow_its_own_decisions_on_noise():
    model, X = _fit("ishii", 0.0)
    for tau in TAUS:
        dec = model.decision_function(X, tau=tau)
        give = model.predict_proba(X, tau=tau)[:, 1]
        order = np.argsort(dec, kind="stable")
        assert np.all(np.diff(give[order]) >= -1e-15)


def test_signal_keeps_a_positive_slope():
    # The constraint only bites where the out-of-fold decisions run against the labels.
    model, _ = _fit("ishii", 3.0)
    assert all(s.platt_a > 0 for s in _states(model))


def test_no_signal_falls_back_to_the_prior():
    # Noise descriptors whose out-of-fold decisions run against the labels (seed 3): the
    # constrained fit is the flat sigmoid at the give share, 2 of 5 here.
    rng = np.random.default_rng(3)
    X = rng.normal(size=(40, 3))
    y = np.array([0, 1, 1, 0, 0] * 8)
    groups = np.repeat(np.arange(4), 10)
    state, _ = fit_rbf_svm(X, y, groups, grid=GRID, inner_folds=4)
    assert state.platt_a == 0.0
    assert state.platt_b == pytest.approx(np.log(0.4 / 0.6))
    np.testing.assert_allclose(state.proba_from_decision(np.array([-3.0, 3.0]))[:, 1], 0.4)
