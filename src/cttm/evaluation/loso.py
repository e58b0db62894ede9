"""Leave-one-subject-out early evaluation of any scikit-learn-style classifier (§V-C).

For every outer fold (one held-out subject) the estimator is cloned and fitted on the
other subjects' *full* events only — every fitted step (normalisation, feature selection,
STDP weights, SVM) therefore sees training subjects alone — and then predicts the held-out
subject's partial observations X^τ for every τ through the one early-prediction contract
(`cttm.models.EarlyPredictionMixin`): `predict_with_proba_taus(X, taus)` → labels
(n_taus, n) and probabilities (n_taus, n, 2). The estimator cuts the prefixes itself (CTTM
reuses the shared prefix of each response), and its labels come from its own decision
rule (an SVM's sign, say), never re-derived from probabilities here.

An estimator with a `taus` parameter is given the evaluation's taus before fitting.
Folds run through joblib with no hard-coded backend, so
`joblib.parallel_config(backend="dask")` spreads them over a cluster.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from joblib import Parallel, delayed
from sklearn.base import clone
from sklearn.model_selection import LeaveOneGroupOut

from cttm._parallel import single_thread_blas
from cttm._validation import check_events, check_groups, check_labels, check_taus
from cttm.evaluation.cluster import run_pieces
from cttm.evaluation.metrics import (
    all_give_f1,
    choose_early_threshold,
    classification_metrics,
    early_decision_sweep,
    early_decisions,
    harmonic_mean_accuracy_earliness,
)
from cttm.exceptions import ConfigError, CTTMError, DataError

__all__ = ["EarlyEvaluation", "EvaluationTask", "FoldOutput", "evaluate_early",
           "evaluate_many", "predict_all_taus"]


@dataclass
class FoldOutput:
    """What one outer fold produced."""

    group: Any
    test_index: np.ndarray
    pred: np.ndarray  # (n_taus, n_test) int
    proba: np.ndarray  # (n_taus, n_test, 2)
    fit_seconds: float
    predict_seconds: float
    info: dict[str, Any] = field(default_factory=dict)
    # The nested early decision: a threshold chosen on the training subjects' own
    # out-of-sample predictions, applied unchanged to this fold's held-out events.
    early_threshold: float = float("nan")
    early_label: np.ndarray | None = None  # (n_test,) decided label
    early_tau: np.ndarray | None = None  # (n_test,) τ of decision
    n_inner: int = 0  # training events the threshold was chosen on
    validation_seconds: float = 0.0
    # An early classifier's own stopping decisions (TEASER, tslearn's NonMyopic), where the
    # estimator offers `own_early_decisions`: label and τ of decision of each test event.
    own_label: np.ndarray | None = None
    own_tau: np.ndarray | None = None
    estimator: Any = None  # the fitted fold estimator, kept only when asked for


@dataclass
class EarlyEvaluation:
    """Per-fold predictions of one method at every τ, and the metrics made from them."""

    method: str
    taus: np.ndarray
    y: np.ndarray
    groups: np.ndarray
    folds: list[FoldOutput]

    def pooled_predictions(self) -> tuple[np.ndarray, np.ndarray]:
        """Predictions (n_taus, n) and probabilities (n_taus, n, 2) in event order.

        Events no fold tested (possible with given splits) hold −1 and NaN.
        """
        n = self.y.shape[0]
        pred = np.full((self.taus.size, n), -1, dtype=np.int64)
        proba = np.full((self.taus.size, n, 2), np.nan)
        for f in self.folds:
            pred[:, f.test_index] = f.pred
            proba[:, f.test_index] = f.proba
        return pred, proba

    def per_tau(self) -> list[dict[str, Any]]:
        """Pooled metrics per τ plus the mean and sd over folds of F1(give)."""
        pred, _ = self.pooled_predictions()
        tested = self.tested_index()
        rows = []
        for t, tau in enumerate(self.taus):
            row: dict[str, Any] = {"tau": float(tau),
                                   **classification_metrics(self.y[tested], pred[t, tested])}
            fold_f1 = [classification_metrics(self.y[f.test_index], f.pred[t])["f1_give"]
                       for f in self.folds]
            row["f1_give_fold_mean"] = float(np.mean(fold_f1))
            row["f1_give_fold_sd"] = float(np.std(fold_f1, ddof=1)) if len(fold_f1) > 1 else 0.0
            rows.append(row)
        return rows

    def tested_index(self) -> np.ndarray:
        """Events some fold tested (all of them under leave-one-group-out), sorted."""
        return np.unique(np.concatenate([f.test_index for f in self.folds]))

    def early_decision(self) -> list[dict[str, float]]:
        """The threshold sweep on the pooled *test* predictions: a curve to read, not a
        choice (picking its best row would choose on the scored events; see
        `nested_early_decision`)."""
        pred, proba = self.pooled_predictions()
        tested = self.tested_index()
        return early_decision_sweep(self.y[tested], proba[:, tested], self.taus,
                                    labels=pred[:, tested])

    def nested_early_decisions(self) -> tuple[np.ndarray, np.ndarray]:
        """Decided label and τ of decision of every tested event (event order of
        `tested_index`), each fold with the threshold chosen on its training subjects."""
        if any(f.early_label is None or f.early_tau is None for f in self.folds):
            raise DataError("This evaluation has no nested early decisions.")
        return self._pooled_decisions([(f.early_label, f.early_tau) for f in self.folds])

    def _pooled_decisions(self, per_fold: list[tuple[Any, Any]]) -> tuple[np.ndarray,
                                                                           np.ndarray]:
        """Each fold's (labels, τ of decision) of its test events, in `tested_index` order."""
        n = self.y.shape[0]
        label = np.full(n, -1, dtype=np.int64)
        when = np.full(n, np.nan)
        for f, (fold_label, fold_tau) in zip(self.folds, per_fold, strict=True):
            label[f.test_index], when[f.test_index] = fold_label, fold_tau
        tested = self.tested_index()
        return label[tested], when[tested]

    def _decision_scores(self, label: np.ndarray, when: np.ndarray) -> dict[str, float]:
        """Accuracy, F1(give), earliness (mean τ of decision) and their harmonic mean."""
        y = self.y[self.tested_index()]
        acc = float(np.mean(label == y))
        earliness = float(np.mean(when))
        return {"accuracy": acc, "f1_give": classification_metrics(y, label)["f1_give"],
                "earliness": earliness,
                "harmonic_mean": harmonic_mean_accuracy_earliness(acc, earliness)}

    def nested_early_decision(self) -> dict[str, Any]:
        """Accuracy, F1(give), earliness and HM of the nested early decisions, pooled."""
        return {
            **self._decision_scores(*self.nested_early_decisions()),
            "thresholds": [float(f.early_threshold) for f in self.folds],
            "n_inner": [int(f.n_inner) for f in self.folds],
            "rule": "per outer fold: the threshold with the best HM on the training "
                    "subjects' out-of-sample predictions (the method's inner validation), "
                    "applied to the held-out subject",
        }

    def has_own_decisions(self) -> bool:
        """Whether the method decided itself when to stop (`own_early_decisions`)."""
        return bool(self.folds) and all(f.own_label is not None for f in self.folds)

    def own_early_decisions(self) -> tuple[np.ndarray, np.ndarray]:
        """The method's own decided label and τ of decision of every tested event (event
        order of `tested_index`)."""
        if not self.has_own_decisions():
            raise DataError(f"Method '{self.method}' makes no early decisions of its own.")
        return self._pooled_decisions([(f.own_label, f.own_tau) for f in self.folds])

    def own_early_decision(self) -> dict[str, Any]:
        """Accuracy, F1(give), earliness and HM of the method's own early decisions."""
        return {
            **self._decision_scores(*self.own_early_decisions()),
            "rule": "the method's own stopping rule on each held-out event, fitted on the "
                    "training subjects only (no threshold chosen by cttm); earliness is "
                    "the mean fraction of the event observed when it decided",
        }

    def to_dict(self) -> dict[str, Any]:
        """The method's block of results.json."""
        rows = self.per_tau()
        keys = ("f1_give", "f1_give_fold_mean", "f1_give_fold_sd", "macro_f1",
                "balanced_accuracy", "precision", "recall", "accuracy")
        out: dict[str, Any] = {k: [r[k] for r in rows] for k in keys}
        out["confusion"] = [r["confusion"] for r in rows]
        out["all_give_f1"] = all_give_f1(self.y[self.tested_index()])
        out["fit_seconds"] = float(sum(f.fit_seconds for f in self.folds))
        out["predict_seconds"] = float(sum(f.predict_seconds for f in self.folds))
        out["validation_seconds"] = float(sum(f.validation_seconds for f in self.folds))
        out["folds"] = [
            {"group": str(f.group), "n_test": int(f.test_index.size),
             "f1_give": [classification_metrics(self.y[f.test_index], f.pred[t])["f1_give"]
                         for t in range(self.taus.size)],
             **({"info": f.info} if f.info else {})}
            for f in self.folds
        ]
        return out


