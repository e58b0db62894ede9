"""RBF support-vector classifiers chosen by a grouped grid search, reduced to plain arrays.

The CTTM readout (§V-C) standardises the NHNF descriptors and fits an RBF SVM whose (C, γ)
come from a 5-fold grid search inside the training subjects, scored by F1 of the
turn-giving class. Two things here go beyond calling scikit-learn's GridSearchCV:

- the squared-distance matrix is computed once and every (γ, C, inner fold) fit reuses it
  through a precomputed kernel, which makes the search several times faster, and the
  search's fits run libsvm's solver compiled on a float32 Q matrix shared by every C
  (`cttm.models._smo`, bit for bit scikit-learn's SVC; 2.4–2.7× faster a fit);
- the fitted classifier is reduced to arrays (`RBFSVMState`: scaler, support vectors, dual
  coefficients, intercept, γ and a Platt sigmoid fitted on out-of-fold decision values), so
  that a saved model holds numbers only and loading it runs no code from the file.
  Probabilities come from that sigmoid, not from libsvm's internal cross-validation.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from functools import cached_property
from typing import Any

import numpy as np
from numba import njit
from sklearn.linear_model import LogisticRegression
from sklearn.metrics.pairwise import euclidean_distances
from sklearn.model_selection import GroupKFold, StratifiedKFold

from cttm._parallel import resolve_n_jobs, thread_map
from cttm._validation import check_labels
from cttm.exceptions import ConfigError, DataError
from cttm.models._smo import LIBSVM_TOL, fit_svc, fold_decisions, q_matrix

__all__ = ["DEFAULT_NEIGHBOURHOOD", "DEFAULT_SEARCH", "ISHII_NEIGHBOURHOOD", "ISHII_SEARCH",
           "NEIGHBOURHOODS", "PAPER_GRID", "PLUS_SEARCH", "SEARCHES", "SMALL_GRID", "RBFSVMState",
           "check_neighbourhood", "climb_offsets", "fit_rbf_svm", "grid_values", "inner_splits",
           "search_order"]

# §V-C: C ∈ 2^{−5,−3,…,15}, γ ∈ 2^{−15,−13,…,3} (the LIBSVM guide's grid).
PAPER_GRID = (tuple(range(-5, 16, 2)), tuple(range(-15, 4, 2)))
# Default: 4 × 4 points where the paper grid's search lands on the simulated data
# (benchmarks/bench_grid.py): C ∈ 2^{−5,−3,−1,1} and γ ∈ 2^{−4,−2,0,2} / D for D-dimensional
# standardised descriptors (CTTM's D = 500: γ ≈ 2^{−13} … 2^{−7}). γ scales with 1/D so that
# one default serves descriptors of any size (Ishii's are 3·m = 30-d). A first 3 × 3 choice
# at C ≥ 2 lost about 0.1 F1 at τ ≤ 0.2 against the paper grid.
SMALL_GRID = ((-5, -3, -1, 1), (-4, -2, 0, 2))
# Searches over a grid (see fit_rbf_svm): every point on all rows, successive halving, or a
# path over τ. A search replaces the exhaustive one for a method only where it passes the
# project's rule against it (mean F1(give) over τ ≥ −0.01, no τ below −0.03) on the
# simulator and on blink, hri and watch; docs/performance.md ("The searches") holds the
# measurements. CTTM keeps the paper's exhaustive search (the path and halving each fail
# the rule on some dataset); Ishii's and CTTM+'s readouts pass it with the path.
SEARCHES = ("exhaustive", "halving", "path")
DEFAULT_SEARCH = "exhaustive"
ISHII_SEARCH = "path"
PLUS_SEARCH = "path"
# The path's climb scores around its current point either the 8 grid neighbours (rows,
# columns and diagonals) or only the 4 sharing its C or its γ. Ishii climbs with 4 (it
# passes the same rule with about 0.8 of the points); on CTTM's descriptors the 4-neighbour
# climb fails it, so CTTM and CTTM+ keep 8 (docs/performance.md).
NEIGHBOURHOODS = (8, 4)
DEFAULT_NEIGHBOURHOOD = 8
ISHII_NEIGHBOURHOOD = 4
HALVING_FACTOR = 3
HALVING_MIN_TRAIN = 100


@njit(cache=True)
def _rbf_decision(Z, sv_columns, coef, gamma):  # pragma: no cover - compiled
    """Σ_s coef_s · exp(−γ‖z − sv_s‖²) per row, in a fixed order.

    Not BLAS: an event's decision value is then bit-identical whether it is scored alone
    (streaming) or in any batch, which a blocked matrix product does not guarantee. Each
    ‖z − sv_s‖² is summed over the dimensions in order; `sv_columns` is the support vectors
    transposed (D, S), so that the innermost loop runs over the support vectors, whose sums
    are independent (vectorised by the compiler without reordering any one of them).
    """
    n_sv = sv_columns.shape[1]
    out = np.zeros(Z.shape[0])
    d2 = np.empty(n_sv)
    for i in range(Z.shape[0]):
        d2[:] = 0.0
        for j in range(Z.shape[1]):
            z = Z[i, j]
            column = sv_columns[j]
            for s in range(n_sv):
                diff = z - column[s]
                d2[s] += diff * diff
        total = 0.0
        for s in range(n_sv):
            total += coef[s] * np.exp(-gamma * d2[s])
        out[i] = total
    return out


def grid_values(grid: str | tuple[Sequence[int], Sequence[int]],
                n_features: int = 1) -> tuple[np.ndarray, np.ndarray]:
    """(C values, γ values) of a named grid ('small', 'paper') or of (C exps, γ exps).

    The 'small' grid's γ values are relative to the descriptor size (2^g / n_features);
    'paper' and explicit exponents are absolute, as in §V-C.
    """
    relative = isinstance(grid, str) and grid == "small"
    message = (f"The 'grid' parameter must be 'small', 'paper' or (C exponents, gamma "
               f"exponents). Got {grid!r}.")
    if isinstance(grid, str):
        if grid not in ("small", "paper"):
            raise ConfigError(message)
        grid = SMALL_GRID if grid == "small" else PAPER_GRID
    try:
        c_exp, g_exp = (np.asarray(g, dtype=float) for g in grid)
    except (TypeError, ValueError):
        raise ConfigError(message) from None
    if c_exp.ndim != 1 or g_exp.ndim != 1 or not c_exp.size or not g_exp.size or not (
            np.all(np.isfinite(c_exp)) and np.all(np.isfinite(g_exp))):
        raise ConfigError(message)
    gammas = 2.0 ** g_exp
    if relative:
        gammas = gammas / max(1, int(n_features))
    return 2.0 ** c_exp, gammas


@dataclass(frozen=True, eq=False)
class RBFSVMState:
    """A fitted, standardised RBF SVM with a Platt sigmoid, as arrays.

    decision(x) = Σ_s dual_coef[s] · exp(−γ‖z − sv_s‖²) + intercept, z = (x − mean) / scale;
    P(give | x) = 1 / (1 + exp(−(platt_a · decision + platt_b))).
    """

    mean: np.ndarray
    scale: np.ndarray
    support_vectors: np.ndarray
    dual_coef: np.ndarray
    intercept: float
    gamma: float
    C: float
    platt_a: float
    platt_b: float

    def decision_function(self, X: np.ndarray) -> np.ndarray:
        X = np.asarray(X, dtype=np.float64)
        if X.ndim != 2 or X.shape[1] != self.mean.shape[0]:
            raise DataError(f"Descriptors must have {self.mean.shape[0]} columns. Got {X.shape}.")
        Z = (X - self.mean) / self.scale
        return _rbf_decision(Z, self._sv_columns, self.dual_coef, self.gamma) + \
            self.intercept

    @cached_property
    def _sv_columns(self) -> np.ndarray:
        """The support vectors transposed, (D, S) C-ordered, made once per state.

        A derived cache: not saved (`to_arrays`), not pickled (`__getstate__`), and stale
        if `support_vectors` were changed in place (states are built, never edited).
        """
        return np.ascontiguousarray(self.support_vectors.T)

    def __getstate__(self) -> dict[str, Any]:
        state = dict(self.__dict__)
        state.pop("_sv_columns", None)
        return state

    def predict_proba(self, X: np.ndarray) -> np.ndarray:
        """(n, 2): columns P(keep), P(give)."""
        return self.proba_from_decision(self.decision_function(X))

    def proba_from_decision(self, decision: np.ndarray) -> np.ndarray:
        """The Platt sigmoid of decision values: (n, 2), columns P(keep), P(give)."""
        z = self.platt_a * np.asarray(decision, dtype=np.float64) + self.platt_b
        give = 1.0 / (1.0 + np.exp(-np.clip(z, -500, 500)))
        return np.column_stack([1.0 - give, give])

    def predict(self, X: np.ndarray) -> np.ndarray:
        return (self.decision_function(X) > 0).astype(np.int64)

    def to_arrays(self) -> dict[str, np.ndarray]:
        return {
            "mean": self.mean, "scale": self.scale, "support_vectors": self.support_vectors,
            "dual_coef": self.dual_coef,
            "scalars": np.array([self.intercept, self.gamma, self.C, self.platt_a, self.platt_b]),
        }

    @classmethod
    def from_arrays(cls, arrays: dict[str, np.ndarray]) -> RBFSVMState:
        """The state stored by `to_arrays`, every array checked (DataError).

        Shapes must agree (D columns, S support vectors) before the compiled kernel ever
        sees them: it indexes without bounds checks.
        """
        from cttm._validation import stored_array

        owner = "SVM"
        mean = stored_array(arrays, "mean", kind="f", shape=(None,), finite=True, owner=owner)
        D = mean.shape[0]
        scale = stored_array(arrays, "scale", kind="f", shape=(D,), finite=True, owner=owner)
        if D == 0 or np.any(scale <= 0):
            raise DataError("The stored SVM needs D >= 1 columns with positive scales.")
        sv = stored_array(arrays, "support_vectors", kind="f", shape=(None, D), finite=True,
                          owner=owner)
        coef = stored_array(arrays, "dual_coef", kind="f", shape=(sv.shape[0],), finite=True,
                            owner=owner)
        s = stored_array(arrays, "scalars", kind="f", shape=(5,), finite=True, owner=owner)
        if not s[1] > 0 or not s[2] > 0:
            raise DataError(f"The stored SVM needs gamma > 0 and C > 0. Got "
                            f"gamma={float(s[1])!r}, C={float(s[2])!r}.")
        # An RBF kernel lies in (0, 1], so |decision| <= Σ|α| + |b| for every input: a bound
        # that overflows would let a decision (and 0·inf in the Platt sigmoid) be NaN.
        with np.errstate(over="ignore"):
            bound = float(np.sum(np.abs(coef)) + abs(s[0]))
        if not math.isfinite(bound) or not math.isfinite(float(s[3]) * bound):
            raise DataError("The stored SVM's decision values are unbounded in float64: "
                            "Σ|dual_coef| + |intercept| (times the Platt slope) overflows.")
        return cls(mean=mean, scale=scale, support_vectors=np.ascontiguousarray(sv),
                   dual_coef=np.ascontiguousarray(coef), intercept=float(s[0]),
                   gamma=float(s[1]), C=float(s[2]), platt_a=float(s[3]), platt_b=float(s[4]))


def _f1_give(y_true: np.ndarray, give: np.ndarray) -> float:
    """F1 of class 1, 0 when nothing is true or predicted: sklearn's f1_score (zero_division=0)
    with its arithmetic, 2·tp / (n_true + n_predicted), without its per-call validation."""
    tp = float(np.count_nonzero(give & (y_true == 1)))
    denom = float(np.count_nonzero(y_true == 1)) + float(np.count_nonzero(give))
    return 2.0 * tp / denom if denom > 0 else 0.0


def _macro_f1(y_true: np.ndarray, give: np.ndarray) -> float:
    """Mean of the F1 of both classes (sklearn's average='macro', zero_division=0)."""
    return 0.5 * (_f1_give(y_true, give) + _f1_give(1 - y_true, ~give))


SCORERS = {"f1_give": _f1_give, "macro_f1": _macro_f1}


def inner_splits(y: np.ndarray, groups: np.ndarray | None, n_folds: int,
                 random_state: int) -> tuple[list[tuple[np.ndarray, np.ndarray]], str]:
    """The inner folds of a readout's search and their name (e.g. "GroupKFold(5)").

    GroupKFold over `groups` (never splitting a subject) when there are two or more;
    otherwise seeded, shuffled StratifiedKFold with at most as many folds as the rarer
    class has events.
    """
    n_groups = 0 if groups is None else np.unique(groups).size
    if groups is not None and n_groups >= 2:
        k = min(n_folds, n_groups)
        return list(GroupKFold(n_splits=k).split(y, y, groups)), f"GroupKFold({k})"
    k = max(2, min(n_folds, int(np.bincount(y).min())))
    cv = StratifiedKFold(n_splits=k, shuffle=True, random_state=random_state)
    return list(cv.split(y, y)), f"StratifiedKFold({k})"


def _fold_tasks(D: np.ndarray, y: np.ndarray, folds: list[tuple[np.ndarray, np.ndarray]],
                points: list[tuple[int, int]], c_values: np.ndarray,
                gamma_values: np.ndarray, class_weight: str | None,
                n_jobs: int, score: Any = _f1_give,
                kernel_cache: dict[int, np.ndarray] | None = None,
                ) -> dict[tuple[int, int], list[tuple[np.ndarray, float]]]:
    """Fit every (γ index, C index) point on every inner fold: its (decisions, F1) per fold.

    Each γ's kernel is computed once on all training rows (kept in `kernel_cache` when one
    is given: the path's climb shares it between its steps) and each inner fold's float32 Q
    matrix once per γ, shared by every C; the fits run libsvm's
    solver compiled (`cttm.models._smo`: the decisions scikit-learn's SVC gives, bit for
    bit). The solver releases the GIL, so the fits run in `n_jobs` threads; the result does
    not depend on it. Memory: one kernel and the Q matrices of `n_jobs` folds at a time
    (each fold's Q is about (0.8 n)² float32), not every fold's at once.
    """
    by_gamma: dict[int, list[int]] = {}
    for gi, ci in points:
        by_gamma.setdefault(gi, []).append(ci)
    results: dict[tuple[int, int], list[tuple[np.ndarray, float]]] = {}
    folds_y = [y[train] for train, _ in folds]
    weights = [_class_bounds(y_train, class_weight)
               for y_train in folds_y]
    per_group = max(1, int(n_jobs))
    for gi, cis in by_gamma.items():
        K = _kernel(D, gamma_values[gi], gi, kernel_cache)
        for first in range(0, len(folds), per_group):
            group = list(range(first, min(first + per_group, len(folds))))
            qs = dict(zip(group, thread_map(q_matrix, [(K, folds[f][0], folds_y[f])
                                                       for f in group], n_jobs), strict=True))

            def fit_one(ci: int, f: int, K=K, qs=qs) -> tuple[np.ndarray, float]:
                (train, test), w = folds[f], weights[f]
                dec, _ = fold_decisions(K, *qs[f], train, test, folds_y[f],
                                        float(c_values[ci]), w[0], w[1], LIBSVM_TOL)
                return dec, score(y[test], dec > 0)

            tasks = [(ci, f) for ci in cis for f in group]
            for (ci, f), res in zip(tasks, thread_map(fit_one, tasks, n_jobs), strict=True):
                results.setdefault((gi, ci), [None] * len(folds))[f] = res  # type: ignore
            del qs, fit_one
        del K  # before the next γ's kernel is made (without a cache: one alive, not two)
    return results


def _libsvm_class_weight(y: np.ndarray, class_weight: str | None) -> dict[int, float] | None:
    """`class_weight` as SVC receives it per fit: 'balanced' resolved here to {0: w0, 1: w1}.

    w_c = n / (2 · n_c), scikit-learn's own 'balanced' arithmetic, so libsvm gets the same
    weights bit for bit and the fit is identical; resolving it here skips the LabelEncoder
    that SVC would run on every one of a search's hundreds of fits.
    """
    if class_weight != "balanced":
        return None
    weights = y.size / (2 * np.bincount(y, minlength=2).astype(np.float64))
    return {0: float(weights[0]), 1: float(weights[1])}


def _class_bounds(y: np.ndarray, class_weight: str | None) -> dict[int, float]:
    """The per-class factors of C the compiled solver takes (1 and 1 without weights)."""
    return _libsvm_class_weight(y, class_weight) or {0: 1.0, 1: 1.0}


def rbf_kernel_from_distances(D: np.ndarray, gamma: float,
                              out: np.ndarray | None = None) -> np.ndarray:
    """exp(−γ·D) computed in one n × n array (`out`, which may be D itself), without the
    temporary that ``np.exp(-gamma * D)`` makes; the same values to the bit."""
    out = np.multiply(D, -gamma, out=out)
    return np.exp(out, out=out)


def _kernel(D: np.ndarray, gamma: float, gi: int,
            cache: dict[int, np.ndarray] | None) -> np.ndarray:
    """exp(−γ·D), kept in `cache` (by γ index) when one is given."""
    if cache is None:
        return rbf_kernel_from_distances(D, gamma)
    if gi not in cache:
        cache[gi] = rbf_kernel_from_distances(D, gamma)
    return cache[gi]


def _subsample(rows: np.ndarray, y: np.ndarray, fraction: float,
               rng: np.random.Generator) -> np.ndarray:
    """A class-stratified random subset (sorted) of `rows`, ⌈fraction·n_c⌉ per class."""
    keep = []
    for c in (0, 1):
        idx = rows[y[rows] == c]
        n = max(1, int(np.ceil(fraction * idx.size)))
        keep.append(rng.choice(idx, size=min(n, idx.size), replace=False))
    return np.sort(np.concatenate(keep))


def _halving_plan(n_points: int, n_train_min: int, factor: int,
                  min_train: int) -> list[float]:
    """Training fractions of each successive-halving round (the last is 1.0).

    As scikit-learn's HalvingGridSearchCV with min_resources='exhaust': 1 + ⌊log_f(P)⌋
    rounds for P points, the resource multiplied by `factor` each round; rounds whose
    smallest inner training set would fall under `min_train` rows are dropped.
    """
    n_rounds = 1 + int(np.floor(np.log(n_points) / np.log(factor) + 1e-9)) if n_points > 1 \
        else 1
    fractions = [float(factor) ** (r - n_rounds + 1) for r in range(n_rounds)]
    return [f for f in fractions if f == 1.0 or f * n_train_min >= min_train]


def fit_rbf_svm(
    X: np.ndarray,
    y: np.ndarray,
    groups: np.ndarray | None = None,
    *,
    grid: str | tuple[Sequence[int], Sequence[int]] = "small",
    search: str = "exhaustive",
    inner_folds: int = 5,
    random_state: int = 0,
    class_weight: str | None = "balanced",
    n_jobs: int = 1,
    scoring: str = "f1_give",
    start: tuple[float, float] | None = None,
    neighbourhood: int = DEFAULT_NEIGHBOURHOOD,
) -> tuple[RBFSVMState, dict[str, Any]]:
    """Standardise, grid-search (C, γ) by grouped inner CV on F1(give), refit, calibrate.

    Parameters
    ----------
    X : ndarray of shape (n, D)
        Descriptors H_k (e.g. the 500-d NHNF of §IV-C.3).
    y : ndarray of shape (n,)
    groups : ndarray of shape (n,), optional
        Subjects: inner folds never split a subject (GroupKFold); without groups, or with
        one subject only, stratified folds are used and the search record says so.
    grid : {'small', 'paper'} or (C exponents, γ exponents)
    search : {'exhaustive', 'halving', 'path'}
        'exhaustive' scores every grid point on every inner fold with all training rows.
        'halving' is successive halving (as scikit-learn's HalvingGridSearchCV, factor 3,
        resource = training rows): every point is scored on the same inner folds with a
        class-stratified third, then ninth, … of each fold's training rows (scored on the
        fold's whole test part), the best third goes on to the next round, and the last
        round uses all rows; rounds under `HALVING_MIN_TRAIN` rows are skipped. The chosen
        point's decisions of the last round calibrate the sigmoid as in the exhaustive
        search. Far fewer fits; the choice can differ (see benchmarks/bench_grid.py).
        'path' is a hill-climb on the grid from `start` (the choice of a neighbouring τ):
        score the current point and its grid neighbours (`neighbourhood`) on every inner
        fold with all rows, move to the best, and stop when the current point is the best
        of its neighbourhood; every point it scores is scored exactly as in the exhaustive
        search. Without `start` it is the exhaustive search (the first τ of a path).
    class_weight : {'balanced', None}
        'balanced' (default) weighs each class's errors by the inverse of its frequency, so
        that where the descriptors carry little information (early τ) the SVM does not
        collapse onto the majority class (keep), which would score F1(give) ≈ 0; None is
        libsvm's unweighted default.
    n_jobs : int
        Threads for the fits (−1: all cores); the result does not depend on it.
    scoring : {'f1_give', 'macro_f1'}
        What the inner folds score: F1 of the turn-giving class (§V-C, default), or the
        mean F1 of both classes, which an all-"give" model cannot win. The record's score
        key is ``f1_give_cv`` or ``macro_f1_cv`` accordingly.
    start : (C, γ), optional
        Where the 'path' search starts: a point of the grid (e.g. the previous τ's ``C``
        and ``gamma``). Ignored by the other searches.
    neighbourhood : {8, 4}
        The points around the current one that the 'path' climb scores: 8 (default) the
        neighbours in C, in γ and on the diagonals; 4 only those sharing its C or its γ.
        Ignored by the other searches.

    Returns
    -------
    state : RBFSVMState
    search : dict
        The best C and γ, the CV scheme, the search that ran (for 'path' with its
        ``neighbourhood``) and the mean F1(give) of every grid point (for 'halving': at
        the last round the point reached, with ``grid_rows``, the training rows per inner
        fold of that round); also
        ``oof_decision`` (n,) and ``oof_tested`` (n,) bool, the out-of-fold decisions of
        the chosen point and which rows an inner fold tested (arrays, not JSON).

    Notes
    -----
    The Platt sigmoid P(give) = σ(a·decision + b) is fitted on the chosen point's
    out-of-fold decisions with a ≥ 0, so that P(give) never falls as the decision rises:
    when the unconstrained fit's slope comes out negative (the out-of-fold decisions carry
    no signal, e.g. at early τ with few subjects), the constrained maximum-likelihood fit
    is a = 0, b = logit(share of give among the training events): P(give) is then the
    prior for every event, and labels still follow the SVM's sign.
    """
    X = np.asarray(X, dtype=np.float64)
    y = check_labels(y)  # 0 (keep) / 1 (give): the compiled solver groups rows by them
    if X.ndim != 2 or X.shape[0] != y.shape[0]:
        raise DataError(f"X must be (n, D) with one label per row. Got {X.shape}, {y.shape}.")
    if not np.all(np.isfinite(X)):
        raise DataError("The SVM's descriptors contain NaN or infinite values.")
    if np.unique(y).size < 2:
        raise DataError("The SVM needs training events of both classes (give and keep).")
    if class_weight not in ("balanced", None):
        raise ConfigError(f"class_weight must be 'balanced' or None. Got {class_weight!r}.")
    if scoring not in SCORERS:
        raise ConfigError(f"The 'scoring' parameter must be one of {', '.join(SCORERS)}. "
                          f"Got {scoring!r}.")
    if search not in SEARCHES:
        raise ConfigError(f"The 'search' parameter must be one of {', '.join(SEARCHES)}. "
                          f"Got {search!r}.")
    check_neighbourhood(neighbourhood)
    threads = resolve_n_jobs(n_jobs)
    c_values, gamma_values = grid_values(grid, X.shape[1])
    start_point = None
    if search == "path" and start is not None:
        start_point = _grid_point(start, c_values, gamma_values)
    mean = X.mean(axis=0)
    scale = X.std(axis=0)
    scale[scale == 0] = 1.0  # constant descriptor dimensions carry no information
    Z = (X - mean) / scale
    D = euclidean_distances(Z, squared=True)
    splits, scheme = inner_splits(y, groups, inner_folds, random_state)
    usable = [(tr, te) for tr, te in splits if np.unique(y[tr]).size == 2]
    scores = np.zeros((gamma_values.size, c_values.size))
    rows_used = np.zeros((gamma_values.size, c_values.size), dtype=np.int64)
    oof = np.zeros(y.size)
    points = [(g, c) for g in range(gamma_values.size) for c in range(c_values.size)]

    def rank(pts: list[tuple[int, int]]) -> list[tuple[int, int]]:
        # Best mean F1; ties go to the smaller C, then the smaller γ (simpler models).
        return sorted(pts, key=lambda p: (-scores[p], c_values[p[1]], gamma_values[p[0]]))

    fractions = [1.0]
    if search == "halving" and usable:
        fractions = _halving_plan(len(points), min(tr.size for tr, _ in usable),
                                  HALVING_FACTOR, HALVING_MIN_TRAIN)
    rng = np.random.default_rng(random_state)
    fold_results: dict[tuple[int, int], list[tuple[np.ndarray, float]]] = {}
    scored = np.ones((gamma_values.size, c_values.size), dtype=bool)
    if start_point is not None:
        fold_results, points = _climb(start_point, D, y, usable, scores, c_values,
                                      gamma_values, class_weight, threads, SCORERS[scoring],
                                      rank, neighbourhood)
        scored = np.zeros_like(scored)
        for p in fold_results:
            scored[p] = True
        fractions = []
    for r, fraction in enumerate(fractions):
        if r > 0:
            keep = int(np.ceil(len(points) / HALVING_FACTOR))
            points = rank(points)[:keep]
        folds = usable if fraction == 1.0 else [
            (_subsample(tr, y, fraction, rng), te) for tr, te in usable]
        fold_results = _fold_tasks(D, y, folds, points, c_values, gamma_values,
                                   class_weight, threads, SCORERS[scoring])
        for p in points:
            scores[p] = float(np.mean([f1 for _, f1 in fold_results[p]])) if usable else 0.0
            rows_used[p] = min(tr.size for tr, _ in folds) if folds else 0
    gi, ci = rank(points)[0]
    C, gamma = c_values[ci], gamma_values[gi]
    for (_, test), (dec, _) in zip(usable, fold_results.get((gi, ci), []), strict=True):
        oof[test] = dec
    weights = _class_bounds(y, class_weight)
    # The refit's kernel overwrites D (not used after it): one n × n array, not two.
    support, dual_coef, intercept, _ = fit_svc(rbf_kernel_from_distances(D, gamma, out=D),
                                               y, C, weights[0], weights[1])
    platt_a, platt_b = _platt(oof, y)
    state = RBFSVMState(
        mean=mean, scale=scale, support_vectors=Z[support].copy(), dual_coef=dual_coef,
        intercept=intercept, gamma=float(gamma), C=float(C),
        platt_a=platt_a, platt_b=platt_b,
    )
    record = {
        "C": float(C), "gamma": float(gamma), "cv": scheme,
        f"{scoring}_cv": float(scores[gi, ci]),
        "search": search,
        # Mean inner-CV score of every grid point the search scored (None: not scored).
        "grid_f1": [[float(v) if ok else None for v, ok in zip(row, seen, strict=True)]
                    for row, seen in zip(scores, scored, strict=True)],
        "points_scored": int(scored.sum()),
        "c_values": c_values.tolist(), "gamma_values": gamma_values.tolist(),
        # Out-of-fold decisions of the chosen (C, γ) on the training rows (0 where an
        # inner fold was unusable): the model's own inner validation, e.g. for choosing an
        # early-decision threshold without the held-out subject. Not JSON; callers pop it.
        "oof_decision": oof.copy(),
        "oof_tested": np.isin(np.arange(y.size), np.concatenate(
            [te for _, te in usable]) if usable else np.array([], dtype=np.int64)),
    }
    if search == "path":
        record["neighbourhood"] = int(neighbourhood)
    if search == "halving":
        record["grid_rows"] = rows_used.tolist()
        record["rounds"] = len(fractions)
    return state, record


def check_neighbourhood(neighbourhood: Any) -> int:
    """The path climb's neighbourhood (8 or 4) as an int, or a ConfigError."""
    if isinstance(neighbourhood, bool) or not isinstance(neighbourhood, int | np.integer) \
            or int(neighbourhood) not in NEIGHBOURHOODS:
        raise ConfigError(f"The 'neighbourhood' parameter must be one of "
                          f"{', '.join(map(str, NEIGHBOURHOODS))} (grid neighbours the 'path' "
                          f"search scores). Got {neighbourhood!r}.")
    return int(neighbourhood)


def climb_offsets(neighbourhood: int) -> list[tuple[int, int]]:
    """(Δγ index, ΔC index) of the points a 'path' climb scores around its current one.

    The current point (0, 0) and its `neighbourhood` grid neighbours: 8 (every offset in
    {−1, 0, 1}², diagonals included) or 4 (Δγ = 0 or ΔC = 0).
    """
    n = check_neighbourhood(neighbourhood)
    return [(dg, dc) for dg in (-1, 0, 1) for dc in (-1, 0, 1) if n == 8 or dg == 0 or dc == 0]


def search_order(taus: np.ndarray, search: str) -> list[int]:
    """The order in which a per-τ model fits its τ: longest prefix first for 'path'.

    The 'path' search starts each τ's hill-climb at the previous τ's choice, and the
    whole events (τ = 1) are where the descriptors carry the most information, so the
    path begins there with the full grid. Other searches are independent per τ.
    """
    order = list(range(len(taus)))
    return sorted(order, key=lambda t: -float(taus[t])) if search == "path" else order


def _grid_point(start: tuple[float, float], c_values: np.ndarray,
                gamma_values: np.ndarray) -> tuple[int, int]:
    """(γ index, C index) of a (C, γ) pair on the grid, or a ConfigError."""
    try:
        C, gamma = (float(v) for v in start)
    except (TypeError, ValueError):
        raise ConfigError(f"The 'start' parameter must be a (C, gamma) pair. Got {start!r}.") \
            from None
    ci = np.flatnonzero(np.isclose(c_values, C, rtol=1e-9, atol=0.0))
    gi = np.flatnonzero(np.isclose(gamma_values, gamma, rtol=1e-9, atol=0.0))
    if ci.size != 1 or gi.size != 1:
        raise ConfigError(f"The 'start' point (C={C:g}, gamma={gamma:g}) is not on the search "
                          f"grid (C {c_values.tolist()}, gamma {gamma_values.tolist()}).")
    return int(gi[0]), int(ci[0])


def _climb(start: tuple[int, int], D: np.ndarray, y: np.ndarray,
           folds: list[tuple[np.ndarray, np.ndarray]], scores: np.ndarray,
           c_values: np.ndarray, gamma_values: np.ndarray, class_weight: str | None,
           threads: int, score: Any, rank: Any, neighbourhood: int = DEFAULT_NEIGHBOURHOOD,
           ) -> tuple[dict[tuple[int, int], list[tuple[np.ndarray, float]]],
                      list[tuple[int, int]]]:
    """The 'path' search: hill-climb on the (γ, C) grid from `start`; fills `scores`."""
    offsets = climb_offsets(neighbourhood)
    results: dict[tuple[int, int], list[tuple[np.ndarray, float]]] = {}
    kernels: dict[int, np.ndarray] = {}  # each γ's kernel once per climb (≤ 4 of them live)
    current = start
    while True:
        hood = [(current[0] + dg, current[1] + dc) for dg, dc in offsets]
        hood = [p for p in hood if 0 <= p[0] < gamma_values.size and 0 <= p[1] < c_values.size]
        for g in [g for g in kernels if abs(g - current[0]) > 1]:
            del kernels[g]
        new = [p for p in hood if p not in results]
        if new and folds:
            results.update(_fold_tasks(D, y, folds, new, c_values, gamma_values,
                                       class_weight, threads, score, kernels))
        for p in new:
            scores[p] = float(np.mean([f1 for _, f1 in results[p]])) if folds else 0.0
            results.setdefault(p, [])
        best = rank(hood)[0]
        if best == current:
            return results, hood
        current = best


def _platt(decision: np.ndarray, y: np.ndarray) -> tuple[float, float]:
    """(a, b) of P(give) = σ(a·decision + b), maximum likelihood under a ≥ 0.

    The log-likelihood is concave in (a, b), so when the unconstrained optimum has a < 0
    the constrained one lies on a = 0, where the best b is the logit of the give share.
    """
    platt = LogisticRegression(C=1e4).fit(decision[:, None], y)
    a, b = float(platt.coef_[0, 0]), float(platt.intercept_[0])
    if a >= 0:
        return a, b
    share = float(np.mean(y == 1))
    return 0.0, float(np.log(share / (1.0 - share)))
