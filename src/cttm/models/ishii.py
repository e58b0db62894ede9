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
from typing import Any, ClassVar

import numba
import numpy as np
from sklearn.base import BaseEstimator, ClassifierMixin

from cttm._types import FloatArray
from cttm._validation import check_fitted, check_labels, check_positive_int
from cttm.config import PAPER_TAUS, EvaluationConfig, FeatureConfig, PreprocessConfig
from cttm.exceptions import ConfigError, DataError
from cttm.models._common import check_raw_events, fitted_taus, make_feature_extractor
from cttm.models._constraints import Constraint, constraints
from cttm.models._contract import EarlyPredictionMixin, EncodedPrefixMixin, resolve_seed
from cttm.models.svm import (
    ISHII_NEIGHBOURHOOD,
    ISHII_SEARCH,
    RBFSVMState,
    check_neighbourhood,
    fit_rbf_svm,
    search_order,
)

__all__ = ["IshiiClassifier", "ishii_features"]

_FITTED = ("feature_extractor_", "models_", "taus_", "clip_mean_", "clip_scale_")
FEATURE_KINDS = ("movement", "amplitude", "frequency")


@numba.njit(cache=True)
def _block_sum(a, lo, n):  # pragma: no cover - compiled
    """numpy's sum of a run of at most 128 values: sequential below 8, else 8 running sums."""
    if n < 8:
        res = 0.0
        for i in range(n):
            res += a[lo + i]
        return res
    r0, r1, r2, r3 = a[lo], a[lo + 1], a[lo + 2], a[lo + 3]
    r4, r5, r6, r7 = a[lo + 4], a[lo + 5], a[lo + 6], a[lo + 7]
    i = 8
    stop = n - n % 8
    while i < stop:
        r0 += a[lo + i]
        r1 += a[lo + i + 1]
        r2 += a[lo + i + 2]
        r3 += a[lo + i + 3]
        r4 += a[lo + i + 4]
        r5 += a[lo + i + 5]
        r6 += a[lo + i + 6]
        r7 += a[lo + i + 7]
        i += 8
    res = ((r0 + r1) + (r2 + r3)) + ((r4 + r5) + (r6 + r7))
    while i < n:
        res += a[lo + i]
        i += 1
    return res


@numba.njit(cache=True)
def _pairwise_sum(a, lo, n):  # pragma: no cover - compiled
    """Σ a[lo : lo + n] in numpy's own order, so means equal numpy's to the bit.

    numpy sums a contiguous run pairwise: runs of up to 128 values by `_block_sum`,
    longer ones split in two halves (the first a multiple of 8 long) whose sums are added.
    The halving is walked with an explicit stack (numba's cache cannot hold a recursive
    function).
    """
    if n <= 128:
        return _block_sum(a, lo, n)
    # Task stack: (start, length, 0) sums a run, (0, 0, 1) adds the two last sums.
    task_lo = np.empty(192, dtype=np.int64)
    task_n = np.empty(192, dtype=np.int64)
    task_join = np.empty(192, dtype=np.bool_)
    sums = np.empty(96)
    n_tasks, n_sums = 1, 0
    task_lo[0], task_n[0], task_join[0] = lo, n, False
    while n_tasks > 0:
        n_tasks -= 1
        if task_join[n_tasks]:
            n_sums -= 1
            sums[n_sums - 1] = sums[n_sums - 1] + sums[n_sums]
            continue
        start, length = task_lo[n_tasks], task_n[n_tasks]
        if length <= 128:
            sums[n_sums] = _block_sum(a, start, length)
            n_sums += 1
            continue
        half = length // 2
        half -= half % 8
        task_join[n_tasks] = True
        task_lo[n_tasks + 1], task_n[n_tasks + 1], task_join[n_tasks + 1] = (
            start + half, length - half, False)
        task_lo[n_tasks + 2], task_n[n_tasks + 2], task_join[n_tasks + 2] = start, half, False
        n_tasks += 3
    return sums[0]


@numba.njit(cache=True)
def _sign(d):  # pragma: no cover - compiled
    if d > 0.0:
        return 1.0
    if d < 0.0:
        return -1.0
    return d  # ±0, or NaN (which differs from every sign, as in numpy)


