"""CTTM+ and its building blocks: the paper row reproduces CTTM, descriptors mean what they say."""

import numpy as np
import pytest

from cttm.config import CTTMConfig, FeatureConfig, TrainingConfig
from cttm.data.synthetic import SimulatorConfig, simulate
from cttm.exceptions import ConfigError
from cttm.models.cttm import CTTMClassifier
from cttm.models.cttm_plus import CTTMPlusClassifier, descriptor_views, fit_front_end

FAST = CTTMConfig(features=FeatureConfig(n_selected=3), training=TrainingConfig(n_presentations=60))
TAUS = (0.3, 1.0)


@pytest.fixture(scope="module")
def data():
    ev = simulate(SimulatorConfig(n_subjects=3, n_trials=1), seed=5).events
    X, y, g = list(ev.X), ev.y, ev.groups
    train = g != g[-1]
    return ([x for x, t in zip(X, train, strict=True) if t], y[train], g[train],
            [x for x, t in zip(X, train, strict=True) if not t], y[~train])


def test_paper_settings_reproduce_cttm_exactly(data):
    X, y, g, Xt, _ = data
    ref = CTTMClassifier(FAST, taus=TAUS, random_state=2).fit(X, y, groups=g)
    plus = CTTMPlusClassifier(FAST, taus=TAUS, selection="events", n_features=3,
                              descriptor="nhnf", readout="svm", random_state=2).fit(X, y, groups=g)
    a = ref.predict_with_proba_taus(Xt, TAUS)
    b = plus.predict_with_proba_taus(Xt, TAUS)
    np.testing.assert_array_equal(a[0], b[0])
    np.testing.assert_allclose(a[1], b[1], rtol=0, atol=1e-12)


def test_first_networks_of_a_larger_bank_are_the_smaller_bank(data):
    X, y, *_ = data
    small = fit_front_end(X, y, FAST, n_features=2, random_state=1)
    large = fit_front_end(X, y, FAST, n_features=3, random_state=1)
    v_small = descriptor_views(small, X[:5], np.array(TAUS), ["nhnf"])["nhnf"]
    v_large = descriptor_views(large, X[:5], np.array(TAUS), ["nhnf"])["nhnf"]
    np.testing.assert_array_equal(v_small, v_large[:, :, : v_small.shape[2]])


def test_descriptor_kinds_are_consistent(data):
    X, y, *_ = data
    front = fit_front_end(X, y, FAST, n_features=2, random_state=0)
    v = descriptor_views(front, X[:6], np.array(TAUS), ["nhnf", "nhnf-no-tail", "windowed",
                                                         "input"], n_windows=4)
    B = 50
    assert v["windowed"].shape[2] == 2 * 4 * B and v["nhnf"].shape[2] == 2 * B
    # The windows partition the response: their mean rate is the NHNF.
    w = v["windowed"].reshape(2, 6, 2, 4, B).mean(axis=3).reshape(2, 6, 2 * B)
    np.testing.assert_allclose(w, v["nhnf"], atol=1e-12)
    # Without the tail fewer (or equal) spikes are counted over a shorter time.
    assert np.all(v["nhnf-no-tail"] >= 0)
    # The input descriptor counts the 5 stimulated neurons of every sample.
    n = [max(1, int(np.ceil(t * x.shape[0] - 1e-9))) for t in TAUS for x in X[:1]]
    total = v["input"][:, 0, :B].sum(axis=1) * (np.array(n) * 5 + 50)
    np.testing.assert_allclose(total, 5 * np.array(n))


def test_prefix_selection_differs_from_event_selection_only_in_fitting(data):
    X, y, *_ = data
    a = fit_front_end(X, y, FAST, n_features=3, selection_taus=np.array([0.1, 0.3]))
    b = fit_front_end(X, y, FAST, n_features=3)
    assert len(a.extractor.selected_names_) == len(b.extractor.selected_names_) == 3
    assert not np.allclose(a.extractor.mean_, b.extractor.mean_)
    # The pooled-prefix front end is the extractor fitted on the pooled prefixes, bit for bit.
    from cttm._prefix import truncate_events
    from cttm.features.extractor import FeatureExtractor

    taus = (0.1, 0.3)
    pooled = FeatureExtractor(FAST.preprocess, FAST.features).fit(
        [p for t in taus for p in truncate_events(X, t)], np.tile(y, 2))
    assert a.extractor.mean_.tobytes() == pooled.mean_.tobytes()
    assert a.extractor.scale_.tobytes() == pooled.scale_.tobytes()
    assert a.extractor.ranking_["chi2"].to_numpy().tobytes() == \
        pooled.ranking_["chi2"].to_numpy().tobytes()
    assert a.extractor.selected_names_ == pooled.selected_names_


