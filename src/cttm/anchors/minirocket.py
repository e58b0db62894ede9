"""MiniRocket features and a class-balanced ridge classifier, one per τ (aeon, .venv-aeon).

As prefix-lr: one model per τ, fitted on the training events' τ-prefixes, on every raw
channel after EWMA and the training z-score. Each prefix goes on m_τ grid points
(`cttm.anchors._common`; zero-padded in front to MiniRocket's 9 points where shorter), then
aeon's MiniRocket (10 000 features), a StandardScaler without centring and a
RidgeClassifierCV (α in 10^−3 … 10^3, class_weight="balanced"): the pipeline of aeon's
MiniRocketClassifier. The label is the ridge's sign. P(give) is a logistic calibration of
the ridge's decision value, fitted on out-of-sample decisions of grouped inner folds of the
training subjects; those inner predictions are also what the evaluation chooses its early
threshold on, so they cost no second refit.

The fitted state is arrays only (MiniRocket's dilations, channel choices and biases, the
scaler's scales, the ridge's coefficients), held here; each prediction sends them with the
prefixes to the worker, which computes the features and the decision values.
"""

from __future__ import annotations

import hashlib
from collections.abc import Sequence
from typing import Any

import numpy as np
from scipy.special import expit, logit
from sklearn.base import BaseEstimator, ClassifierMixin

import cttm.anchors.bridge as bridge
from cttm._types import FloatArray
from cttm._validation import check_fitted, check_labels, check_positive_int
from cttm.anchors._common import grid_lengths, identity_extractor, series_length, stack_series
from cttm.config import PAPER_TAUS, PreprocessConfig
from cttm.exceptions import DataError
from cttm.models._common import check_raw_events, fitted_taus
from cttm.models._contract import (
    INNER_FOLDS,
    EarlyPredictionMixin,
    EncodedPrefixMixin,
    finite_probabilities,
    resolve_seed,
)

__all__ = ["MiniRocketRidgeClassifier", "inner_fold_ids"]

_FITTED = ("feature_extractor_", "states_", "calibration_", "taus_", "n_channels_in_")
# Worker answers kept per fitted model (predict and predict_proba of one batch ask the same).
_CACHED_ANSWERS = 4
_STATE = ("n_channels_per_combination", "channel_indices", "dilations",
          "n_features_per_dilation", "biases", "scale", "coef", "intercept")


def inner_fold_ids(labels: np.ndarray, groups: Any, n_folds: int, seed: int) -> np.ndarray:
    """The inner fold of each training event: grouped by subject (GroupKFold) where there
    are 2+ subjects, else stratified and shuffled with `seed`."""
    from sklearn.model_selection import GroupKFold, StratifiedKFold

    fold = np.full(labels.shape[0], -1, dtype=np.int64)
    groups_arr = None if groups is None else np.asarray(groups)
    n_groups = 0 if groups_arr is None else np.unique(groups_arr).size
    if n_groups >= 2:
        splits = GroupKFold(n_splits=min(n_folds, n_groups)).split(labels, labels, groups_arr)
    else:
        splits = StratifiedKFold(n_splits=n_folds, shuffle=True,
                                 random_state=seed).split(labels, labels)
    for k, (_, test) in enumerate(splits):
        fold[test] = k
    return fold


def _calibration(decision: np.ndarray, labels: np.ndarray) -> tuple[float, float]:
    """(slope, intercept) of P(give) = expit(slope·d + intercept), fitted on out-of-sample
    decision values; a slope ≤ 0 (no ordering in them) gives the give fraction."""
    from sklearn.linear_model import LogisticRegression

    if np.unique(labels).size < 2:
        return 0.0, float(logit(np.clip(labels.mean(), 1e-3, 1 - 1e-3)))
    lr = LogisticRegression(C=1.0).fit(decision[:, None], labels)
    slope, intercept = float(lr.coef_[0, 0]), float(lr.intercept_[0])
    if slope <= 0:
        return 0.0, float(logit(np.clip(labels.mean(), 1e-3, 1 - 1e-3)))
    return slope, intercept


