"""Ishii baseline (§V-C, methods.md §8): movement, amplitude and frequency per feature + RBF SVM.

After Ishii et al.'s head-movement features for next-speaker prediction: each of the m
selected encodings is clipped to [μ − σ, μ + σ] with training statistics and scaled to
[−1, 1]; per encoding the average movement, average amplitude and average frequency of
the observed samples form a 3·m descriptor, classified by an RBF SVM chosen with the same
grouped grid search as CTTM. One SVM per τ, trained on training prefixes at that τ.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
from sklearn.base import BaseEstimator, ClassifierMixin
from sklearn.utils.metaestimators import available_if

from cttm._types import FloatArray
from cttm._validation import check_fitted, check_labels
from cttm.config import PAPER_TAUS, EvaluationConfig, FeatureConfig, PreprocessConfig
from cttm.exceptions import ConfigError
from cttm.models._common import (
    check_raw_events,
    fitted_taus,
    make_feature_extractor,
    tau_index,
    truncate_events,
)
from cttm.models._svm_search import grouped_svm_search

__all__ = ["IshiiClassifier", "ishii_features"]

_FITTED = ("feature_extractor_", "models_", "taus_", "clip_mean_", "clip_scale_")
FEATURE_KINDS = ("movement", "amplitude", "frequency")


def _extrema_values(x: FloatArray) -> FloatArray:
    """Values at the interior local extrema of a 1-D series, plateaus counted once.

    Runs of equal values (clipping makes them) are collapsed first, so a clipped crest is
    one extremum, not none.
    """
    keep = np.r_[True, np.diff(x) != 0]
    v = x[keep]
    if v.size < 3:
        return v[:0]
    slope = np.sign(np.diff(v))
    turns = np.flatnonzero(slope[1:] != slope[:-1]) + 1
    return v[turns]


def ishii_features(Z: Any, sample_rate_hz: float) -> FloatArray:
    """Average movement, amplitude and frequency of each column of one event.

    Parameters
    ----------
    Z : array-like of shape (L, m)
        One (clipped, scaled) event or prefix, time-major.
    sample_rate_hz : float
        Sampling rate; the event lasts L / sample_rate_hz seconds.

    Returns
    -------
    ndarray of shape (3·m,)
        ``[movement_1 … movement_m, amplitude_1 …, frequency_1 …]``:
        movement = mean |Δx| (0 for one sample); amplitude = mean |x(e_{k+1}) − x(e_k)|
        over successive interior local extrema e_k (max − min with fewer than 2 extrema);
        frequency = crossings of the event's own mean / 2 / seconds, in Hz.

    Examples
    --------
    >>> t = np.arange(40) / 20.0
    >>> ishii_features(np.sin(2 * np.pi * 2.0 * t + 0.3)[:, None], 20.0).round(2).tolist()
    [0.39, 2.0, 1.75]
    """
    arr = np.asarray(Z, dtype=np.float64)
    if arr.ndim == 1:
        arr = arr[:, None]
    n, m = arr.shape
    seconds = n / float(sample_rate_hz)
    out = np.zeros(3 * m)
    for c in range(m):
        x = arr[:, c]
        out[c] = np.abs(np.diff(x)).mean() if n > 1 else 0.0
        ext = _extrema_values(x)
        out[m + c] = np.abs(np.diff(ext)).mean() if ext.size >= 2 else x.max() - x.min()
        centred = x - x.mean()
        # Exact zeros sit on the mean: drop them so a touch is not counted as two crossings.
        signs = np.sign(centred[centred != 0])
        crossings = int(np.count_nonzero(signs[1:] != signs[:-1]))
        out[2 * m + c] = crossings / 2.0 / seconds
    return out


class IshiiClassifier(ClassifierMixin, BaseEstimator):
    """Ishii baseline (§V-C): per-feature movement, amplitude, frequency and an RBF SVM.

    `fit` learns the FeatureExtractor (z-score statistics, χ² selection of m encodings) and
    the clipping statistics μ, σ of each selected encoding on the training events' frames
    (full length); then, for each τ in `taus`, cuts every training event to its τ-prefix,
    encodes it on its own (filters never see samples after the cut), clips to [μ − σ,
    μ + σ], scales to [−1, 1], computes the 3·m descriptor (`ishii_features`) and
    grid-searches an RBF SVM (`grouped_svm_search`, z-scored inputs, GroupKFold over the
    training subjects in `groups`; stratified folds without groups).

    Parameters
    ----------
    taus : sequence of float, default (0.1, 0.2, …, 1.0)
        Observation fractions to train one SVM each for (§V-C).
    sample_rate_hz : float, default 20.0
        For the frequency feature (§V-B: 20 Hz).
    c_exponents, gamma_exponents : sequence of int, optional
        The grid C = 2^c, γ = 2^g; default `EvaluationConfig`'s (§V-C).
    inner_folds : int, optional
        Inner CV folds; default `EvaluationConfig.inner_folds` (5).
    probability : bool, default False
        Calibrate each SVM (Platt) so that `predict_proba` exists; its `predict` then
        follows the calibrated probabilities. Without it, use `decision_function`.
    n_features : int or None, default None
        m; None takes ``features.n_selected`` (10, §V-B).
    preprocess : PreprocessConfig, optional
    features : FeatureConfig, optional
    channel_names : sequence of str, optional
    random_state : int or None
        Seeds the stratified fallback folds and the calibration.
    n_jobs : int or None
        Parallel fits in the grid search.

    Attributes
    ----------
    feature_extractor_ : FeatureExtractor
    clip_mean_, clip_scale_ : ndarray of shape (m,)
        μ and σ of each selected encoding over the training frames (σ = 0 → 1).
    taus_ : ndarray of shape (n_taus,)
    models_ : list of sklearn Pipeline, one per τ
        StandardScaler → SVC with the chosen C, γ.
    best_params_ : list of dict, one per τ
    cv_results_ : list of pandas.DataFrame, one per τ
        The grid tables; ``attrs["cv_strategy"]`` is "group" or "stratified".
    cv_strategy_ : str
        "group" when every τ's search used GroupKFold, else "stratified".
    classes_ : ndarray ``[0, 1]``
    n_channels_in_ : int
    """

    def __init__(
        self,
        taus: Sequence[float] = PAPER_TAUS,
        sample_rate_hz: float = 20.0,
        c_exponents: Sequence[int] | None = None,
        gamma_exponents: Sequence[int] | None = None,
        inner_folds: int | None = None,
        probability: bool = False,
        n_features: int | None = None,
        preprocess: PreprocessConfig | None = None,
        features: FeatureConfig | None = None,
        channel_names: Sequence[str] | None = None,
        random_state: int | None = None,
        n_jobs: int | None = None,
    ) -> None:
        self.taus = taus
        self.sample_rate_hz = sample_rate_hz
        self.c_exponents = c_exponents
        self.gamma_exponents = gamma_exponents
        self.inner_folds = inner_folds
        self.probability = probability
        self.n_features = n_features
        self.preprocess = preprocess
        self.features = features
        self.channel_names = channel_names
        self.random_state = random_state
        self.n_jobs = n_jobs

    def _descriptors(self, encoded: Sequence[FloatArray]) -> FloatArray:
        rows = []
        for z in encoded:
            lo, hi = self.clip_mean_ - self.clip_scale_, self.clip_mean_ + self.clip_scale_
            scaled = (np.clip(z, lo, hi) - self.clip_mean_) / self.clip_scale_
            rows.append(ishii_features(scaled, self.sample_rate_hz))
        return np.vstack(rows)

    def fit(self, X: Sequence[Any], y: Any, groups: Any = None) -> IshiiClassifier:
        """Fit the extractor, the clipping statistics and one SVM per τ.

        Parameters
        ----------
        X : sequence of ndarray of shape (L_k, M)
            Training event matrices X_k (§III), full length, raw channels.
        y : array-like of int, shape (n_events,)
            1 = turn-giving, 0 = turn-keeping.
        groups : array-like of shape (n_events,), optional
            Subject of each event, for the grouped inner folds.

        Returns
        -------
        self
        """
        taus = fitted_taus(self.taus)
        rate = float(self.sample_rate_hz)
        if not np.isfinite(rate) or rate <= 0:
            raise ConfigError(f"The 'sample_rate_hz' parameter must be a positive number. "
                              f"Got {self.sample_rate_hz!r}.")
        defaults = EvaluationConfig()
        c_exp = defaults.c_exponents if self.c_exponents is None else self.c_exponents
        g_exp = defaults.gamma_exponents if self.gamma_exponents is None else self.gamma_exponents
        folds = defaults.inner_folds if self.inner_folds is None else self.inner_folds
        events = check_raw_events(X)
        labels = check_labels(y, len(events))
        extractor = make_feature_extractor(self.preprocess, self.features, self.n_features,
                                           self.channel_names).fit(events, labels)
        frames = np.concatenate(extractor.transform(events), axis=0)
        scale = frames.std(axis=0)
        self.feature_extractor_ = extractor
        self.clip_mean_ = frames.mean(axis=0)
        self.clip_scale_ = np.where(scale > 0, scale, 1.0)  # a constant encoding maps to 0

        models, params, tables = [], [], []
        for tau in taus:
            desc = self._descriptors(extractor.transform(truncate_events(events, tau)))
            model, best, table = grouped_svm_search(
                desc, labels, groups, c_exponents=c_exp, gamma_exponents=g_exp,
                inner_folds=folds, random_state=self.random_state, n_jobs=self.n_jobs,
                probability=bool(self.probability))
            models.append(model)
            params.append(best)
            tables.append(table)
        self.taus_ = taus
        self.models_ = models
        self.best_params_ = params
        self.cv_results_ = tables
        self.cv_strategy_ = ("group" if all(t.attrs["cv_strategy"] == "group" for t in tables)
                             else "stratified")
        self.classes_ = np.array([0, 1])
        self.n_channels_in_ = events[0].shape[1]
        return self

    def transform_descriptors(self, X: Sequence[Any]) -> FloatArray:
        """The 3·m Ishii descriptor of each observed event, shape (n_events, 3·m)."""
        check_fitted(self, _FITTED)
        events = check_raw_events(X, self.n_channels_in_)
        return self._descriptors(self.feature_extractor_.transform(events))

    def _model(self, tau: float | None) -> Any:
        check_fitted(self, _FITTED)
        return self.models_[tau_index(self, tau, self.taus_)]

    def predict(self, X: Sequence[Any], tau: float | None = None) -> np.ndarray:
        """Labels from the SVM trained at τ (τ = 1.0 when None).

        Parameters
        ----------
        X : sequence of ndarray of shape (L_k, M)
            Observed events X_k^τ (already truncated), raw channels.
        tau : float, optional
            Which fitted τ's SVM to use; must be one of `taus_`.

        Returns
        -------
        ndarray of int, shape (n_events,)
        """
        model = self._model(tau)
        return model.predict(self.transform_descriptors(X)).astype(np.int64)

    def decision_function(self, X: Sequence[Any], tau: float | None = None) -> FloatArray:
        """Signed SVM margin (positive = give), shape (n_events,); needs probability=False."""
        model = self._model(tau)
        if self.probability:
            raise ConfigError("decision_function is not available with probability=True "
                              "(the SVM is wrapped by its calibration); use predict_proba.")
        return model.decision_function(self.transform_descriptors(X))

    @available_if(lambda self: bool(self.probability))
    def predict_proba(self, X: Sequence[Any], tau: float | None = None) -> FloatArray:
        """Platt-calibrated probabilities, shape (n_events, 2), columns (keep, give)."""
        model = self._model(tau)
        return model.predict_proba(self.transform_descriptors(X))
