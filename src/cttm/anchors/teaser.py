"""TEASER (Schäfer & Leser, DMKD 2020), aeon 1.6 in .venv-aeon: an early classifier that
decides itself when to stop.

TEASER fits one classifier per classification point and a one-class SVM on each one's
class probabilities, and stops at the first point where the SVM has accepted the same
class at `consecutive` points in a row (chosen in fit for the best harmonic mean of
accuracy and earliness on the training events). Here the classification points are the
evaluation's τ on the events' grid of Q points (`cttm.anchors._common`): point m_τ reads
only the τ-prefix. Its classifier at each point is MiniRocket (1 000 features by default:
TEASER fits six classifiers per point) with a balanced logistic regression, on the prefix
zero-padded to MiniRocket's 9 points; TEASER's own default (WEASEL/MUSE) had not finished
a fit on 200 events of 6 channels after two minutes (this one: 20 s) and classifies no
prefix shorter than 8 points.

Two answers per held-out event:

- `own_early_decisions`: TEASER's decision (its label and the τ of its stopping point),
  on the whole event's Q points, which TEASER cuts itself;
- the per-τ rows of the contract: the probabilities of TEASER's classifier at τ's point
  on the τ-prefix alone (label: P(give) > 0.5).

TEASER's fitted state (classifiers and one-class SVMs) cannot cross the process boundary
as arrays, so `fit` keeps the encoded training events and each prediction request fits
TEASER in the worker (same seed, same model) and answers both; a cache makes the
evaluation's two requests on the same held-out events one run. On events of unequal
length the per-τ rows put the cut prefix on m_τ points, while TEASER's own points are cuts
of the whole event's Q points: the two grids differ by at most one sample per point.
"""

from __future__ import annotations

import hashlib
from collections.abc import Sequence
from typing import Any

import numpy as np
from sklearn.base import BaseEstimator, ClassifierMixin

import cttm.anchors.bridge as bridge
from cttm._types import FloatArray
from cttm._validation import check_fitted, check_labels, check_positive_int
from cttm.anchors._common import grid_lengths, identity_extractor, series_length, stack_series
from cttm.config import PAPER_TAUS, PreprocessConfig
from cttm.exceptions import DataError
from cttm.models._common import check_raw_events, fitted_taus
from cttm.models._contract import EarlyPredictionMixin, finite_probabilities, resolve_seed

__all__ = ["TEASER_MIN_POINTS", "TEASERClassifier"]

_FITTED = ("feature_extractor_", "train_series_", "train_labels_", "taus_", "n_channels_in_")
# aeon's TEASER drops classification points shorter than 3 with a given classifier.
TEASER_MIN_POINTS = 3
# Worker answers kept per fitted model: the evaluation asks twice about one held-out set.
_CACHED_ANSWERS = 4


