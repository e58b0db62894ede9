"""CTTM-joint: two front ends split at τ = 0.3, NHNF ⊕ prefix statistics, C by grouped
inner CV; no leakage, deterministic, persisted exactly."""

import copy
import json

import numpy as np
import pytest
from sklearn.linear_model import LogisticRegression
from sklearn.metrics import f1_score
from sklearn.model_selection import GroupKFold
from toy import bump_events

from cttm._prefix import prefix_length, truncate_events
from cttm.config import CTTMConfig, FeatureConfig, TrainingConfig
from cttm.evaluation import evaluate_early
from cttm.exceptions import ConfigError, DataError, ModelFileError, NotFittedError
from cttm.models import load_model, save_model
from cttm.models._modelfile import digest
from cttm.models.cttm_joint import EARLY_TAUS, JOINT_C_VALUES, CTTMJointClassifier
from cttm.models.cttm_plus import descriptor_views, fit_front_end
from cttm.models.prefix_lr import PrefixLogisticClassifier
from cttm.models.registry import method_info
from cttm.models.snn_bank import fit_snn_front_end

FAST = CTTMConfig(features=FeatureConfig(n_selected=3),
                  training=TrainingConfig(n_presentations=60))
TAUS = (0.1, 0.3, 0.5, 1.0)
B = FAST.descriptor.n_bins


@pytest.fixture(scope="module")
def data():
    """60 bump events of 5 subjects (both classes in each); subject 4 held out."""
    X, y, g = bump_events(seed=0, n=60, m=4, subjects=5)
    train = g != 4
    return ([x for x, t in zip(X, train, strict=True) if t], y[train], g[train],
            [x for x, t in zip(X, train, strict=True) if not t], y[~train])


@pytest.fixture(scope="module")
def fitted(data):
    X, y, g, *_ = data
    return CTTMJointClassifier(FAST, taus=TAUS, random_state=0).fit(X, y, groups=g)


def _bank_arrays(model):
    return model.model_state()[1]


def test_registry_row():
    info = method_info("cttm-joint")
    assert (info.role, info.in_demo, info.saveable) == ("variant", False, True)
    assert info.estimator == "cttm.models.cttm_joint:CTTMJointClassifier"


def test_a_prefix_prediction_ignores_the_samples_after_its_cut(fitted, data):
    *_, Xt, _ = data
    labels, proba = fitted.predict_with_proba_taus(Xt, TAUS)
    rng = np.random.default_rng(1)
    for t, tau in enumerate(TAUS[:-1]):
        changed = []
        for x in Xt:
            z = x.copy()
            cut = prefix_length(x.shape[0], tau)
            z[cut:] = rng.normal(scale=5.0, size=z[cut:].shape)
            changed.append(z)
        lab2, pro2 = fitted.predict_with_proba_taus(changed, TAUS)
        # this τ and every shorter one: bit for bit the same
        np.testing.assert_array_equal(pro2[: t + 1], proba[: t + 1])
        np.testing.assert_array_equal(lab2[: t + 1], labels[: t + 1])
        # the whole event did change, so the full observation sees it
        assert not np.array_equal(pro2[-1], proba[-1])
    # cutting the prefixes first gives the same numbers (the contract's one path)
    for t, tau in enumerate(TAUS):
        np.testing.assert_array_equal(fitted.predict_proba(truncate_events(Xt, tau), tau=tau),
                                      proba[t])


def test_the_fit_sees_the_training_subjects_only(data):
    """Changing the held-out subject's events changes its predictions and nothing fitted."""
    X, y, g, Xt, yt = data
    events, labels = X + Xt, np.concatenate([y, yt])
    groups = np.concatenate([g, np.full(len(Xt), 4)])
    split = [(np.arange(len(X)), np.arange(len(X), len(events)))]
    rng = np.random.default_rng(2)
    other = X + [x + rng.normal(scale=2.0, size=x.shape) for x in Xt]
    runs = [evaluate_early(CTTMJointClassifier(FAST, taus=TAUS, random_state=0), ev, labels,
                           groups, taus=TAUS, splits=split, keep_estimators="all")
            for ev in (events, other)]
    a, b = (r.folds[0] for r in runs)
    state_a, state_b = a.estimator.model_state(), b.estimator.model_state()
    assert json.dumps(state_a[0], sort_keys=True) == json.dumps(state_b[0], sort_keys=True)
    assert state_a[1].keys() == state_b[1].keys()
    for name in state_a[1]:
        np.testing.assert_array_equal(state_a[1][name], state_b[1][name], err_msg=name)
    assert a.info == b.info and a.early_threshold == b.early_threshold
    assert not np.array_equal(a.proba, b.proba)


def test_same_seed_same_numbers(data, fitted):
    X, y, g, Xt, _ = data
    again = CTTMJointClassifier(FAST, taus=TAUS, random_state=0).fit(X, y, groups=g)
    np.testing.assert_array_equal(again.predict_with_proba_taus(Xt, TAUS)[1],
                                  fitted.predict_with_proba_taus(Xt, TAUS)[1])
    for name, value in _bank_arrays(fitted).items():
        np.testing.assert_array_equal(_bank_arrays(again)[name], value, err_msg=name)
    other = CTTMJointClassifier(FAST, taus=TAUS, random_state=1).fit(X, y, groups=g)
    assert not np.array_equal(_bank_arrays(other)["paper/bank/level_neurons0"],
                              _bank_arrays(fitted)["paper/bank/level_neurons0"])