class MiniRocketRidgeClassifier(EncodedPrefixMixin, EarlyPredictionMixin, ClassifierMixin,
                                BaseEstimator):
    """MiniRocket + RidgeClassifierCV per τ (Dempster et al., KDD 2021; aeon 1.6).

    Parameters
    ----------
    taus : sequence of float, default (0.1, …, 1.0)
        Observation fractions to fit one model each for.
    n_kernels : int, default 10000
        MiniRocket's features (rounded down to a multiple of 84; aeon's default).
    max_dilations_per_kernel : int, default 32
        aeon's default.
    n_timepoints : int or None
        Q, the grid of a whole event (τ-prefixes get m_τ = ⌈τ·Q⌉ points); None takes the
        longest training event.
    inner_folds : int, default 3
        Grouped inner folds whose out-of-sample decisions calibrate P(give).
    preprocess : PreprocessConfig, optional
        EWMA and z-score settings (as every method).
    channel_names, sample_rate_hz
        Recorded so predictions can match data by name and refuse another rate.
    random_state : int or None
        MiniRocket's seed (its channel choices) and the inner folds' shuffle.

    Attributes
    ----------
    states_ : list of dict of ndarray, one per τ
        MiniRocket's parameters, the scaler's scales, the ridge's coefficients.
    alphas_ : ndarray of shape (n_taus,)
        The ridge penalty RidgeClassifierCV chose at each τ.
    calibration_ : ndarray of shape (n_taus, 2)
        (slope, intercept) of P(give) = expit(slope · decision + intercept).
    n_points_ : int
        Q.
    aeon_versions_ : dict
        Versions in the aeon environment that fitted the model.
    """

    _fitted_attributes = _FITTED

    def __init__(self, taus: Sequence[float] = PAPER_TAUS, n_kernels: int = 10_000,
                 max_dilations_per_kernel: int = 32, n_timepoints: int | None = None,
                 inner_folds: int = INNER_FOLDS, preprocess: PreprocessConfig | None = None,
                 channel_names: Sequence[str] | None = None,
                 sample_rate_hz: float | None = None, random_state: int | None = None) -> None:
        self.taus = taus
        self.n_kernels = n_kernels
        self.max_dilations_per_kernel = max_dilations_per_kernel
        self.n_timepoints = n_timepoints
        self.inner_folds = inner_folds
        self.preprocess = preprocess
        self.channel_names = channel_names
        self.sample_rate_hz = sample_rate_hz
        self.random_state = random_state

    def _worker_params(self) -> dict[str, Any]:
        return {"n_kernels": check_positive_int(self.n_kernels, "n_kernels"),
                "max_dilations_per_kernel": check_positive_int(self.max_dilations_per_kernel,
                                                               "max_dilations_per_kernel")}

    def fit(self, X: Sequence[Any], y: Any, groups: Any = None) -> MiniRocketRidgeClassifier:
        """Fit the encoding, then MiniRocket, scaler, ridge and calibration per τ.

        Parameters
        ----------
        X : sequence of ndarray of shape (L_k, M)
            Training events, full length, raw channels.
        y : array-like of int, shape (n_events,)
            1 = give, 0 = keep.
        groups : array-like, optional
            Subjects: the inner folds of the calibration are grouped by them.

        Returns
        -------
        self
        """
        taus = fitted_taus(self.taus)
        params = self._worker_params()
        n_folds = check_positive_int(self.inner_folds, "inner_folds", minimum=2)
        events = check_raw_events(X)
        labels = check_labels(y, len(events))
        if np.unique(labels).size < 2:
            raise DataError(f"y holds only class {int(labels[0])}; a ridge classifier needs "
                            "training events of both classes (1 = give, 0 = keep).")
        seed = resolve_seed(self.random_state)
        q = series_length(self.n_timepoints, [e.shape[0] for e in events], taus)
        points = grid_lengths(taus, q)
        extractor = identity_extractor(self.preprocess, self.channel_names,
                                       events[0].shape[1]).fit(events, labels)
        arrays: dict[str, Any] = {"y": labels,
                                  "inner_fold": inner_fold_ids(labels, groups, n_folds, seed)}
        for t, encoded in enumerate(extractor.transform_prefixes(events, taus)):
            arrays[f"X{t}"] = stack_series(encoded, int(points[t]))
        out, response = bridge.run_task(
            "minirocket_fit", {**params, "seed": seed, "n_taus": int(taus.size)}, arrays)
        states, calibration, alphas = [], np.zeros((taus.size, 2)), np.zeros(taus.size)
        inner_labels = np.zeros((taus.size, labels.size), dtype=np.int64)
        inner_proba = np.zeros((taus.size, labels.size, 2))
        tested = np.ones(labels.size, dtype=bool)
        for t in range(taus.size):
            states.append({k: out[f"t{t}/{k}"] for k in _STATE})
            alphas[t] = float(out[f"t{t}/alpha"][0])
            decision = out[f"t{t}/inner_decision"]
            ok = np.isfinite(decision)
            tested &= ok
            if ok.any():
                calibration[t] = _calibration(decision[ok], labels[ok])
            else:  # no inner fold could be fitted (each lacked a class): the give fraction
                calibration[t] = (0.0, float(logit(np.clip(labels.mean(), 1e-3, 1 - 1e-3))))
            inner_labels[t] = (np.nan_to_num(decision) > 0).astype(np.int64)
            give = expit(calibration[t, 0] * np.nan_to_num(decision) + calibration[t, 1])
            inner_proba[t] = np.column_stack([1.0 - give, give])
        self.feature_extractor_ = extractor
        self.taus_ = taus
        self.n_points_ = q
        self.grid_lengths_ = points
        self.states_ = states
        self.alphas_ = alphas
        self.calibration_ = calibration
        self.aeon_versions_ = dict(response.get("versions", {}))
        self._answers_: dict[str, list[np.ndarray]] = {}
        self._store_inner_predictions(taus, inner_labels, inner_proba, tested)
        self._record_input(events, self.channel_names, self.sample_rate_hz)
        return self

    def _fitted_taus(self) -> np.ndarray:
        check_fitted(self, _FITTED)
        return self.taus_

    def _decisions(self, encoded_by_tau: Sequence[Sequence[FloatArray]],
                   taus: np.ndarray) -> list[np.ndarray]:
        """Ridge decision values of the encoded prefixes at each τ, in one worker run."""
        arrays: dict[str, Any] = {}
        for i, (encoded, tau) in enumerate(zip(encoded_by_tau, taus, strict=True)):
            t = int(np.flatnonzero(self.taus_ == tau)[0])
            arrays[f"X{i}"] = stack_series(encoded, int(self.grid_lengths_[t]))
            for k in _STATE:
                arrays[f"t{i}/{k}"] = self.states_[t][k]
        key = hashlib.sha256()
        for name in sorted(arrays):
            if name.startswith("X"):
                key.update(name.encode() + np.ascontiguousarray(arrays[name]).tobytes())
        key.update(np.asarray(taus, dtype=np.float64).tobytes())
        digest = key.hexdigest()
        cache = self.__dict__.setdefault("_answers_", {})
        if digest not in cache:
            out, _ = bridge.run_task("minirocket_decision",
                                     {**self._worker_params(), "n_taus": int(taus.size)},
                                     arrays)
            while len(cache) >= _CACHED_ANSWERS:
                cache.pop(next(iter(cache)))
            cache[digest] = [np.asarray(out[f"decision{i}"], dtype=np.float64)
                             for i in range(taus.size)]
        return [d.copy() for d in cache[digest]]

    def _labels_and_proba(self, decision: np.ndarray, tau: float) -> tuple[np.ndarray,
                                                                           FloatArray]:
        slope, intercept = self.calibration_[int(np.flatnonzero(self.taus_ == tau)[0])]
        give = expit(slope * decision + intercept)
        return (decision > 0).astype(np.int64), np.column_stack([1.0 - give, give])

    def _predict_encoded(self, encoded: list[FloatArray], tau: float) -> tuple[np.ndarray,
                                                                               FloatArray]:
        decision = self._decisions([encoded], np.array([tau]))[0]
        return self._labels_and_proba(decision, tau)

    def predict_with_proba_taus(self, X: Any, taus: Sequence[float]) -> tuple[np.ndarray,
                                                                               FloatArray]:
        """Labels and probabilities of every event's τ-prefix for every τ, in one worker run.

        Returns
        -------
        labels : ndarray of shape (n_taus, n_events), int
        proba : ndarray of shape (n_taus, n_events, 2)
        """
        events = self._checked_events(X)
        taus_arr = self._checked_taus(taus)
        encoded = self.feature_extractor_.transform_prefixes(events, taus_arr)
        labels = np.empty((taus_arr.size, len(events)), dtype=np.int64)
        proba = np.empty((taus_arr.size, len(events), 2), dtype=np.float64)
        for t, decision in enumerate(self._decisions(encoded, taus_arr)):
            labels[t], proba[t] = self._labels_and_proba(decision, float(taus_arr[t]))
        return labels, finite_probabilities(proba, self, taus_arr)

    def decision_function(self, X: Sequence[Any], tau: float | None = None) -> FloatArray:
        """The ridge's decision value of observed events at τ (τ = 1 when None)."""
        t = self._resolve_tau(tau)
        events = self._checked_events(X)
        return self._decisions([self.feature_extractor_.transform(events)], np.array([t]))[0]

    def fold_info(self) -> dict[str, Any]:
        """The ridge penalties chosen and the calibration per τ, for results.json."""
        return {"ridge_alpha": self.alphas_.tolist(),
                "calibration": self.calibration_.tolist(), "n_points": int(self.n_points_),
                "aeon": self.aeon_versions_.get("aeon", "")}
