"""grouped_svm_search: grouped inner folds, the stratified fallback, the grid and its table."""

import numpy as np
import pytest
from sklearn.metrics import f1_score
from sklearn.model_selection import GroupKFold, cross_val_score
from sklearn.pipeline import Pipeline
from sklearn.preprocessing import StandardScaler
from sklearn.svm import SVC

from cttm.exceptions import DataError
from cttm.models._svm_search import grouped_svm_search

GRID = {"c_exponents": (-3, 1, 5), "gamma_exponents": (-5, -1), "inner_folds": 3}


def _rows(seed=0, n=60, groups=6):
    rng = np.random.default_rng(seed)
    y = np.array([0, 1] * (n // 2))
    X = rng.normal(size=(n, 3))
    X[:, 0] += 2.5 * y
    return X, y, np.repeat(np.arange(groups), n // groups)


def test_grid_covers_every_pair_and_best_is_the_top_of_the_table():
    X, y, g = _rows()
    model, best, table = grouped_svm_search(X, y, g, random_state=0, **GRID)
    assert len(table) == 6
    assert sorted(zip(table["log2_C"], table["log2_gamma"], strict=True)) == [
        (c, ga) for c in (-3, 1, 5) for ga in (-5, -1)]
    top = table.loc[table["rank"] == 1].iloc[0]
    assert best == {"C": top["C"], "gamma": top["gamma"]}
    assert np.log2(best["C"]) in (-3, 1, 5) and np.log2(best["gamma"]) in (-5, -1)
    assert model.named_steps["svc"].C == best["C"]
    assert model.named_steps["svc"].gamma == best["gamma"]
    assert (model.predict(X) == y).mean() > 0.85


def test_scores_are_grouped_f1_of_the_give_class():
    X, y, g = _rows(seed=1)
    _, _, table = grouped_svm_search(X, y, g, random_state=0, **GRID)
    assert table.attrs["cv_strategy"] == "group" and table.attrs["n_splits"] == 3
    row = table.iloc[2]
    expected = cross_val_score(
        Pipeline([("scale", StandardScaler()),
                  ("svc", SVC(C=row["C"], gamma=row["gamma"], random_state=0))]),
        X, y, groups=g, cv=GroupKFold(3), scoring="f1").mean()
    assert row["mean_f1"] == pytest.approx(expected)


def test_falls_back_to_stratified_folds_and_says_why():
    X, y, _ = _rows(seed=2)
    few = np.repeat([0, 1], 30)
    result = grouped_svm_search(X, y, few, random_state=0, **GRID)
    assert result.cv_strategy == "stratified"
    assert "2 group(s) < inner_folds=3" in result.cv_results.attrs["reason"]
    none = grouped_svm_search(X, y, None, random_state=0, **GRID)
    assert none.cv_strategy == "stratified"
    assert none.cv_results.attrs["reason"] == "no groups were given"


def test_same_seed_same_result_and_probability_on_request():
    X, y, _ = _rows(seed=3)
    a = grouped_svm_search(X, y, None, random_state=4, probability=True, **GRID)
    b = grouped_svm_search(X, y, None, random_state=4, probability=True, **GRID)
    assert a.best_params == b.best_params
    np.testing.assert_array_equal(a.model.predict_proba(X), b.model.predict_proba(X))
    plain = grouped_svm_search(X, y, None, random_state=4, **GRID)
    assert isinstance(plain.model.named_steps["svc"], SVC)
    assert np.all((a.model.predict_proba(X)[:, 1] > 0.5) == (a.model.predict(X) == 1))


def test_clear_errors():
    X, y, g = _rows()
    with pytest.raises(DataError, match="y holds only class 0"):
        grouped_svm_search(X, np.zeros(len(y), int), g, **GRID)
    with pytest.raises(DataError, match="at least 2 events of each class"):
        grouped_svm_search(X[:4], np.array([0, 0, 0, 1]), None, **GRID)
    with pytest.raises(DataError, match="groups must have one entry per event"):
        grouped_svm_search(X, y, g[:5], **GRID)
    with pytest.raises(DataError, match="2-D array"):
        grouped_svm_search(X[:, 0], y, g, **GRID)


def test_f1_scorer_counts_class_one():
    # A predictor that never says "give" scores 0, not the keep-class F1.
    y = np.array([0, 0, 1, 1])
    assert f1_score(y, np.zeros(4, int), pos_label=1, zero_division=0.0) == 0.0