def test_the_early_front_end_serves_tau_up_to_0_3_and_the_papers_the_rest(data, fitted):
    X, y, g, Xt, _ = data
    assert EARLY_TAUS == (0.1, 0.2, 0.3)
    assert [c["front"] for c in fitted.choices_] == ["early", "early", "paper", "paper"]
    assert fitted.front_end(0.1) is fitted.early_front_
    assert fitted.front_end(0.3) is fitted.early_front_
    assert fitted.front_end(0.5) is fitted.paper_front_ and fitted.front_end() is \
        fitted.paper_front_
    # The early front end is CTTM+'s χ² on the training prefixes at τ = 0.1, 0.2, 0.3
    # pooled; the paper's is CTTM's own front end (same seed: same networks).
    early = fit_front_end(X, y, FAST, n_features=3, selection_taus=np.array(EARLY_TAUS),
                          random_state=0)
    assert fitted.early_front_.extractor.selected_names_ == early.extractor.selected_names_
    assert fitted.early_front_.extractor.mean_.tobytes() == early.extractor.mean_.tobytes()
    extractor, _, bank = fit_snn_front_end(X, y, FAST, random_state=0)
    assert fitted.paper_front_.extractor.selected_names_ == extractor.selected_names_
    for mine, cttm in zip(fitted.paper_front_.bank.networks, bank.networks, strict=True):
        np.testing.assert_array_equal(mine.to_arrays()["weights"], cttm.to_arrays()["weights"])
    assert fitted.early_front_.extractor.selected_names_ != extractor.selected_names_ or \
        fitted.early_front_.extractor.mean_.tobytes() != extractor.mean_.tobytes()
    # Replacing the early front end changes the predictions at τ ≤ 0.3 and no other.
    proba = fitted.predict_with_proba_taus(Xt, TAUS)[1]
    swapped = copy.copy(fitted)
    swapped.early_front_ = fitted.paper_front_
    _, proba2 = swapped.predict_with_proba_taus(Xt, TAUS)
    np.testing.assert_array_equal(proba2[2:], proba[2:])
    assert not np.array_equal(proba2[0], proba[0]) and not np.array_equal(proba2[1], proba[1])
    # With the switch at 0.5, τ = 0.5 moves to the early front end.
    later = CTTMJointClassifier(FAST, taus=TAUS, early_taus=(0.3, 0.5), random_state=0).fit(
        X, y, groups=g)
    assert [c["front"] for c in later.choices_] == ["early", "early", "early", "paper"]


def test_the_descriptor_is_nhnf_then_prefix_statistics_each_z_scored_on_training(data,
                                                                                 fitted):
    X, y, _, Xt, _ = data
    M = X[0].shape[1]
    H = fitted.joint_descriptors(X, TAUS)
    assert H.shape == (len(TAUS), len(X), 3 * B + 4 * M)
    stats = PrefixLogisticClassifier(taus=TAUS).fit(X, y)
    # the statistics' channels are smoothed and z-scored with prefix-lr's training fit
    assert fitted.statistics_extractor_.mean_.tobytes() == \
        stats.feature_extractor_.mean_.tobytes()
    for t, tau in enumerate(TAUS):
        front = fitted.early_front_ if tau <= 0.3 else fitted.paper_front_
        nhnf = descriptor_views(front, X, np.array([tau]), ["nhnf"])["nhnf"][0]
        np.testing.assert_array_equal(H[t, :, : 3 * B], nhnf)
        np.testing.assert_allclose(H[t, :, 3 * B:],
                                   stats.transform_statistics(truncate_events(X, tau)),
                                   rtol=0, atol=1e-12)
        # the readout's z-score: the training events' column means and deviations
        state = fitted.readouts_[t]
        scale = H[t].std(axis=0)
        scale[scale == 0] = 1.0
        np.testing.assert_allclose(state.mean, H[t].mean(axis=0), rtol=0, atol=1e-12)
        np.testing.assert_allclose(state.scale, scale, rtol=0, atol=1e-12)
    # held-out events are z-scored with the training numbers, not their own
    Ht = fitted.joint_descriptors(Xt, (1.0,))[0]
    decision = ((Ht - fitted.readouts_[-1].mean) / fitted.readouts_[-1].scale
                ) @ fitted.readouts_[-1].coef[0] + fitted.readouts_[-1].intercept
    np.testing.assert_allclose(fitted.predict_proba(Xt)[:, 1], 1 / (1 + np.exp(-decision)),
                               rtol=0, atol=1e-12)