def predict_all_taus(estimator: Any, X: Sequence[np.ndarray], taus: np.ndarray) -> tuple[
        np.ndarray, np.ndarray]:
    """Labels (n_taus, n) and probabilities (n_taus, n, 2) of a fitted estimator.

    The contract's `predict_with_proba_taus`, with its output shapes checked.
    """
    if not callable(getattr(estimator, "predict_with_proba_taus", None)):
        raise ConfigError(
            f"{type(estimator).__name__} does not offer predict_with_proba_taus(X, taus); "
            "derive it from cttm.models.EarlyPredictionMixin and implement _predict_tau.")
    n = len(X)
    pred, proba = estimator.predict_with_proba_taus(X, taus)
    pred, proba = np.asarray(pred, dtype=np.int64), np.asarray(proba, dtype=np.float64)
    if pred.shape != (taus.size, n) or proba.shape != (taus.size, n, 2):
        raise DataError(
            f"{type(estimator).__name__}.predict_with_proba_taus returned shapes "
            f"{pred.shape}, {proba.shape}; expected {(taus.size, n)}, {(taus.size, n, 2)}."
        )
    return pred, proba


def _run_fold(estimator: Any, X: list[np.ndarray], y: np.ndarray, groups: np.ndarray,
              train: np.ndarray, test: np.ndarray, taus: np.ndarray,
              hook: Callable[[str, int, int], None] | None, keep: bool, *, fold: int = 0,
              method: str = "", split_fit: bool = False) -> FoldOutput:
    """One outer fold; an error says which fold, held-out subject(s) and method failed.

    A CTTMError keeps its type and message behind that prefix (the original is its
    ``__cause__``); any other exception gets the same words as a note.
    """
    held_out = ", ".join(repr(str(g)) for g in np.unique(groups[test]))
    where = (f"Outer fold {fold} (held-out subject{'s' if ',' in held_out else ''} "
             f"{held_out}) of method {method!r}")
    try:
        return _fit_and_predict_fold(estimator, X, y, groups, train, test, taus, hook, keep,
                                     split_fit)
    except CTTMError as exc:
        wrapped = _prefixed(exc, where)
        if wrapped is None:
            exc.add_note(f"In {where}.")
            raise
        raise wrapped from exc
    except Exception as exc:
        exc.add_note(f"In {where}.")
        raise