@numba.njit(cache=True)
def _event_features(Z, r0, n, rate, out):  # pragma: no cover - compiled
    """`ishii_features` of rows r0 … r0+n−1 of Z (n ≥ 1) into out (3·m,).

    Per column: movement = mean |Δx|; the interior local extrema of x with runs of equal
    values collapsed first (a clipped crest is one extremum), amplitude = mean |Δ| of
    successive extrema (max − min with fewer than 2); frequency = sign changes of x − mean
    (exact zeros dropped) / 2 / seconds. Means are numpy's (`_pairwise_sum` / count).
    """
    m = Z.shape[1]
    seconds = n / rate
    x = np.empty(n)
    work = np.empty(n)
    values = np.empty(n)
    for c in range(m):
        has_nan = False
        for i in range(n):
            x[i] = Z[r0 + i, c]
            if x[i] != x[i]:
                has_nan = True
        # movement
        if n > 1:
            for i in range(n - 1):
                work[i] = abs(x[i + 1] - x[i])
            out[c] = (0.0 + _pairwise_sum(work, 0, n - 1)) / (n - 1)
        else:
            out[c] = 0.0
        # plateaus collapsed: keep x[0] and every x[i] with x[i] − x[i−1] ≠ 0
        values[0] = x[0]
        nv = 1
        for i in range(1, n):
            if x[i] - x[i - 1] != 0.0:
                values[nv] = x[i]
                nv += 1
        n_ext = 0
        if nv >= 3:
            previous = _sign(values[1] - values[0])
            for k in range(1, nv - 1):
                slope = _sign(values[k + 1] - values[k])
                if slope != previous:
                    work[n_ext] = values[k]  # extrema values, in order
                    n_ext += 1
                previous = slope
        if n_ext >= 2:
            for k in range(n_ext - 1):
                work[k] = abs(work[k + 1] - work[k])
            out[m + c] = (0.0 + _pairwise_sum(work, 0, n_ext - 1)) / (n_ext - 1)
        elif has_nan:
            out[m + c] = np.nan
        else:
            lo_v = x[0]
            hi_v = x[0]
            for i in range(1, n):
                if x[i] < lo_v:
                    lo_v = x[i]
                if x[i] > hi_v:
                    hi_v = x[i]
            out[m + c] = hi_v - lo_v
        # frequency: crossings of the event's own mean
        mean = (0.0 + _pairwise_sum(x, 0, n)) / n
        crossings = 0
        have = False
        last = 0.0
        for i in range(n):
            d = x[i] - mean
            if d != 0.0:
                s = _sign(d)
                if have and s != last:
                    crossings += 1
                last = s
                have = True
        out[2 * m + c] = crossings / 2.0 / seconds


@numba.njit(cache=True)
def _batch_features(Z, offsets, rate):  # pragma: no cover - compiled
    out = np.zeros((offsets.shape[0] - 1, 3 * Z.shape[1]))
    for e in range(offsets.shape[0] - 1):
        _event_features(Z, offsets[e], offsets[e + 1] - offsets[e], rate, out[e])
    return out


def _check_rate(sample_rate_hz: Any) -> float:
    rate = float(sample_rate_hz)
    if not rate > 0:
        raise ConfigError(f"sample_rate_hz must be a positive number. Got {sample_rate_hz!r}.")
    return rate


def ishii_features(Z: Any, sample_rate_hz: float) -> FloatArray:
    """Average movement, amplitude and frequency of each column of one event.

    Parameters
    ----------
    Z : array-like of shape (L, m)
        One (clipped, scaled) event or prefix, time-major, L ≥ 1.
    sample_rate_hz : float
        Sampling rate; the event lasts L / sample_rate_hz seconds.

    Returns
    -------
    ndarray of shape (3·m,)
        ``[movement_1 … movement_m, amplitude_1 …, frequency_1 …]``:
        movement = mean |Δx| (0 for one sample); amplitude = mean |x(e_{k+1}) − x(e_k)|
        over successive interior local extrema e_k, runs of equal values (clipping makes
        them) collapsed first so a clipped crest is one extremum (max − min with fewer
        than 2 extrema); frequency = crossings of the event's own mean (exact zeros
        dropped, so a touch is not two crossings) / 2 / seconds, in Hz.

    Examples
    --------
    >>> t = np.arange(40) / 20.0
    >>> ishii_features(np.sin(2 * np.pi * 2.0 * t + 0.3)[:, None], 20.0).round(2).tolist()
    [0.39, 2.0, 1.75]
    """
    arr = np.asarray(Z, dtype=np.float64)
    if arr.ndim == 1:
        arr = arr[:, None]
    if arr.ndim != 2 or arr.shape[0] == 0:
        raise DataError(f"ishii_features needs an (L, m) array with L >= 1 samples. "
                        f"Got shape {arr.shape}.")
    rate = _check_rate(sample_rate_hz)
    return _batch_features(np.ascontiguousarray(arr), np.array([0, arr.shape[0]]), rate)[0]