class TEASERClassifier(EarlyPredictionMixin, ClassifierMixin, BaseEstimator):
    """TEASER with MiniRocket + logistic regression at each τ's classification point.

    Parameters
    ----------
    taus : sequence of float, default (0.1, …, 1.0)
        The classification points (as fractions of the event).
    n_kernels : int, default 1000
        MiniRocket's features in each point's classifier.
    max_dilations_per_kernel : int, default 32
    n_timepoints : int or None
        Q; None takes the longest training event, or more where the first τ would get
        fewer than 3 points (TEASER classifies none shorter).
    preprocess : PreprocessConfig, optional
    channel_names, sample_rate_hz
        Recorded so predictions can match data by name and refuse another rate.
    random_state : int or None
        TEASER's seed (its classifiers' seeds and ties).

    Attributes
    ----------
    n_points_ : int
        Q.
    classification_points_ : ndarray of int
        m_τ of each τ (strictly increasing).
    """

    _fitted_attributes = _FITTED

    def __init__(self, taus: Sequence[float] = PAPER_TAUS, n_kernels: int = 1000,
                 max_dilations_per_kernel: int = 32, n_timepoints: int | None = None,
                 preprocess: PreprocessConfig | None = None,
                 channel_names: Sequence[str] | None = None,
                 sample_rate_hz: float | None = None, random_state: int | None = None) -> None:
        self.taus = taus
        self.n_kernels = n_kernels
        self.max_dilations_per_kernel = max_dilations_per_kernel
        self.n_timepoints = n_timepoints
        self.preprocess = preprocess
        self.channel_names = channel_names
        self.sample_rate_hz = sample_rate_hz
        self.random_state = random_state

    def fit(self, X: Sequence[Any], y: Any, groups: Any = None) -> TEASERClassifier:
        """Encode and keep the training events on the grid; TEASER itself is fitted in the
        worker with each prediction request (see the module's docstring).

        Parameters
        ----------
        X : sequence of ndarray of shape (L_k, M)
        y : array-like of int, shape (n_events,)
        groups : array-like, optional
            Not used (TEASER tunes on its own cross-validation).

        Returns
        -------
        self
        """
        taus = fitted_taus(self.taus)
        check_positive_int(self.n_kernels, "n_kernels")
        check_positive_int(self.max_dilations_per_kernel, "max_dilations_per_kernel")
        events = check_raw_events(X)
        labels = check_labels(y, len(events))
        counts = np.bincount(labels, minlength=2)
        if counts.min() < 2:
            raise DataError(f"y has {counts[0]} keep and {counts[1]} give events; TEASER "
                            "needs at least 2 training events of each class.")
        q = series_length(self.n_timepoints, [e.shape[0] for e in events], taus,
                          min_points=TEASER_MIN_POINTS)
        points = grid_lengths(taus, q)
        if np.any(np.diff(points) <= 0):
            raise DataError(f"The τ {taus.tolist()} give classification points "
                            f"{points.tolist()} on a grid of {q} points; TEASER needs one "
                            "point per τ. Set n_timepoints higher.")
        extractor = identity_extractor(self.preprocess, self.channel_names,
                                       events[0].shape[1]).fit(events, labels)
        self.feature_extractor_ = extractor
        self.taus_ = taus
        self.n_points_ = q
        self.classification_points_ = points
        self.train_series_ = stack_series(extractor.transform(events), q)
        self.train_labels_ = labels
        self._answers_: dict[str, dict[str, np.ndarray]] = {}
        self._record_input(events, self.channel_names, self.sample_rate_hz)
        return self

    def _fitted_taus(self) -> np.ndarray:
        check_fitted(self, _FITTED)
        return self.taus_

    def _ask(self, whole: FloatArray | None, prefixes: Sequence[FloatArray],
             taus: np.ndarray) -> dict[str, np.ndarray]:
        """One worker run: TEASER fitted, its decisions on `whole` (n, C, Q; None: none
        asked) and its point classifiers' probabilities on each τ's `prefixes` (n, C, m_τ)."""
        arrays: dict[str, Any] = {"X_train": self.train_series_, "y": self.train_labels_}
        if whole is not None:
            arrays["X_test"] = whole
        tau_points = []
        for i, (series, tau) in enumerate(zip(prefixes, taus, strict=True)):
            arrays[f"P{i}"] = series
            tau_points.append(int(self.classification_points_[
                int(np.flatnonzero(self.taus_ == tau)[0])]))
        key = hashlib.sha256()
        for name in sorted(arrays):
            if name not in ("X_train", "y"):
                key.update(name.encode() + np.ascontiguousarray(arrays[name]).tobytes())
        digest = key.hexdigest()
        cache = self.__dict__.setdefault("_answers_", {})
        if digest in cache:
            return cache[digest]
        out, response = bridge.run_task("teaser", {
            "seed": resolve_seed(self.random_state), "n_kernels": int(self.n_kernels),
            "max_dilations_per_kernel": int(self.max_dilations_per_kernel),
            "classification_points": self.classification_points_.tolist(),
            "tau_points": tau_points}, arrays)
        self.aeon_versions_ = dict(response.get("versions", {}))
        while len(cache) >= _CACHED_ANSWERS:
            cache.pop(next(iter(cache)))
        cache[digest] = out
        return out

    def _request(self, events: list[FloatArray], taus: np.ndarray) -> dict[str, np.ndarray]:
        whole = stack_series(self.feature_extractor_.transform(events), self.n_points_)
        encoded = self.feature_extractor_.transform_prefixes(events, taus)
        prefixes = [stack_series(enc, int(self.classification_points_[
            int(np.flatnonzero(self.taus_ == tau)[0])])) for enc, tau in zip(
                encoded, taus, strict=True)]
        return self._ask(whole, prefixes, taus)

    @staticmethod
    def _rows(proba: FloatArray) -> tuple[np.ndarray, FloatArray]:
        return (proba[:, 1] > 0.5).astype(np.int64), proba

    def _predict_tau(self, X: list[FloatArray], tau: float) -> tuple[np.ndarray, FloatArray]:
        t = int(np.flatnonzero(self.taus_ == tau)[0])
        encoded = self.feature_extractor_.transform(X)
        out = self._ask(None, [stack_series(encoded, int(self.classification_points_[t]))],
                        np.array([tau]))
        return self._rows(np.asarray(out["proba0"], dtype=np.float64))

    def predict_with_proba_taus(self, X: Any, taus: Sequence[float]) -> tuple[np.ndarray,
                                                                               FloatArray]:
        """Per τ, TEASER's classifier at that τ's point on the τ-prefix (one worker run,
        which also makes TEASER's own decisions on the same events).

        Returns
        -------
        labels : ndarray of shape (n_taus, n_events), int
        proba : ndarray of shape (n_taus, n_events, 2)
        """
        events = self._checked_events(X)
        taus_arr = self._checked_taus(taus)
        out = self._request(events, taus_arr)
        labels = np.empty((taus_arr.size, len(events)), dtype=np.int64)
        proba = np.empty((taus_arr.size, len(events), 2), dtype=np.float64)
        for t in range(taus_arr.size):
            labels[t], proba[t] = self._rows(np.asarray(out[f"proba{t}"], dtype=np.float64))
        return labels, finite_probabilities(proba, self, taus_arr)

    def own_early_decisions(self, X: Any) -> tuple[np.ndarray, np.ndarray]:
        """TEASER's own decision on each whole event: its label and the τ it stopped at.

        Parameters
        ----------
        X : sequence of ndarray of shape (L_k, M)
            Whole events; TEASER reads each one's points in order and stops by its rule.

        Returns
        -------
        labels : ndarray of int, shape (n_events,)
        taus : ndarray of float, shape (n_events,)
            The τ of the classification point where TEASER decided.
        """
        events = self._checked_events(X)
        out = self._request(events, self.taus_)
        point = np.asarray(out["decision_point"], dtype=np.int64)
        # TEASER's points are the τ grid's, plus the whole event (τ = 1) when the grid
        # stops short of it (aeon appends that point).
        grid = self.taus_ if self.taus_[-1] == 1.0 else np.append(self.taus_, 1.0)
        if point.shape != (len(events),) or point.min() < 0 or point.max() >= grid.size:
            raise DataError("The aeon worker returned TEASER decisions outside its points.")
        self.consecutive_ = int(out["consecutive"][0])
        return np.asarray(out["decision_label"], dtype=np.int64), grid[point].copy()

    def fold_info(self) -> dict[str, Any]:
        """TEASER's grid, points and (after a prediction) its consecutive-decision count."""
        info: dict[str, Any] = {"n_points": int(self.n_points_),
                                "classification_points": self.classification_points_.tolist()}
        if hasattr(self, "consecutive_"):
            info["consecutive"] = self.consecutive_
        if hasattr(self, "aeon_versions_"):
            info["aeon"] = self.aeon_versions_.get("aeon", "")
        return info