def test_inner_cv_choice_and_contract(data):
    X, y, g, Xt, _ = data
    names = [f"c{i}" for i in range(X[0].shape[1])]
    model = CTTMPlusClassifier(FAST, taus=TAUS, n_features=(2, 3), descriptor=("nhnf", "input"),
                               readout=("lr", "svm-macro"), channel_names=names,
                               sample_rate_hz=20.0, random_state=0).fit(X, y, groups=g)
    assert len(model.choices_) == 2
    for c in model.choices_:
        assert len(c["tried"]) == 2 * 2 * 2
        assert c["score_cv"] == max(t["score_cv"] for t in c["tried"])
    labels, proba = model.predict_with_proba_taus(Xt, TAUS)
    assert labels.shape == (2, len(Xt)) and proba.shape == (2, len(Xt), 2)
    np.testing.assert_allclose(proba.sum(axis=2), 1.0)
    cut = [x[: max(1, int(np.ceil(0.3 * x.shape[0] - 1e-9)))] for x in Xt]
    np.testing.assert_array_equal(model.predict(cut, tau=0.3), labels[0])
    np.testing.assert_allclose(model.predict_proba(Xt), proba[1], atol=1e-12)
    assert list(model.channel_names_in_) == names and model.sample_rate_hz_ == 20.0
    np.testing.assert_array_equal(model.column_order(names[::-1]), np.arange(len(names))[::-1])


def test_same_seed_same_model_and_bad_options(data):
    X, y, g, Xt, _ = data
    kw = dict(taus=TAUS, n_features=2, descriptor="windowed", readout="lr", random_state=4)
    a = CTTMPlusClassifier(FAST, **kw).fit(X, y, groups=g).predict_with_proba_taus(Xt, TAUS)
    b = CTTMPlusClassifier(FAST, **kw).fit(X, y, groups=g).predict_with_proba_taus(Xt, TAUS)
    np.testing.assert_array_equal(a[1], b[1])
    with pytest.raises(ConfigError, match="descriptor"):
        CTTMPlusClassifier(FAST, descriptor="magic").fit(X, y)
    with pytest.raises(ConfigError, match="selection"):
        CTTMPlusClassifier(FAST, selection="late").fit(X, y)
    model = CTTMPlusClassifier(FAST, **kw).fit(X, y)
    with pytest.raises(ConfigError, match="no model for τ = 0.5"):
        model.predict(Xt, tau=0.5)


def test_svm_search_scored_by_macro_f1():
    from sklearn.metrics import f1_score

    from cttm.models.svm import _macro_f1, fit_rbf_svm

    rng = np.random.default_rng(0)
    y = (rng.random(60) < 0.7).astype(int)
    give = rng.random(60) < 0.5
    assert _macro_f1(y, give) == pytest.approx(
        f1_score(y, give.astype(int), average="macro", labels=[0, 1], zero_division=0))
    X = rng.normal(size=(60, 4)) + y[:, None]
    _, record = fit_rbf_svm(X, y, scoring="macro_f1")
    assert 0 <= record["macro_f1_cv"] <= 1 and "f1_give_cv" not in record
    with pytest.raises(ConfigError, match="scoring"):
        fit_rbf_svm(X, y, scoring="auc")


def test_front_end_per_tau_is_the_one_that_encodes_that_tau(data):
    X, y, g, *_ = data
    model = CTTMPlusClassifier(FAST, taus=TAUS, selection="per-tau", n_features=2,
                               descriptor="input", readout="lr", random_state=0).fit(X, y, g)
    assert model.front_end(0.3) is model.fronts_[0] and model.front_end() is model.fronts_[1]
    with pytest.raises(ConfigError, match="no model for τ = 0.5"):
        model.front_end(0.5)
    one = CTTMPlusClassifier(FAST, taus=TAUS, n_features=2, descriptor="input", readout="lr",
                             random_state=0).fit(X, y, g)
    assert one.front_end(0.5) is one.fronts_[0]