class IshiiClassifier(EncodedPrefixMixin, EarlyPredictionMixin, ClassifierMixin, BaseEstimator):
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
    search : {'exhaustive', 'halving', 'path'}
        How the grid is searched, as CTTMClassifier's (`cttm.models.svm.fit_rbf_svm`);
        default 'path' (`cttm.models.svm.ISHII_SEARCH`: on Ishii's descriptors it lands
        where the exhaustive search lands on the simulator and on hri, watch and blink).
    neighbourhood : {8, 4}
        The grid neighbours the 'path' search's climb scores around its current point:
        8 (with the diagonals) or 4 (sharing its C or its γ); default 4
        (`cttm.models.svm.ISHII_NEIGHBOURHOOD`: it passes the same check as the path,
        scoring fewer points). Ignored by the other searches.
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
        "GroupKFold(5)"), ``f1_give_cv``, ``search`` (for 'path' with its
        ``neighbourhood``), ``points_scored``, ``grid_f1``, ``c_values``, ``gamma_values``.
    cv_strategy_ : str
        "group" when every τ's search used GroupKFold, else "stratified".
    classes_ : ndarray ``[0, 1]``
    n_channels_in_ : int
    channel_names_in_ : ndarray of str or None
    sample_rate_hz_ : float
        The rate given as `sample_rate_hz`; data at another rate are refused.
    """

    _parameter_constraints: ClassVar[dict[str, Constraint]] = constraints(
        "taus", "sample_rate_hz", "grid", "search", "neighbourhood", "inner_folds",
        "n_features", "preprocess", "features", "channel_names", "random_state")

    def __init__(
        self,
        taus: Sequence[float] = PAPER_TAUS,
        sample_rate_hz: float = 20.0,
        grid: Any = "small",
        search: str = ISHII_SEARCH,
        neighbourhood: int = ISHII_NEIGHBOURHOOD,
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
        self.neighbourhood = neighbourhood
        self.inner_folds = inner_folds
        self.n_features = n_features
        self.preprocess = preprocess
        self.features = features
        self.channel_names = channel_names
        self.random_state = random_state

    _fitted_attributes = _FITTED

    def _descriptors(self, encoded: Sequence[FloatArray]) -> FloatArray:
        """Clip, scale and describe every event (`ishii_features`, one compiled pass)."""
        lengths = np.array([z.shape[0] for z in encoded], dtype=np.int64)
        offsets = np.zeros(lengths.size + 1, dtype=np.int64)
        np.cumsum(lengths, out=offsets[1:])
        lo, hi = self.clip_mean_ - self.clip_scale_, self.clip_mean_ + self.clip_scale_
        scaled = (np.clip(np.concatenate(encoded, axis=0), lo, hi) - self.clip_mean_) \
            / self.clip_scale_
        return _batch_features(np.ascontiguousarray(scaled, dtype=np.float64), offsets,
                               _check_rate(self.sample_rate_hz))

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
        self._check_parameters()
        taus = fitted_taus(self.taus)
        rate = float(self.sample_rate_hz)
        if not np.isfinite(rate) or rate <= 0:
            raise ConfigError(f"The 'sample_rate_hz' parameter must be a positive number. "
                              f"Got {self.sample_rate_hz!r}.")
        folds = (EvaluationConfig().inner_folds if self.inner_folds is None
                 else check_positive_int(self.inner_folds, "inner_folds", minimum=2))
        neighbourhood = check_neighbourhood(self.neighbourhood)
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

        tested = np.ones(len(events), dtype=bool)
        # Every τ-prefix encoded from its own samples, each event smoothed and filtered once.
        prefixes = extractor.transform_prefixes(events, taus)
        fitted: dict[int, tuple[RBFSVMState, dict[str, Any], np.ndarray]] = {}
        start = None
        # The 'path' search walks τ from the longest prefix down (`search_order`).
        for t in search_order(taus, self.search):
            desc = self._descriptors(prefixes[t])
            state, search = fit_rbf_svm(desc, labels, groups_arr, grid=self.grid,
                                        search=self.search, inner_folds=folds,
                                        random_state=seed, start=start,
                                        neighbourhood=neighbourhood)
            start = (search["C"], search["gamma"])
            decision = search.pop("oof_decision")
            tested &= search.pop("oof_tested")
            fitted[t] = (state, search, decision)
        models = [fitted[t][0] for t in range(taus.size)]
        searches = [fitted[t][1] for t in range(taus.size)]
        inner_labels = [(fitted[t][2] > 0).astype(np.int64) for t in range(taus.size)]
        inner_proba = [models[t].proba_from_decision(fitted[t][2]) for t in range(taus.size)]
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

    def _predict_encoded(self, encoded: list[FloatArray], tau: float) -> tuple[np.ndarray,
                                                                               FloatArray]:
        """The SVM trained at τ: labels by the sign of its margin, Platt probabilities.

        The sign, not the probability, decides: the two can disagree for events near the
        margin, so labels need not equal the argmax of the probabilities.
        """
        model = self._model(tau)
        decision = model.decision_function(self._descriptors(encoded))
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