def _prefixed(exc: CTTMError, where: str) -> CTTMError | None:
    """The same error type with `where` before its message (None if it cannot be built)."""
    try:
        return type(exc)(f"{where}: {exc}")
    except Exception:  # a subclass with a constructor of its own
        return None


def _fit_and_predict_fold(estimator: Any, X: list[np.ndarray], y: np.ndarray,
                          groups: np.ndarray, train: np.ndarray, test: np.ndarray,
                          taus: np.ndarray, hook: Callable[[str, int, int], None] | None,
                          keep: bool, split_fit: bool = False) -> FoldOutput:
    # BLAS at one thread, as in a loky worker, whether folds run in workers or in turn.
    with single_thread_blas():
        return _fold(estimator, X, y, groups, train, test, taus, hook, keep, split_fit)


def _fold(estimator: Any, X: list[np.ndarray], y: np.ndarray, groups: np.ndarray,
          train: np.ndarray, test: np.ndarray, taus: np.ndarray,
          hook: Callable[[str, int, int], None] | None, keep: bool,
          split_fit: bool = False) -> FoldOutput:
    est = clone(estimator)
    est.set_progress_hook(hook)
    X_train = [X[i] for i in train]
    t0 = time.perf_counter()
    if split_fit and callable(getattr(est, "start_fit", None)):
        # The fit's independent parts (e.g. per-τ SVM searches) as tasks of their own on
        # the cluster this fold runs on; `finish_fit` makes it exactly `fit`.
        pieces = est.start_fit(X_train, y[train], groups=groups[train])
        est.finish_fit(run_pieces(pieces))
    else:
        est.fit(X_train, y[train], groups=groups[train])
    t1 = time.perf_counter()
    X_test = [X[i] for i in test]
    pred, proba = predict_all_taus(est, X_test, taus)
    own_label = own_tau = None
    if callable(getattr(est, "own_early_decisions", None)):
        own_label, own_tau = _own_decisions(est, X_test)
    t2 = time.perf_counter()
    inner, inner_labels, inner_proba = est.inner_predictions(X_train, y[train], groups[train],
                                                             taus)
    threshold = choose_early_threshold(y[train][inner], inner_proba, taus, labels=inner_labels)
    early_label, early_tau = early_decisions(proba, taus, threshold, labels=pred)
    t3 = time.perf_counter()
    info = est.fold_info()
    est.set_progress_hook(None)  # hooks may hold unpicklable progress bars
    return FoldOutput(group=groups[test[0]], test_index=test, pred=pred, proba=proba,
                      fit_seconds=t1 - t0, predict_seconds=t2 - t1,
                      validation_seconds=t3 - t2, info=info,
                      estimator=est if keep else None, early_threshold=threshold,
                      early_label=early_label, early_tau=early_tau, n_inner=int(inner.size),
                      own_label=own_label, own_tau=own_tau)


