"""The grouped RBF-SVM grid search of §V-C, shared by CTTM and the Ishii baseline.

Grid C = 2^c_exponents, γ = 2^gamma_exponents (LIBSVM guide grid, methods.md §7), scored
by the F1 of class 1 (turn-giving) in GroupKFold over the training subjects, so that no
subject is in both an inner training and an inner validation fold. With fewer subjects
than folds (or no groups) the search falls back to StratifiedKFold and says so in the
returned table's ``attrs``.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any, NamedTuple

import numpy as np
import pandas as pd
from sklearn.base import clone
from sklearn.calibration import CalibratedClassifierCV
from sklearn.metrics import f1_score, make_scorer
from sklearn.model_selection import GridSearchCV, GroupKFold, StratifiedKFold
from sklearn.pipeline import Pipeline
from sklearn.preprocessing import StandardScaler
from sklearn.svm import SVC

from cttm._validation import check_labels, check_positive_int
from cttm.exceptions import DataError

__all__ = ["SVMSearchResult", "grouped_svm_search"]


class SVMSearchResult(NamedTuple):
    """What `grouped_svm_search` returns; unpacks as (model, best_params, cv_results).

    Attributes
    ----------
    model : sklearn.pipeline.Pipeline
        ``StandardScaler`` (or passthrough) → ``SVC(kernel="rbf")`` with the best C, γ,
        refitted on all the given rows; with ``probability=True`` the SVC step is a
        ``CalibratedClassifierCV(SVC, method="sigmoid", ensemble=False)``.
    best_params : dict
        ``{"C": float, "gamma": float}``.
    cv_results : pandas.DataFrame
        One row per (C, γ): ``C``, ``gamma``, ``log2_C``, ``log2_gamma``,
        ``mean_f1``, ``std_f1``, ``rank``. ``attrs`` holds ``cv_strategy`` ("group" or
        "stratified"), ``n_splits``, ``n_groups`` and ``reason`` (why it fell back, or "").
    """

    model: Pipeline
    best_params: dict[str, float]
    cv_results: pd.DataFrame

    @property
    def cv_strategy(self) -> str:
        """"group" (GroupKFold over subjects) or "stratified" (the fallback)."""
        return str(self.cv_results.attrs["cv_strategy"])


def _splitter(y: np.ndarray, groups: Any, inner_folds: int,
              random_state: int | None) -> tuple[Any, np.ndarray | None, dict[str, Any]]:
    """The inner CV splitter: GroupKFold when there are enough subjects, else stratified."""
    n_groups = 0 if groups is None else int(np.unique(groups).size)
    if groups is not None and n_groups >= inner_folds:
        return (GroupKFold(n_splits=inner_folds), groups,
                {"cv_strategy": "group", "n_splits": inner_folds, "n_groups": n_groups,
                 "reason": ""})
    smallest = int(np.bincount(y, minlength=2).min())
    n_splits = min(inner_folds, smallest)
    if n_splits < 2:
        raise DataError(
            f"The grid search needs at least 2 events of each class for cross-validation. "
            f"Got {np.bincount(y, minlength=2).tolist()} (keep, give)."
        )
    reason = ("no groups were given" if groups is None
              else f"{n_groups} group(s) < inner_folds={inner_folds}")
    if n_splits < inner_folds:
        reason += f"; the smaller class has {smallest} events, so {n_splits} folds"
    return (StratifiedKFold(n_splits=n_splits, shuffle=True, random_state=random_state), None,
            {"cv_strategy": "stratified", "n_splits": n_splits, "n_groups": n_groups,
             "reason": reason})


def grouped_svm_search(
    X2d: Any,
    y: Any,
    groups: Any,
    *,
    c_exponents: Sequence[int],
    gamma_exponents: Sequence[int],
    inner_folds: int,
    random_state: int | None = None,
    n_jobs: int | None = None,
    standardize: bool = True,
    probability: bool = False,
) -> SVMSearchResult:
    """Grid-search an RBF SVM by grouped cross-validated F1 of class 1, then refit.

    Parameters
    ----------
    X2d : array-like of shape (n_events, n_features)
        One descriptor row per event (training subjects only).
    y : array-like of int, shape (n_events,)
        1 = turn-giving, 0 = turn-keeping.
    groups : array-like of shape (n_events,) or None
        Subject of each event; inner folds never split a subject. None, or fewer distinct
        groups than `inner_folds`, falls back to StratifiedKFold (shuffled, seeded).
    c_exponents, gamma_exponents : sequence of int
        C = 2^c, γ = 2^g (``EvaluationConfig``: c ∈ {−5, −3, …, 15}, g ∈ {−15, …, 3}).
    inner_folds : int
        Folds of the inner CV (5, §V-C).
    random_state : int or None
        Seeds the stratified fallback and the SVC (its Platt scaling with `probability`).
    n_jobs : int or None
        Parallel fits (joblib), as GridSearchCV.
    standardize : bool, default True
        z-score the columns inside the pipeline (fitted within each inner fold).
    probability : bool, default False
        Refit the best model with Platt scaling (5-fold out-of-fold sigmoid) so it has
        `predict_proba`; its `predict` is then the calibrated argmax. The search itself
        always runs on the plain SVC.

    Returns
    -------
    SVMSearchResult
        ``(model, best_params, cv_results)``; ties in mean F1 go to the first grid
        point in (C, γ) order, i.e. the smallest C, then the smallest γ.
    """
    X = np.asarray(X2d, dtype=np.float64)
    if X.ndim != 2:
        raise DataError(f"X2d must be a 2-D array (n_events, n_features). Got shape {X.shape}.")
    if not np.all(np.isfinite(X)):
        raise DataError("X2d holds non-finite values; descriptors must be finite numbers.")
    labels = check_labels(y, X.shape[0])
    if np.unique(labels).size < 2:
        raise DataError(f"y holds only class {int(labels[0])}; the SVM needs events of both "
                        "classes (1 = give, 0 = keep).")
    if groups is not None:
        groups = np.asarray(groups)
        if groups.ndim != 1 or groups.shape[0] != X.shape[0]:
            raise DataError(f"groups must have one entry per event ({X.shape[0]}). "
                            f"Got shape {groups.shape}.")
    folds = check_positive_int(inner_folds, "inner_folds", minimum=2)
    c_exp = [int(c) for c in c_exponents]
    g_exp = [int(g) for g in gamma_exponents]
    if not c_exp or not g_exp:
        raise DataError("c_exponents and gamma_exponents must each hold at least one value.")

    cv, cv_groups, info = _splitter(labels, groups, folds, random_state)
    pipeline = Pipeline([
        ("scale", StandardScaler() if standardize else "passthrough"),
        ("svc", SVC(kernel="rbf", random_state=random_state)),
    ])
    grid = {"svc__C": [2.0 ** c for c in c_exp], "svc__gamma": [2.0 ** g for g in g_exp]}
    search = GridSearchCV(
        pipeline, grid, cv=cv, n_jobs=n_jobs, refit=False,
        scoring=make_scorer(f1_score, pos_label=1, zero_division=0.0),
    )
    search.fit(X, labels, groups=cv_groups)

    res = search.cv_results_
    table = pd.DataFrame({
        "C": np.asarray(res["param_svc__C"], dtype=float),
        "gamma": np.asarray(res["param_svc__gamma"], dtype=float),
        "mean_f1": res["mean_test_score"],
        "std_f1": res["std_test_score"],
        "rank": res["rank_test_score"],
    })
    table.insert(2, "log2_C", np.log2(table["C"]).round().astype(int))
    table.insert(3, "log2_gamma", np.log2(table["gamma"]).round().astype(int))
    table.attrs.update(info)
    # GridSearchCV's best index is the first of the top rank: the smallest C, then γ.
    best = int(search.best_index_)
    best_params = {"C": float(table["C"].iloc[best]), "gamma": float(table["gamma"].iloc[best])}
    svc = SVC(kernel="rbf", C=best_params["C"], gamma=best_params["gamma"],
              random_state=random_state)
    if probability:
        # Platt scaling on out-of-fold decisions (sklearn's replacement for the deprecated
        # SVC(probability=True)); ensemble=False keeps one SVC fitted on all rows.
        svc = CalibratedClassifierCV(svc, method="sigmoid", ensemble=False)
    model = Pipeline([("scale", clone(pipeline.named_steps["scale"])), ("svc", svc)])
    model.fit(X, labels)
    return SVMSearchResult(model, best_params, table)