# -- the SVM candidates' grid search -------------------------------------------------------
PATH_TAUS = (0.3, 0.6, 1.0)
PATH_KW = dict(taus=PATH_TAUS, n_features=(2, 3), descriptor=("nhnf", "windowed"),
               readout=("svm-macro", "lr"), random_state=0)


def _svm_tried(choice):
    return [t for t in choice["tried"] if t["readout"] != "lr"]


def test_default_search_is_the_svm_modules_default(data):
    from cttm.models.svm import PLUS_SEARCH

    X, y, *_ = data
    assert CTTMPlusClassifier().search == PLUS_SEARCH == "path"
    with pytest.raises(ConfigError, match="'search' parameter"):
        CTTMPlusClassifier(FAST, search="random").fit(X, y)


def test_exhaustive_search_scores_every_point_as_the_svm_modules_exhaustive_search(data):
    from cttm.models.svm import fit_rbf_svm

    X, y, g, *_ = data
    model = CTTMPlusClassifier(FAST, search="exhaustive", **PATH_KW).fit(X, y, groups=g)
    views = descriptor_views(model.fronts_[0], X, np.array(PATH_TAUS), ["nhnf", "windowed"])
    for t, choice in enumerate(model.choices_):
        assert choice["search"] == "exhaustive" and choice["tau"] == PATH_TAUS[t]
        for entry in _svm_tried(choice):
            assert entry["start"] is None and entry["points_scored"] == 16
            H = views[entry["descriptor"]][t]
            H = H[:, : entry["m"] * (H.shape[1] // 3)]
            # fit_rbf_svm's own default search: the one every τ ran before the option
            _, rec = fit_rbf_svm(H, y, g, scoring="macro_f1", random_state=0)
            assert (entry["C"], entry["gamma"], entry["score_cv"]) == \
                (rec["C"], rec["gamma"], rec["macro_f1_cv"])


@pytest.mark.parametrize("neighbourhood", [8, 4])
def test_path_starts_each_svm_candidate_from_its_own_choice_at_the_longer_tau(data,
                                                                              neighbourhood):
    from cttm.models.cttm_plus import fit_readout

    X, y, g, Xt, _ = data
    model = CTTMPlusClassifier(FAST, search="path", neighbourhood=neighbourhood,
                               **PATH_KW).fit(X, y, groups=g)
    views = descriptor_views(model.fronts_[0], X, np.array(PATH_TAUS), ["nhnf", "windowed"])
    longest = model.choices_[-1]
    assert all(e["start"] is None and e["points_scored"] == 16 for e in _svm_tried(longest))
    scored = 0
    for t in (1, 0):  # τ = 0.6 from τ = 1.0, then τ = 0.3 from τ = 0.6
        choice, before = model.choices_[t], model.choices_[t + 1]
        assert choice["search"] == "path" and choice["neighbourhood"] == neighbourhood
        previous = {(e["descriptor"], e["m"]): (e["C"], e["gamma"]) for e in _svm_tried(before)}
        for entry in _svm_tried(choice):
            start = previous[(entry["descriptor"], entry["m"])]
            assert entry["start"] == list(start)
            H = views[entry["descriptor"]][t]
            H = H[:, : entry["m"] * (H.shape[1] // 3)]
            _, rec = fit_readout(H, y, g, "svm-macro", search="path", start=start,
                                 neighbourhood=neighbourhood)
            assert (entry["C"], entry["gamma"], entry["score_cv"], entry["points_scored"]) == \
                (rec["C"], rec["gamma"], rec["score_cv"], rec["points_scored"])
            scored += entry["points_scored"]
    assert scored < 16 * 2 * len(_svm_tried(longest))  # the path scores fewer points
    labels, proba = model.predict_with_proba_taus(Xt, PATH_TAUS)
    assert labels.shape == (3, len(Xt)) and np.all(np.isfinite(proba))
