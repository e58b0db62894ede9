"""Ishii baseline (§V-C, docs/methods.md §8): movement, amplitude, frequency per feature + RBF SVM.

After Ishii et al.'s head-movement features for next-speaker prediction: each of the m
selected encodings is clipped to [μ − σ, μ + σ] with training statistics and scaled to
[−1, 1]; per encoding the average movement, average amplitude and average frequency of
the observed samples form a 3·m descriptor, classified by an RBF SVM chosen with the same
grouped grid search as CTTM (`cttm.models.svm.fit_rbf_svm`). One SVM per τ, trained on
training prefixes at that τ.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
from sklearn.base import BaseEstimator, ClassifierMixin

from cttm._prefix import truncate_events
from cttm._types import FloatArray
from cttm._validation import check_fitted, check_labels, check_positive_int
from cttm.config import PAPER_TAUS, EvaluationConfig, FeatureConfig, PreprocessConfig
from cttm.exceptions import ConfigError, DataError
from cttm.models._common import check_raw_events, fitted_taus, make_feature_extractor
from cttm.models._contract import EarlyPredictionMixin, resolve_seed
from cttm.models.svm import DEFAULT_SEARCH, RBFSVMState, fit_rbf_svm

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


class IshiiClassifier(EarlyPredictionMixin, ClassifierMixin, BaseEstimator):
    """Ishii baseline (§V-C): per-feature movement, amplitude, frequency and an RBF SVM.

    `fit` learns the FeatureExtractor (z-score statistics, χ² selection of m encodings) and
    the clipping statistics μ, σ of each selected encoding on the training events' frames
    (full length); then, for each τ in `taus`, cuts every training event to its τ-prefix,
    encodes it on its own (filters never see samples after the cut), clips to [μ − σ,
    μ + σ], scales to [−1, 1], computes the 3·m descriptor (`ishii_features`) and
    grid-searches an RBF SVM (`fit_rbf_svm`: z-scored inputs, F1(give) by GroupKFold over
    the training subjects in `groups`, stratified folds without groups or with one subject;
    a Platt sigmoid on the out-of-fold decisions gives `predict_proba`).

    Parameters
    ----------
    taus : sequence of float, default (0.1, 0.2, …, 1.0)
        Observation fractions to train one SVM each for (§V-C).
    sample_rate_hz : float, default 20.0
        For the frequency feature (§V-B: 20 Hz).
    grid : {'small', 'paper'} or (C exponents, γ exponents), default 'small'
        SVM grid C = 2^c, γ = 2^g, as CTTMClassifier's: 'paper' is §V-C's 11 × 10 grid,
        'small' (default) 4 × 4 points of it with γ relative to the descriptor size.
    search : {'exhaustive', 'halving'}
        How the grid is searched, as CTTMClassifier's (`cttm.models.svm.fit_rbf_svm`).
    inner_folds : int, optional
        Inner CV folds; default `EvaluationConfig.inner_folds` (5).
    n_features : int or None, default None
        m; None takes ``features.n_selected`` (10, §V-B).
    preprocess : PreprocessConfig, optional
    features : FeatureConfig, optional
    channel_names : sequence of str, optional
        Names of the M raw channels, recorded so predictions can match data by name.
    random_state : int or None
        Seeds the stratified fallback folds (None: fresh entropy, as in scikit-learn).

    Attributes
    ----------
    feature_extractor_ : FeatureExtractor
    clip_mean_, clip_scale_ : ndarray of shape (m,)
        μ and σ of each selected encoding over the training frames (σ = 0 → 1).
    taus_ : ndarray of shape (n_taus,)
    models_ : list of RBFSVMState, one per τ
        Standardisation, the SVM with the chosen C, γ and its Platt sigmoid, as arrays.
    search_ : list of dict, one per τ
        `fit_rbf_svm`'s search records: chosen ``C``, ``gamma``, ``cv`` (e.g.
        "GroupKFold(5)"), ``f1_give_cv``, ``grid_f1``, ``c_values``, ``gamma_values``.
    cv_strategy_ : str
        "group" when every τ's search used GroupKFold, else "stratified".
    classes_ : ndarray ``[0, 1]``
    n_channels_in_ : int
    channel_names_in_ : ndarray of str or None
    sample_rate_hz_ : float
        The rate given as `sample_rate_hz`; data at another rate are refused.
    """

    def __init__(
        self,
        taus: Sequence[float] = PAPER_TAUS,
        sample_rate_hz: float = 20.0,
        grid: Any = "small",
        search: str = DEFAULT_SEARCH,
        inner_folds: int | None = None,
        n_features: int | None = None,
        preprocess: PreprocessConfig | None = None,
        features: FeatureConfig | None = None,
        channel_names: Sequence[str] | None = None,
        random_state: int | None = None,
    ) -> None:
        self.taus = taus
        self.sample_rate_hz = sample_rate_hz
        self.grid = grid
        self.search = search
        self.inner_folds = inner_folds
        self.n_features = n_features
        self.preprocess = preprocess
        self.features = features
        self.channel_names = channel_names
        self.random_state = random_state

    _fitted_attributes = _FITTED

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
        folds = (EvaluationConfig().inner_folds if self.inner_folds is None
                 else check_positive_int(self.inner_folds, "inner_folds", minimum=2))
        seed = resolve_seed(self.random_state)
        events = check_raw_events(X)
        labels = check_labels(y, len(events))
        groups_arr = None if groups is None else np.asarray(groups)
        if groups_arr is not None and groups_arr.shape != (len(events),):
            raise DataError(f"groups must have one entry per event ({len(events)}). "
                            f"Got shape {groups_arr.shape}.")
        extractor = make_feature_extractor(self.preprocess, self.features, self.n_features,
                                           self.channel_names).fit(events, labels)
        frames = np.concatenate(extractor.transform(events), axis=0)
        scale = frames.std(axis=0)
        self.feature_extractor_ = extractor
        self.clip_mean_ = frames.mean(axis=0)
        self.clip_scale_ = np.where(scale > 0, scale, 1.0)  # a constant encoding maps to 0

        models: list[RBFSVMState] = []
        searches: list[dict[str, Any]] = []
        inner_labels, inner_proba = [], []
        tested = np.ones(len(events), dtype=bool)
        for tau in taus:
            desc = self._descriptors(extractor.transform(truncate_events(events, tau)))
            state, search = fit_rbf_svm(desc, labels, groups_arr, grid=self.grid,
                                        search=self.search, inner_folds=folds, random_state=seed)
            decision = search.pop("oof_decision")
            tested &= search.pop("oof_tested")
            inner_labels.append((decision > 0).astype(np.int64))
            inner_proba.append(state.proba_from_decision(decision))
            models.append(state)
            searches.append(search)
        # The grid search's out-of-fold predictions: this model's own inner validation.
        self._store_inner_predictions(taus, np.array(inner_labels), np.array(inner_proba),
                                      tested)
        self.taus_ = taus
        self.models_ = models
        self.search_ = searches
        self.cv_strategy_ = ("group" if all(s["cv"].startswith("GroupKFold") for s in searches)
                             else "stratified")
        self._record_input(events, self.channel_names, rate)
        return self

    def transform_descriptors(self, X: Sequence[Any]) -> FloatArray:
        """The 3·m Ishii descriptor of each observed event, shape (n_events, 3·m)."""
        check_fitted(self, _FITTED)
        events = check_raw_events(X, self.n_channels_in_)
        return self._descriptors(self.feature_extractor_.transform(events))

    def _fitted_taus(self) -> np.ndarray:
        check_fitted(self, _FITTED)
        return self.taus_

    def _model(self, tau: float) -> RBFSVMState:
        return self.models_[int(np.flatnonzero(self.taus_ == tau)[0])]

    def _predict_tau(self, X: list[FloatArray], tau: float) -> tuple[np.ndarray, FloatArray]:
        """The SVM trained at τ: labels by the sign of its margin, Platt probabilities.

        The sign, not the probability, decides: the two can disagree for events near the
        margin, so labels need not equal the argmax of the probabilities.
        """
        model = self._model(tau)
        decision = model.decision_function(
            self._descriptors(self.feature_extractor_.transform(X)))
        return (decision > 0).astype(np.int64), model.proba_from_decision(decision)

    def decision_function(self, X: Sequence[Any], tau: float | None = None) -> FloatArray:
        """Signed SVM margin at τ (positive = give; τ = 1.0 when None), shape (n_events,)."""
        model = self._model(self._resolve_tau(tau))
        return model.decision_function(self.transform_descriptors(X))

    # -- stored state (model files: cttm.models.persist) -------------------------------
    def model_state(self) -> tuple[dict[str, Any], dict[str, np.ndarray]]:
        """(meta, arrays): extractor, clipping statistics and per-τ SVMs."""
        from cttm.models._state import input_meta, prefixed

        check_fitted(self, _FITTED)
        arrays = {**prefixed("extractor/", self.feature_extractor_.to_arrays()),
                  "clip_mean": np.asarray(self.clip_mean_, dtype=np.float64),
                  "clip_scale": np.asarray(self.clip_scale_, dtype=np.float64),
                  "taus": np.asarray(self.taus_, dtype=np.float64)}
        for t, state in enumerate(self.models_):
            arrays.update(prefixed(f"svm{t}/", state.to_arrays()))
        meta = {"search": self.search_, "cv_strategy": self.cv_strategy_, **input_meta(self)}
        return meta, arrays

    @classmethod
    def from_model_state(cls, params: dict[str, Any], meta: dict[str, Any],
                         arrays: dict[str, np.ndarray]) -> IshiiClassifier:
        """A fitted model from `model_state` output and its parameters (DataError if the
        pieces disagree)."""
        from cttm._validation import stored_array
        from cttm.features.extractor import FeatureExtractor
        from cttm.models._state import meta_value, restore_inputs, stored_taus, sub_arrays

        model = cls(**params)
        rate = model.sample_rate_hz
        if isinstance(rate, bool) or not isinstance(rate, int | float) or not 0 < rate <= 1e6:
            raise ConfigError(f"The 'sample_rate_hz' parameter must be in (0, 1e6]. "
                              f"Got {rate!r}.")
        spec = make_feature_extractor(model.preprocess, model.features, model.n_features,
                                      model.channel_names)
        ex = FeatureExtractor.from_arrays(sub_arrays(arrays, "extractor/"),
                                          **spec.get_params())
        m = len(ex.selected_names_)
        mean = stored_array(arrays, "clip_mean", kind="f", shape=(m,), finite=True,
                            owner="model")
        scale = stored_array(arrays, "clip_scale", kind="f", shape=(m,), finite=True,
                             owner="model")
        if np.any(scale <= 0):
            raise DataError("The stored clipping scales must be positive.")
        taus = stored_taus(arrays, fitted_taus(model.taus))
        models = [RBFSVMState.from_arrays(sub_arrays(arrays, f"svm{t}/"))
                  for t in range(taus.size)]
        if any(s.mean.shape[0] != 3 * m for s in models):
            raise DataError(f"The stored SVMs do not take the {3 * m}-dimensional Ishii "
                            "descriptor.")
        search = meta_value(meta, "search", list)
        strategy = meta_value(meta, "cv_strategy", str)
        restore_inputs(model, meta, ex.n_channels_in_)
        model.feature_extractor_ = ex
        model.clip_mean_, model.clip_scale_ = mean, scale
        model.taus_ = taus
        model.models_ = models
        model.search_ = search
        model.cv_strategy_ = strategy
        model.classes_ = np.array([0, 1])
        return model