def _own_decisions(estimator: Any, X: list[np.ndarray]) -> tuple[np.ndarray, np.ndarray]:
    """An early classifier's own (label, τ of decision) per event, shapes checked."""
    label, when = estimator.own_early_decisions(X)
    label = np.asarray(label, dtype=np.int64)
    when = np.asarray(when, dtype=np.float64)
    if label.shape != (len(X),) or when.shape != (len(X),):
        raise DataError(f"{type(estimator).__name__}.own_early_decisions returned shapes "
                        f"{label.shape}, {when.shape}; expected ({len(X)},) each.")
    if not np.all((when > 0) & (when <= 1)) or not np.all((label == 0) | (label == 1)):
        raise DataError(f"{type(estimator).__name__}.own_early_decisions returned a τ "
                        "outside (0, 1] or a label other than 0/1.")
    return label, when


@dataclass(frozen=True)
class EvaluationTask:
    """One method's leave-one-group-out evaluation, as `evaluate_many` takes it.

    estimator : scikit-learn-style classifier meeting the early-prediction contract.
    method : its name in the results.
    keep_estimators : {'none', 'last', 'all'}, as in `evaluate_early`.
    """

    method: str
    estimator: Any
    keep_estimators: str = "none"


@dataclass
class _Plan:
    """Checked inputs and outer splits shared by every task of a run."""

    X: list[np.ndarray]
    y: np.ndarray
    groups: np.ndarray
    taus: np.ndarray
    splits: list[tuple[np.ndarray, np.ndarray]]


