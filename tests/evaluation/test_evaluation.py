"""Metrics by hand, the early-decision policy, and the LOSO runner's protocol."""

from typing import ClassVar

import numpy as np
import pytest
from sklearn.base import BaseEstimator, ClassifierMixin
from sklearn.linear_model import LogisticRegression

from cttm.evaluation import (
    all_give_f1,
    build_results,
    choose_early_threshold,
    classification_metrics,
    early_decision_sweep,
    early_decisions,
    evaluate_early,
    harmonic_mean_accuracy_earliness,
    strip_timing,
)
from cttm.exceptions import ConfigError, DataError
from cttm.models import EarlyPredictionMixin
from cttm.models._contract import INNER_FOLDS


def test_classification_metrics_by_hand():
    y = np.array([1, 1, 1, 0, 0, 0, 0, 0])
    p = np.array([1, 1, 0, 1, 0, 0, 0, 0])
    m = classification_metrics(y, p)
    # tp = 2, fp = 1, fn = 1: precision = recall = F1 = 2/3
    assert m["f1_give"] == pytest.approx(2 / 3)
    assert m["precision"] == pytest.approx(2 / 3) and m["recall"] == pytest.approx(2 / 3)
    assert m["confusion"] == [[4, 1], [1, 2]]
    # keep: precision 4/5, recall 4/5 → F1 0.8; macro = (0.8 + 2/3) / 2
    assert m["macro_f1"] == pytest.approx((0.8 + 2 / 3) / 2)
    assert m["balanced_accuracy"] == pytest.approx((2 / 3 + 4 / 5) / 2)
    assert all_give_f1(y) == pytest.approx(2 * (3 / 8) / (1 + 3 / 8))


def test_early_decision_at_first_confident_tau():
    taus = [0.1, 0.5, 1.0]
    proba = np.array([
        [[0.6, 0.4], [0.1, 0.9], [0.5, 0.5]],   # τ = 0.1
        [[0.2, 0.8], [0.3, 0.7], [0.55, 0.45]],  # τ = 0.5
        [[0.3, 0.7], [0.9, 0.1], [0.6, 0.4]],   # τ = 1.0
    ])
    decision, when = early_decisions(proba, taus, threshold=0.8)
    assert decision.tolist() == [1, 1, 0]
    assert when.tolist() == [0.5, 0.1, 1.0]
    rows = early_decision_sweep(np.array([1, 1, 0]), proba, taus, thresholds=[0.8])
    assert rows[0]["accuracy"] == 1.0
    assert rows[0]["earliness"] == pytest.approx((0.5 + 0.1 + 1.0) / 3)
    assert rows[0]["harmonic_mean"] == pytest.approx(
        harmonic_mean_accuracy_earliness(1.0, (0.5 + 0.1 + 1.0) / 3))
    assert harmonic_mean_accuracy_earliness(1.0, 0.0) == 1.0
    # with the estimator's own labels, the decision is its label at the decision point
    labels = np.array([[0, 0, 1], [0, 0, 1], [0, 0, 1]])
    decision, when = early_decisions(proba, taus, threshold=0.8, labels=labels)
    assert decision.tolist() == [0, 0, 1] and when.tolist() == [0.5, 0.1, 1.0]


class PrefixMeanLR(EarlyPredictionMixin, ClassifierMixin, BaseEstimator):
    """A tiny τ-agnostic classifier under the early-prediction contract that records
    every event it is shown."""

    seen_fit: ClassVar[list] = []
    seen_predict: ClassVar[list] = []

    def __init__(self, C=1.0):
        self.C = C

    def fit(self, X, y, groups=None):
        PrefixMeanLR.seen_fit.append({tuple(np.round(x[0], 12)) for x in X})
        self.lr_ = LogisticRegression(C=self.C).fit(np.array([x.mean(0) for x in X]), y)
        self._record_input(X, None, None)
        return self

    def _predict_tau(self, X, tau):
        PrefixMeanLR.seen_predict.append([len(x) for x in X])
        means = np.array([x.mean(0) for x in X])
        return self.lr_.predict(means), self.lr_.predict_proba(means)


