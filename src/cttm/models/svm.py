"""RBF support-vector classifiers chosen by a grouped grid search, reduced to plain arrays.

The CTTM readout (§V-C) standardises the NHNF descriptors and fits an RBF SVM whose (C, γ)
come from a 5-fold grid search inside the training subjects, scored by F1 of the
turn-giving class. Two things here go beyond calling scikit-learn's GridSearchCV:

- the squared-distance matrix is computed once and every (γ, C, inner fold) fit reuses it
  through a precomputed kernel, which makes the search several times faster;
- the fitted classifier is reduced to arrays (`RBFSVMState`: scaler, support vectors, dual
  coefficients, intercept, γ and a Platt sigmoid fitted on out-of-fold decision values), so
  that a saved model holds numbers only and loading it runs no code from the file.
  Probabilities come from that sigmoid, not from libsvm's internal cross-validation.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from numba import njit
from sklearn.linear_model import LogisticRegression
from sklearn.metrics import f1_score
from sklearn.metrics.pairwise import euclidean_distances
from sklearn.model_selection import GroupKFold, StratifiedKFold
from sklearn.svm import SVC

from cttm.exceptions import DataError

__all__ = ["PAPER_GRID", "SMALL_GRID", "RBFSVMState", "fit_rbf_svm", "grid_values"]

# §V-C: C ∈ 2^{−5,−3,…,15}, γ ∈ 2^{−15,−13,…,3} (the LIBSVM guide's grid).
PAPER_GRID = (tuple(range(-5, 16, 2)), tuple(range(-15, 4, 2)))
# Default: 4 × 4 points where the paper grid's search lands on the simulated data
# (benchmarks/bench_grid.py): C ∈ 2^{−5,−3,−1,1} and γ ∈ 2^{−4,−2,0,2} / D for D-dimensional
# standardised descriptors (CTTM's D = 500: γ ≈ 2^{−13} … 2^{−7}). γ scales with 1/D so that
# one default serves descriptors of any size (Ishii's are 3·m = 30-d). A first 3 × 3 choice
# at C ≥ 2 lost about 0.1 F1 at τ ≤ 0.2 against the paper grid.
SMALL_GRID = ((-5, -3, -1, 1), (-4, -2, 0, 2))


@njit(cache=True)
def _rbf_decision(Z, sv, coef, gamma):  # pragma: no cover - compiled
    """Σ_s coef_s · exp(−γ‖z − sv_s‖²) per row, in a fixed order.

    A plain loop rather than BLAS: an event's decision value is then bit-identical whether
    it is scored alone (streaming) or in any batch, which a blocked matrix product does
    not guarantee.
    """
    out = np.zeros(Z.shape[0])
    for i in range(Z.shape[0]):
        total = 0.0
        for s in range(sv.shape[0]):
            d2 = 0.0
            for j in range(Z.shape[1]):
                diff = Z[i, j] - sv[s, j]
                d2 += diff * diff
            total += coef[s] * np.exp(-gamma * d2)
        out[i] = total
    return out


def grid_values(grid: str | tuple[Sequence[int], Sequence[int]],
                n_features: int = 1) -> tuple[np.ndarray, np.ndarray]:
    """(C values, γ values) of a named grid ('small', 'paper') or of (C exps, γ exps).

    The 'small' grid's γ values are relative to the descriptor size (2^g / n_features);
    'paper' and explicit exponents are absolute, as in §V-C.
    """
    relative = isinstance(grid, str) and grid == "small"
    if isinstance(grid, str):
        if grid not in ("small", "paper"):
            raise DataError(f"The 'grid' parameter must be 'small', 'paper' or (C exponents, "
                            f"gamma exponents). Got {grid!r}.")
        grid = SMALL_GRID if grid == "small" else PAPER_GRID
    c_exp, g_exp = grid
    gammas = 2.0 ** np.asarray(g_exp, dtype=float)
    if relative:
        gammas = gammas / max(1, int(n_features))
    return 2.0 ** np.asarray(c_exp, dtype=float), gammas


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
        return _rbf_decision(Z, self.support_vectors, self.dual_coef, self.gamma) + \
            self.intercept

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
        return cls(mean=mean, scale=scale, support_vectors=np.ascontiguousarray(sv),
                   dual_coef=np.ascontiguousarray(coef), intercept=float(s[0]),
                   gamma=float(s[1]), C=float(s[2]), platt_a=float(s[3]), platt_b=float(s[4]))


def _inner_splits(y: np.ndarray, groups: np.ndarray | None, n_folds: int,
                  random_state: int) -> tuple[list[tuple[np.ndarray, np.ndarray]], str]:
    n_groups = 0 if groups is None else np.unique(groups).size
    if groups is not None and n_groups >= 2:
        k = min(n_folds, n_groups)
        return list(GroupKFold(n_splits=k).split(y, y, groups)), f"GroupKFold({k})"
    k = max(2, min(n_folds, int(np.bincount(y).min())))
    cv = StratifiedKFold(n_splits=k, shuffle=True, random_state=random_state)
    return list(cv.split(y, y)), f"StratifiedKFold({k})"


def fit_rbf_svm(
    X: np.ndarray,
    y: np.ndarray,
    groups: np.ndarray | None = None,
    *,
    grid: str | tuple[Sequence[int], Sequence[int]] = "small",
    inner_folds: int = 5,
    random_state: int = 0,
    class_weight: str | None = "balanced",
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
    class_weight : {'balanced', None}
        'balanced' (default) weighs each class's errors by the inverse of its frequency, so
        that where the descriptors carry little information (early τ) the SVM does not
        collapse onto the majority class (keep), which would score F1(give) ≈ 0; None is
        libsvm's unweighted default.

    Returns
    -------
    state : RBFSVMState
    search : dict
        The best C and γ, the CV scheme and the mean F1(give) of every grid point; also
        ``oof_decision`` (n,) and ``oof_tested`` (n,) bool, the out-of-fold decisions of
        the chosen point and which rows an inner fold tested (arrays, not JSON).
    """
    X = np.asarray(X, dtype=np.float64)
    y = np.asarray(y, dtype=np.int64)
    if X.ndim != 2 or X.shape[0] != y.shape[0]:
        raise DataError(f"X must be (n, D) with one label per row. Got {X.shape}, {y.shape}.")
    if np.unique(y).size < 2:
        raise DataError("The SVM needs training events of both classes (give and keep).")
    if class_weight not in ("balanced", None):
        raise DataError(f"class_weight must be 'balanced' or None. Got {class_weight!r}.")
    mean = X.mean(axis=0)
    scale = X.std(axis=0)
    scale[scale == 0] = 1.0  # constant descriptor dimensions carry no information
    Z = (X - mean) / scale
    D = euclidean_distances(Z, squared=True)
    c_values, gamma_values = grid_values(grid, X.shape[1])
    splits, scheme = _inner_splits(y, groups, inner_folds, random_state)
    scores = np.zeros((gamma_values.size, c_values.size))
    oof = np.zeros((gamma_values.size, c_values.size, y.size))
    usable = [(tr, te) for tr, te in splits if np.unique(y[tr]).size == 2]
    # Slice each inner fold's distances once; every (γ, C) reuses them.
    blocks = [(D[np.ix_(tr, tr)], D[np.ix_(te, tr)]) for tr, te in usable]
    for gi, gamma in enumerate(gamma_values):
        kernels = [(np.exp(-gamma * a), np.exp(-gamma * b)) for a, b in blocks]
        for ci, C in enumerate(c_values):
            fold_f1 = []
            for (train, test), (k_train, k_test) in zip(usable, kernels, strict=True):
                svc = SVC(kernel="precomputed", C=C, class_weight=class_weight).fit(
                    k_train, y[train])
                dec = svc.decision_function(k_test)
                oof[gi, ci, test] = dec
                fold_f1.append(f1_score(y[test], (dec > 0).astype(int), zero_division=0))
            scores[gi, ci] = float(np.mean(fold_f1)) if fold_f1 else 0.0
    # Best mean F1; ties go to the smaller C, then the smaller γ (simpler models).
    order = sorted((-scores[g, c], c_values[c], gamma_values[g], g, c)
                    for g in range(gamma_values.size) for c in range(c_values.size))
    _, C, gamma, gi, ci = order[0]
    K = np.exp(-gamma * D)
    svc = SVC(kernel="precomputed", C=C, class_weight=class_weight).fit(K, y)
    platt = LogisticRegression(C=1e4).fit(oof[gi, ci][:, None], y)
    state = RBFSVMState(
        mean=mean, scale=scale, support_vectors=Z[svc.support_].copy(),
        dual_coef=svc.dual_coef_[0].astype(np.float64).copy(),
        intercept=float(svc.intercept_[0]), gamma=float(gamma), C=float(C),
        platt_a=float(platt.coef_[0, 0]), platt_b=float(platt.intercept_[0]),
    )
    search = {
        "C": float(C), "gamma": float(gamma), "cv": scheme, "f1_give_cv": float(scores[gi, ci]),
        "grid_f1": [[float(s) for s in row] for row in scores],
        "c_values": c_values.tolist(), "gamma_values": gamma_values.tolist(),
        # Out-of-fold decisions of the chosen (C, γ) on the training rows (0 where an
        # inner fold was unusable): the model's own inner validation, e.g. for choosing an
        # early-decision threshold without the held-out subject. Not JSON; callers pop it.
        "oof_decision": oof[gi, ci].copy(),
        "oof_tested": np.isin(np.arange(y.size), np.concatenate(
            [te for _, te in usable]) if usable else np.array([], dtype=np.int64)),
    }
    return state, search