def _plan(X: Sequence[Any], y: Any, groups: Any, taus: Sequence[float],
          splits: Sequence[tuple[np.ndarray, np.ndarray]] | None) -> _Plan:
    taus_arr = check_taus(taus)
    X_checked = check_events(X)
    y_arr = check_labels(y, len(X_checked))
    groups_arr = check_groups(groups, len(X_checked))
    if splits is None and np.unique(groups_arr).size < 2:
        raise DataError("Leave-one-subject-out needs events from at least 2 subjects.")
    if splits is None:
        outer = list(LeaveOneGroupOut().split(X_checked, y_arr, groups_arr))
    else:
        outer = [(np.asarray(tr, dtype=np.int64), np.asarray(te, dtype=np.int64))
                 for tr, te in splits]
        for k, (tr, te) in enumerate(outer):
            if tr.size == 0 or te.size == 0:
                raise DataError(f"Outer split {k} has an empty training or test part.")
            if np.intersect1d(tr, te).size:
                raise DataError(f"Outer split {k} tests on events it also trains on.")
    return _Plan(X=X_checked, y=y_arr, groups=groups_arr, taus=taus_arr, splits=outer)


def _fold_jobs(task: EvaluationTask, plan: _Plan,
               hook: Callable[[str, int, int], None] | None,
               split_fit: bool = False) -> list[Any]:
    """The joblib jobs of one task's outer folds, in fold order."""
    est = task.estimator
    if "taus" in est.get_params(deep=False):
        est = clone(est).set_params(taus=tuple(float(t) for t in plan.taus))
    if task.keep_estimators not in ("none", "last", "all"):
        raise ConfigError(f"The 'keep_estimators' parameter must be one of 'none', 'last', "
                          f"'all'. Got {task.keep_estimators!r}.")
    n = len(plan.splits)
    keep = [task.keep_estimators == "all" or (task.keep_estimators == "last" and i == n - 1)
            for i in range(n)]
    return [delayed(_run_fold)(est, plan.X, plan.y, plan.groups, tr, te, plan.taus, hook, k,
                               fold=i, method=task.method, split_fit=split_fit)
            for i, ((tr, te), k) in enumerate(zip(plan.splits, keep, strict=True))]


def _evaluation(task: EvaluationTask, plan: _Plan, folds: list[FoldOutput]) -> EarlyEvaluation:
    return EarlyEvaluation(method=task.method, taus=plan.taus, y=plan.y, groups=plan.groups,
                           folds=folds)


def evaluate_early(
    estimator: Any,
    X: Sequence[Any],
    y: Any,
    groups: Any,
    *,
    taus: Sequence[float] = (0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8, 0.9, 1.0),
    method: str | None = None,
    n_jobs: int | None = 1,
    progress: Callable[[int, int], None] | None = None,
    stage_hook: Callable[[str, int, int], None] | None = None,
    keep_estimators: str = "none",
    splits: Sequence[tuple[np.ndarray, np.ndarray]] | None = None,
) -> EarlyEvaluation:
    """Leave-one-group-out early evaluation.

    Parameters
    ----------
    estimator : scikit-learn-style classifier meeting the early-prediction contract
        (`cttm.models.EarlyPredictionMixin`); cloned and refitted in every fold.
    X : sequence of ndarray of shape (L_k, M)
        Full events; partial observations are cut inside.
    y : ndarray of shape (K,)
        1 = give, 0 = keep.
    groups : ndarray of shape (K,)
        Subject (or session) of each event: one outer fold per group.
    taus : sequence of float
        Observation fractions τ.
    n_jobs : int
        Folds in parallel via joblib (−1: all cores).
    progress : callable, optional
        progress(folds_done, n_folds), called as folds finish.
    stage_hook : callable, optional
        stage_hook(stage, done, total) for per-stage progress inside each fold; passed to
        estimators with `set_progress_hook` when folds run sequentially.
    keep_estimators : {'none', 'last', 'all'}
        Keep the fitted fold estimators in `FoldOutput.estimator` (e.g. for figures).
    splits : sequence of (train indices, test indices), optional
        Outer folds to use instead of leave-one-group-out, e.g. a dataset's own given
        train/test split; groups still drive the inner CV. A test index may not appear
        in its own fold's training indices.

    Returns
    -------
    EarlyEvaluation
    """
    plan = _plan(X, y, groups, taus, splits)
    sequential = n_jobs in (None, 1)
    task = EvaluationTask(method or type(estimator).__name__, estimator, keep_estimators)
    jobs = _fold_jobs(task, plan, stage_hook if sequential else None)
    folds = []
    for i, fold in enumerate(Parallel(n_jobs=n_jobs, return_as="generator")(jobs)):
        folds.append(fold)
        if progress is not None:
            progress(i + 1, len(jobs))
    return _evaluation(task, plan, folds)