def toy(n_subjects=4, per=20, seed=0):
    rng = np.random.default_rng(seed)
    X, y, g = [], [], []
    for s in range(n_subjects):
        for i in range(per):
            label = i % 2
            L = int(rng.integers(10, 20))
            x = rng.normal(size=(L, 2))
            # the class shows only in the second half of the event
            x[L // 2:, 0] += 3.0 * label
            X.append(x)
            y.append(label)
            g.append(f"S{s}")
    return X, np.array(y), np.array(g)


def test_runner_fits_on_training_subjects_only_and_predicts_prefixes():
    X, y, g = toy()
    PrefixMeanLR.seen_fit.clear()
    PrefixMeanLR.seen_predict.clear()
    ev = evaluate_early(PrefixMeanLR(), X, y, g, taus=[0.2, 1.0], method="lr")
    assert len(ev.folds) == 4
    # per fold: the outer fit on the 3 training subjects, then the 3 inner refits of the
    # nested early-decision validation, each on 2 of them
    fits_per_fold = 1 + INNER_FOLDS
    assert len(PrefixMeanLR.seen_fit) == 4 * fits_per_fold
    for k, fold in enumerate(ev.folds):
        test_keys = {tuple(np.round(X[i][0], 12)) for i in fold.test_index}
        seen = PrefixMeanLR.seen_fit[k * fits_per_fold:(k + 1) * fits_per_fold]
        assert all(not (s & test_keys) for s in seen), "a test subject's event reached fit"
        assert [len(s) for s in seen] == [60, 40, 40, 40]
    # each fold predicts at τ = 0.2 then τ = 1.0, on truncated events, and sees each
    # event once per τ (labels and probabilities come from one call)
    lengths = np.array([len(x) for x in X])
    first = ev.folds[0]
    cut = [max(1, int(np.ceil(0.2 * n - 1e-9))) for n in lengths[first.test_index]]
    assert PrefixMeanLR.seen_predict[0] == cut
    assert PrefixMeanLR.seen_predict[1] == lengths[first.test_index].tolist()
    # 2 τ for the held-out subject and for each inner fold's held-out part
    assert len(PrefixMeanLR.seen_predict) == 2 * len(ev.folds) * fits_per_fold
    rows = ev.per_tau()
    # the class lives in the second half: τ = 1 beats τ = 0.2 and the all-give floor
    assert rows[1]["f1_give"] > rows[0]["f1_give"]
    assert rows[1]["f1_give"] > all_give_f1(y) + 0.1
    assert 0 <= rows[0]["f1_give_fold_sd"] <= 1


def test_runner_is_deterministic_and_builds_the_schema():
    X, y, g = toy(n_subjects=3)
    a = evaluate_early(PrefixMeanLR(), X, y, g, taus=[0.5, 1.0], method="lr")
    b = evaluate_early(PrefixMeanLR(), X, y, g, taus=[0.5, 1.0], method="lr", n_jobs=2)
    ra = build_results(dataset={"name": "toy"}, evaluations={"lr": a}, config={}, seed=0,
                       seconds={"total": 1.0})
    rb = build_results(dataset={"name": "toy"}, evaluations={"lr": b}, config={}, seed=0,
                       seconds={"total": 2.0})
    assert strip_timing(ra) == strip_timing(rb)
    block = ra["methods"]["lr"]
    for key in ("f1_give", "f1_give_fold_mean", "f1_give_fold_sd", "macro_f1",
                "balanced_accuracy", "precision", "recall"):
        assert len(block[key]) == 2
    assert ra["taus"] == [0.5, 1.0] and "lr" in ra["early_decision"]


def test_runner_refuses_an_estimator_without_the_contract():
    class Plain(ClassifierMixin, BaseEstimator):
        def fit(self, X, y, groups=None):
            self.classes_ = np.array([0, 1])
            return self

        def set_progress_hook(self, hook):
            pass

        def fold_info(self):
            return {}

    X, y, g = toy(n_subjects=2)
    with pytest.raises(ConfigError, match="predict_with_proba_taus.*EarlyPredictionMixin"):
        evaluate_early(Plain(), X, y, g, taus=[1.0])


def test_runner_needs_two_groups():
    X, y, g = toy(n_subjects=1)
    with pytest.raises(DataError, match="at least 2 subjects"):
        evaluate_early(PrefixMeanLR(), X, y, g)


def test_runner_uses_given_splits_and_rejects_overlap():
    X, y, g = toy(n_subjects=3)
    train, test = np.arange(0, 40), np.arange(40, 60)
    ev = evaluate_early(PrefixMeanLR(), X, y, g, taus=[1.0], splits=[(train, test)])
    assert len(ev.folds) == 1
    np.testing.assert_array_equal(ev.folds[0].test_index, test)
    pred, _ = ev.pooled_predictions()
    assert np.all(pred[0, :40] == -1) and np.all(pred[0, 40:] >= 0)
    # metrics and the all-give floor use the tested events only
    row = ev.per_tau()[0]
    assert sum(map(sum, row["confusion"])) == 20
    assert ev.to_dict()["all_give_f1"] == pytest.approx(all_give_f1(y[test]))
    with pytest.raises(DataError, match="tests on events it also trains on"):
        evaluate_early(PrefixMeanLR(), X, y, g, taus=[1.0], splits=[(train, train[:5])])


def test_choose_early_threshold_takes_the_best_harmonic_mean():
    taus = [0.5, 1.0]
    # confident and right early for both events at threshold ≤ 0.8, wrong early at 0.6
    proba = np.array([[[0.2, 0.8], [0.8, 0.2]], [[0.1, 0.9], [0.9, 0.1]]])
    y = np.array([1, 0])
    rows = early_decision_sweep(y, proba, taus, thresholds=[0.7, 0.85])
    assert rows[0]["harmonic_mean"] > rows[1]["harmonic_mean"]
    assert choose_early_threshold(y, proba, taus, thresholds=[0.7, 0.85]) == 0.7
    # ties go to the lowest threshold
    assert choose_early_threshold(y, proba, taus, thresholds=[0.55, 0.6]) == 0.55


def test_nested_early_threshold_never_sees_the_held_out_subject():
    X, y, g = toy(n_subjects=4)
    base = evaluate_early(PrefixMeanLR(), X, y, g, taus=[0.3, 0.6, 1.0])
    # scramble the labels of subject S0: only the fold that tests S0 trains without S0,
    # so its threshold must not move, while the scored decisions of S0 do change
    y2 = y.copy()
    s0 = np.flatnonzero(g == "S0")
    y2[s0] = 1 - y2[s0]
    other = evaluate_early(PrefixMeanLR(), X, y2, g, taus=[0.3, 0.6, 1.0])
    fold = next(i for i, f in enumerate(base.folds) if f.group == "S0")
    assert base.folds[fold].early_threshold == other.folds[fold].early_threshold
    assert base.folds[fold].n_inner == len(X) - s0.size  # every training event, refitted
    nested = base.nested_early_decision()
    assert len(nested["thresholds"]) == 4 and 0 <= nested["accuracy"] <= 1
    # the decisions are the per-fold threshold applied to that fold's own predictions
    for f in base.folds:
        label, when = early_decisions(f.proba, base.taus, f.early_threshold, labels=f.pred)
        np.testing.assert_array_equal(label, f.early_label)
        np.testing.assert_array_equal(when, f.early_tau)
    results = build_results(dataset={"name": "toy"}, evaluations={"lr": base}, config={},
                            seed=0, seconds={}, n_boot=1000)
    block = results["early_decision_nested"]["lr"]
    assert block["accuracy"] == nested["accuracy"] and len(block["ci"]["accuracy"]) == 2


class FailsOnOneTrainingSet(PrefixMeanLR):
    """Fits unless its training subjects are exactly `fails_on` (one outer fold's)."""

    def __init__(self, C=1.0, fails_on=("S0", "S1", "S3"), error=DataError):
        self.C = C
        self.fails_on = fails_on
        self.error = error

    def fit(self, X, y, groups=None):
        if groups is not None and set(groups) == set(self.fails_on):
            raise self.error("Event 3 has a NaN at sample 0, channel 'x'.")
        return super().fit(X, y, groups)


@pytest.mark.parametrize("error", [DataError, ConfigError])
def test_a_failing_fold_names_the_fold_its_held_out_subject_and_the_method(error):
    X, y, g = toy(n_subjects=4)
    with pytest.raises(error) as info:
        evaluate_early(FailsOnOneTrainingSet(error=error), X, y, g, taus=[1.0], method="toy")
    # the type and message are the original's, behind where it happened
    assert type(info.value) is error
    assert str(info.value) == ("Outer fold 2 (held-out subject 'S2') of method 'toy': "
                               "Event 3 has a NaN at sample 0, channel 'x'.")
    assert type(info.value.__cause__) is error
    with pytest.raises(DataError, match=r"^Outer fold 0 \(held-out subjects 'S0', 'S1'\) of "
                                        r"method 'FailsOnOneTrainingSet': Event 3"):
        evaluate_early(FailsOnOneTrainingSet(fails_on=("S2", "S3")), X, y, g, taus=[1.0],
                       splits=[(np.flatnonzero(g >= "S2"), np.flatnonzero(g < "S2"))])


class PrefixMeanLRTaus(PrefixMeanLR):
    """The same with a `taus` parameter, which the runners set to the evaluation's τ."""

    def __init__(self, C=1.0, taus=(1.0,)):
        super().__init__(C)
        self.taus = taus


@pytest.mark.parametrize("n_jobs", [1, 2])
def test_evaluate_many_equals_one_evaluate_early_per_task(n_jobs):
    # Every (task, fold) in one pool gives each task exactly its own evaluation, in task
    # order, whatever the pool's size; the seconds are those of each task's last fold.
    from cttm.evaluation import EvaluationTask, evaluate_many

    X, y, g = toy(n_subjects=3)
    tasks = [EvaluationTask("strong", PrefixMeanLR(C=1.0)),
             EvaluationTask("weak", PrefixMeanLRTaus(C=1e-3), keep_estimators="last"),
             EvaluationTask("strong-again", PrefixMeanLR(C=1.0), keep_estimators="all")]
    calls = []
    evs, seconds = evaluate_many(tasks, X, y, g, taus=[0.5, 1.0], n_jobs=n_jobs,
                                 progress=lambda i, d, t: calls.append((i, d, t)))
    assert [ev.method for ev in evs] == ["strong", "weak", "strong-again"]
    assert calls == [(i, d, 3) for i in range(3) for d in (1, 2, 3)]
    assert len(seconds) == 3 and 0 < seconds[0] <= seconds[1] <= seconds[2]
    for task, ev in zip(tasks, evs, strict=True):
        alone = evaluate_early(task.estimator, X, y, g, taus=[0.5, 1.0], method=task.method,
                               keep_estimators=task.keep_estimators)
        got = build_results(dataset={}, evaluations={task.method: ev}, config={}, seed=0,
                            seconds={})
        ref = build_results(dataset={}, evaluations={task.method: alone}, config={}, seed=0,
                            seconds={})
        assert strip_timing(got) == strip_timing(ref)
        assert [f.estimator is not None for f in ev.folds] == [
            f.estimator is not None for f in alone.folds]
    # the τ of the evaluation reached the estimator with a `taus` parameter
    assert evs[1].folds[-1].estimator.taus == (0.5, 1.0)
    assert evs[0].y is evs[1].y  # one checked copy of the inputs serves every task
    # the tasks differ, so a mix-up of their folds would show
    assert not np.allclose(evs[0].pooled_predictions()[1], evs[1].pooled_predictions()[1])


def test_evaluate_many_checks_before_any_fold_runs():
    from cttm.evaluation import EvaluationTask, evaluate_many

    X, y, g = toy(n_subjects=3)
    PrefixMeanLR.seen_fit.clear()
    with pytest.raises(ConfigError, match="keep_estimators"):
        evaluate_many([EvaluationTask("a", PrefixMeanLR()),
                       EvaluationTask("b", PrefixMeanLR(), keep_estimators="some")],
                      X, y, g, taus=[1.0])
    with pytest.raises(DataError, match="at least 2 subjects"):
        evaluate_many([EvaluationTask("a", PrefixMeanLR())], X, y, np.zeros(len(y)))
    assert PrefixMeanLR.seen_fit == []


class RecordsBLASThreads(PrefixMeanLR):
    """Records how many threads BLAS may use while it is fitted."""

    blas_threads: ClassVar[list] = []

    def fit(self, X, y, groups=None):
        from threadpoolctl import threadpool_info

        RecordsBLASThreads.blas_threads.append(
            [p["num_threads"] for p in threadpool_info() if p["user_api"] == "blas"])
        return super().fit(X, y, groups)


def test_folds_run_with_single_threaded_blas_and_the_limit_is_lifted_after():
    from threadpoolctl import threadpool_info, threadpool_limits

    X, y, g = toy(n_subjects=3)
    RecordsBLASThreads.blas_threads.clear()
    with threadpool_limits(limits=2, user_api="blas"):  # as a 2-core machine starts
        before = [p["num_threads"] for p in threadpool_info() if p["user_api"] == "blas"]
        evaluate_early(RecordsBLASThreads(), X, y, g, taus=[1.0], n_jobs=1)
        after = [p["num_threads"] for p in threadpool_info() if p["user_api"] == "blas"]
    assert before and all(n == 2 for n in before) and after == before
    # every outer fit and every inner refit of the nested validation (2 training
    # subjects per fold: 2 inner folds)
    assert len(RecordsBLASThreads.blas_threads) == 3 * (1 + 2)
    assert all(threads and all(n == 1 for n in threads)
               for threads in RecordsBLASThreads.blas_threads)