def test_c_is_chosen_by_grouped_inner_cv_among_four_values(data, fitted):
    X, y, g, *_ = data
    assert JOINT_C_VALUES == (0.01, 0.1, 1.0, 10.0)
    H = fitted.joint_descriptors(X, TAUS)
    folds = list(GroupKFold(n_splits=4).split(X, y, g))  # 4 training subjects, 5 folds asked
    for t, choice in enumerate(fitted.choices_):
        Z = (H[t] - fitted.readouts_[t].mean) / fitted.readouts_[t].scale
        scores = []
        for C in JOINT_C_VALUES:
            fold = []
            for tr, te in folds:
                lr = LogisticRegression(C=C, class_weight="balanced", max_iter=2000)
                pred = lr.fit(Z[tr], y[tr]).predict(Z[te])
                fold.append(f1_score(y[te], pred, average="macro", labels=[0, 1],
                                     zero_division=0))
            scores.append(np.mean(fold))
        np.testing.assert_allclose(choice["scores_cv"], scores, rtol=0, atol=1e-12)
        assert choice["C"] == JOINT_C_VALUES[int(np.argmax(scores))]
        refit = LogisticRegression(C=choice["C"], class_weight="balanced", max_iter=2000)
        np.testing.assert_allclose(fitted.readouts_[t].coef[0], refit.fit(Z, y).coef_[0],
                                   rtol=0, atol=1e-12)
    # the chosen C's out-of-fold predictions are the model's inner validation
    index, labels, proba = fitted.inner_predictions(X, y, g, TAUS)
    assert index.size == len(X) and labels.shape == (len(TAUS), len(X))
    assert proba.shape == (len(TAUS), len(X), 2)


def test_model_file_round_trip_and_forged_choices(tmp_path, data):
    X, y, g, Xt, _ = data
    names = [f"c{i}" for i in range(X[0].shape[1])]
    model = CTTMJointClassifier(FAST, taus=TAUS, channel_names=names, sample_rate_hz=20.0,
                                random_state=0).fit(X, y, groups=g)
    path = save_model(model, tmp_path / "m.cttm.npz")
    loaded = load_model(path)
    assert type(loaded) is CTTMJointClassifier and loaded.choices_ == model.choices_
    a, b = model.predict_with_proba_taus(Xt, TAUS), loaded.predict_with_proba_taus(Xt, TAUS)
    np.testing.assert_array_equal(a[0], b[0])
    np.testing.assert_array_equal(a[1], b[1])
    assert list(loaded.channel_names_in_) == names and loaded.sample_rate_hz_ == 20.0

    with np.load(path, allow_pickle=False) as archive:
        arrays = {k: archive[k] for k in archive.files}
    header = json.loads(str(arrays.pop("__header__")))

    def forged(edit, name):
        h = json.loads(json.dumps(header))
        edit(h)
        h["sha256"] = digest(h, arrays)
        out = tmp_path / name
        np.savez_compressed(out, __header__=np.array(json.dumps(h)), **arrays)
        return out

    key = "fitted"  # the header's section of `model_state`'s meta

    def bad_c(h):
        h[key]["choices"][0]["C"] = 5.0

    def bad_front(h):
        h[key]["choices"][3]["front"] = "early"

    def bad_early(h):
        h["params"]["early_taus"] = [0.1, 0.2]

    for edit, match in ((bad_c, "C 5.0"), (bad_front, "front end 'early'"),
                        (bad_early, "early τ")):
        with pytest.raises(ModelFileError, match=match):
            load_model(forged(edit, f"{edit.__name__}.cttm.npz"))


def test_bad_parameters_and_inputs_are_clear_errors(data, fitted):
    X, y, g, Xt, _ = data
    with pytest.raises(ConfigError, match="'early_taus' parameter"):
        CTTMJointClassifier(FAST, early_taus=(0.3, 0.1)).fit(X, y, g)
    with pytest.raises(ConfigError, match=r"taus must be numbers in \(0, 1\]"):
        CTTMJointClassifier(FAST, taus=(0.0, 1.0)).fit(X, y, g)
    with pytest.raises(ConfigError, match="'config' parameter"):
        CTTMJointClassifier(config="paper").fit(X, y, g)
    with pytest.raises(DataError, match="both classes"):
        CTTMJointClassifier(FAST, taus=(1.0,)).fit(X, np.zeros_like(y), g)
    with pytest.raises(DataError, match="one entry per event"):
        CTTMJointClassifier(FAST, taus=(1.0,)).fit(X, y, g[:-1])
    with pytest.raises(NotFittedError):
        CTTMJointClassifier(FAST).predict(Xt)
    with pytest.raises(ConfigError, match="no model for τ = 0.7"):
        fitted.predict(Xt, tau=0.7)
    with pytest.raises(DataError, match="channels"):
        fitted.predict([x[:, :2] for x in Xt])


def test_the_model_card_lists_the_encodings_of_each_taus_front_end(fitted):
    from cttm.deploy import _selected

    rows = _selected(fitted)
    assert [r["tau"] for r in rows] == [t for t in TAUS for _ in range(3)]
    assert [r["name"] for r in rows[:3]] == list(fitted.early_front_.extractor.selected_names_)
    assert [r["name"] for r in rows[-3:]] == list(fitted.paper_front_.extractor.selected_names_)