def evaluate_many(
    tasks: Sequence[EvaluationTask],
    X: Sequence[Any],
    y: Any,
    groups: Any,
    *,
    taus: Sequence[float] = (0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8, 0.9, 1.0),
    n_jobs: int | None = -1,
    progress: Callable[[int, int, int], None] | None = None,
    splits: Sequence[tuple[np.ndarray, np.ndarray]] | None = None,
    split_fits: bool = False,
) -> tuple[list[EarlyEvaluation], list[float]]:
    """Several evaluations on the same data with every (task, outer fold) in one pool.

    What a cluster wants: `evaluate_early` per method leaves workers idle while one
    method's last folds finish, and never has more tasks in flight than folds; here all
    methods' (and seeds') folds are submitted at once, so a cluster with as many workers as
    (task, fold) pairs finishes in about the time of the slowest fold. Each fold is
    computed exactly as `evaluate_early` computes it (same clone, inputs and seeds), so
    every evaluation equals the one `evaluate_early` gives (timings aside).

    Parameters
    ----------
    tasks : sequence of EvaluationTask
    X, y, groups, taus, splits
        As in `evaluate_early`, shared by every task.
    n_jobs : int
        Workers of the joblib pool (−1: all cores; inside `cluster.scheduler_context`,
        the cluster's workers).
    progress : callable, optional
        progress(task index, folds of that task done, its folds), as results arrive.
    split_fits : bool
        Split each fold's fit further where the estimator offers independent parts
        (`start_fit` pieces after the fold's shared front end: CTTM's per-τ SVM searches,
        cttm-plus's readout candidates per τ) and send those parts out as tasks of their own
        (`cttm.evaluation.cluster.run_pieces`): on a dask cluster a fold then takes about
        its front end plus its slowest τ. Outside a cluster worker the pieces run in turn.
        The results are the same either way (`finish_fit` makes the pieces exactly `fit`).

    Returns
    -------
    evaluations : list of EarlyEvaluation, one per task, in task order
    seconds : list of float
        Per task, wall seconds from the start until its last fold's result arrived
        (results arrive in submission order: task by task, fold by fold).
    """
    plan = _plan(X, y, groups, taus, splits)
    jobs = [_fold_jobs(task, plan, None, split_fits) for task in tasks]
    owner = [i for i, task_jobs in enumerate(jobs) for _ in task_jobs]  # task of each job
    folds: list[list[FoldOutput]] = [[] for _ in tasks]
    seconds = [0.0] * len(tasks)
    t0 = time.perf_counter()
    flat = [job for task_jobs in jobs for job in task_jobs]
    for i, fold in zip(owner, Parallel(n_jobs=n_jobs, return_as="generator")(flat),
                       strict=True):
        folds[i].append(fold)
        seconds[i] = time.perf_counter() - t0
        if progress is not None:
            progress(i, len(folds[i]), len(jobs[i]))
    return [_evaluation(task, plan, f) for task, f in zip(tasks, folds, strict=True)], seconds
