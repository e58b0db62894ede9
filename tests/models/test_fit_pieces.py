"""A fit in parts (start_fit → pieces → finish_fit) is the fit, wherever the pieces run."""

import pickle

import numpy as np
import pytest

from cttm.config import CTTMConfig, FeatureConfig, TrainingConfig
from cttm.data.synthetic import SimulatorConfig, simulate
from cttm.exceptions import ConfigError
from cttm.models import FitPiece
from cttm.models.cttm import CTTMClassifier
from cttm.models.cttm_plus import CTTMPlusClassifier
from cttm.models.ishii import IshiiClassifier

FAST = CTTMConfig(features=FeatureConfig(n_selected=3), training=TrainingConfig(n_presentations=60))
TAUS = (0.3, 0.6, 1.0)


@pytest.fixture(scope="module")
def data():
    ev = simulate(SimulatorConfig(n_subjects=3, n_trials=1), seed=5).events
    X, y, g = list(ev.X), ev.y, ev.groups
    train = g != g[-1]
    return ([x for x, t in zip(X, train, strict=True) if t], y[train], g[train],
            [x for x, t in zip(X, train, strict=True) if not t])


def _same_model(a, b, Xt):
    pa, pb = a.predict_with_proba_taus(Xt, TAUS), b.predict_with_proba_taus(Xt, TAUS)
    np.testing.assert_array_equal(pa[0], pb[0])
    np.testing.assert_array_equal(pa[1], pb[1])
    meta_a, arrays_a = a.model_state()
    meta_b, arrays_b = b.model_state()
    assert meta_a == meta_b and arrays_a.keys() == arrays_b.keys()
    for key in arrays_a:
        np.testing.assert_array_equal(arrays_a[key], arrays_b[key], err_msg=key)
    np.testing.assert_array_equal(a.inner_proba_, b.inner_proba_)
    np.testing.assert_array_equal(a.inner_tested_, b.inner_tested_)


@pytest.mark.parametrize("make", [
    lambda s: CTTMClassifier(FAST, taus=TAUS, random_state=2, search=s),
    lambda s: CTTMPlusClassifier(FAST, taus=TAUS, n_features=3, readout=("svm-macro", "lr"),
                                 random_state=2, search=s),
], ids=["cttm", "cttm-plus"])
@pytest.mark.parametrize("search", ["exhaustive", "path"])
def test_pieces_run_out_of_order_after_a_round_trip_give_the_fit(data, make, search):
    X, y, g, Xt = data
    ref = make(search).fit(X, y, groups=g)
    staged = make(search)
    pieces = staged.start_fit(X, y, groups=g)
    # exhaustive: every τ (and for CTTM+ every readout candidate at every τ) on its own;
    # path: an SVM's τ follow each other (CTTM+'s logistic candidates still split per τ)
    if isinstance(ref, CTTMClassifier):
        assert len(pieces) == (len(TAUS) if search == "exhaustive" else 1)
        assert sum(p.steps for p in pieces) == len(TAUS)
    else:  # 2 descriptors × (svm-macro, lr)
        assert len(pieces) == (4 * len(TAUS) if search == "exhaustive" else 2 + 2 * len(TAUS))
        assert sum(p.steps for p in pieces) == 4 * len(TAUS)
    assert all(isinstance(p, FitPiece) for p in pieces)
    # as on a cluster: pickled, run in reverse order, results handed back in piece order
    shipped = [pickle.loads(pickle.dumps(p)) for p in pieces]
    results = {i: shipped[i].run() for i in reversed(range(len(shipped)))}
    assert staged.finish_fit([results[i] for i in range(len(shipped))]) is staged
    _same_model(ref, staged, Xt)
    if isinstance(ref, CTTMClassifier):
        assert staged.search_ == ref.search_


def test_fit_reports_every_tau_of_the_readout_stage(data):
    X, y, g, _ = data
    seen = []
    model = CTTMClassifier(FAST, taus=TAUS, random_state=2)
    model.set_progress_hook(lambda stage, d, t: seen.append((d, t)) if stage == "SVM search"
                            else None)
    model.fit(X, y, groups=g)
    assert seen == [(1, 3), (2, 3), (3, 3)]


def test_finish_fit_checks_its_input(data):
    X, y, g, Xt = data
    model = CTTMClassifier(FAST, taus=TAUS, random_state=2)
    with pytest.raises(ConfigError, match="start_fit first"):
        model.finish_fit([])
    pieces = model.start_fit(X, y, groups=g)
    with pytest.raises(ConfigError, match=f"2 results for {len(pieces)} pieces"):
        model.finish_fit([pieces[0].run(), pieces[1].run()])
    with pytest.raises(Exception, match="not fitted|fit"):
        model.predict(Xt)  # started, not finished: not a fitted model


def test_methods_without_parts_fit_in_start_fit(data):
    X, y, g, Xt = data
    model = IshiiClassifier(taus=TAUS, random_state=2)
    assert model.start_fit(X, y, groups=g) == []
    assert model.finish_fit([]) is model
    ref = IshiiClassifier(taus=TAUS, random_state=2).fit(X, y, groups=g)
    np.testing.assert_array_equal(model.predict_with_proba_taus(Xt, TAUS)[1],
                                  ref.predict_with_proba_taus(Xt, TAUS)[1])
    with pytest.raises(ConfigError, match="no pieces"):
        model.finish_fit([1])


def _fails(*, progress=None):
    raise ValueError("boom")


def test_a_failing_piece_keeps_its_error_and_names_itself():
    with pytest.raises(ValueError, match="boom") as info:
        FitPiece(_fails, label="τ = 0.3").run()
    assert "In the fit piece τ = 0.3." in info.value.__notes__


def test_a_refit_begun_in_parts_is_not_the_old_model(data):
    X, y, g, Xt = data
    model = CTTMClassifier(FAST, taus=TAUS, random_state=2).fit(X, y, groups=g)
    model.predict(Xt)
    model.start_fit(X, y, groups=g)
    with pytest.raises(Exception, match="not fitted|fit"):
        model.predict(Xt)  # the old SVMs are gone with the old front end
