"""Prefix-statistics + logistic regression: the simple floor a user would try first.

Per channel of the observed prefix: mean, standard deviation, last value and last − first,
on every raw channel after the same EWMA smoothing and training-statistics z-score as the
other methods (the FeatureExtractor with the identity encodings of all channels); or, with
``channels="selected"``, on the m χ²-selected encodings. A balanced logistic regression on
the z-scored statistics, one per τ, trained on training prefixes at that τ.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any, ClassVar

import numpy as np
from scipy.special import expit
from sklearn.base import BaseEstimator, ClassifierMixin
from sklearn.linear_model import LogisticRegression
from sklearn.pipeline import Pipeline
from sklearn.preprocessing import StandardScaler

from cttm._types import FloatArray
from cttm._validation import check_choice, check_fitted, check_labels
from cttm.config import PAPER_TAUS, FeatureConfig, PreprocessConfig
from cttm.exceptions import ConfigError, DataError
from cttm.features.extractor import FeatureExtractor
from cttm.models._common import check_raw_events, fitted_taus, make_feature_extractor
from cttm.models._constraints import Constraint, choice, constraints, int_in, number_in
from cttm.models._contract import EarlyPredictionMixin, EncodedPrefixMixin

__all__ = ["LogisticState", "PrefixLogisticClassifier", "prefix_statistics",
           "raw_channel_extractor", "statistics_rows"]

_FITTED = ("feature_extractor_", "models_", "taus_", "n_channels_in_")
STATISTICS = ("mean", "sd", "last", "last_minus_first")


def prefix_statistics(Z: Any) -> FloatArray:
    """Mean, sd (population), last value and last − first of each column of one prefix.

    Parameters
    ----------
    Z : array-like of shape (L, C)

    Returns
    -------
    ndarray of shape (4·C,)
        ``[mean_1 … mean_C, sd_1 …, last_1 …, (last − first)_1 …]``.

    Examples
    --------
    >>> prefix_statistics([[1.0], [3.0]]).tolist()
    [2.0, 1.0, 3.0, 2.0]
    """
    arr = np.asarray(Z, dtype=np.float64)
    return np.concatenate([arr.mean(axis=0), arr.std(axis=0), arr[-1], arr[-1] - arr[0]])


def statistics_rows(encoded: Sequence[FloatArray]) -> FloatArray:
    """`prefix_statistics` of every prefix, one row each: shape (n_prefixes, 4·C).

    C-contiguous float prefixes of one shape are stacked and reduced together: numpy
    reduces axis 1 of the (B, L, C) stack in the very order it reduces axis 0 of each
    (L, C) prefix, so the rows are the same to the bit (tested); any other prefix
    goes through `prefix_statistics` on its own.
    """
    if not encoded:
        return np.vstack([prefix_statistics(z) for z in encoded])
    groups: dict[tuple[int, ...], list[int]] = {}
    single: list[int] = []
    for k, z in enumerate(encoded):
        if (isinstance(z, np.ndarray) and z.dtype == np.float64 and z.ndim == 2
                and z.shape[0] > 0 and z.flags.c_contiguous):
            groups.setdefault(z.shape, []).append(k)
        else:
            single.append(k)
    rows: list[tuple[list[int], FloatArray]] = []
    for idx in groups.values():
        A = np.stack([encoded[k] for k in idx])
        rows.append((idx, np.concatenate([A.mean(axis=1), A.std(axis=1), A[:, -1],
                                          A[:, -1] - A[:, 0]], axis=1)))
    if single:
        rows.append((single, np.vstack([prefix_statistics(encoded[k]) for k in single])))
    width = rows[0][1].shape[1]
    if any(r.shape[1] != width for _, r in rows):
        raise DataError("The encoded prefixes do not all have the same columns.")
    out = np.empty((len(encoded), width))
    for idx, r in rows:
        out[idx] = r
    return out


def raw_channel_extractor(preprocess: PreprocessConfig | None, n_channels: int,
                          channel_names: Sequence[str] | None) -> FeatureExtractor:
    """An unfitted FeatureExtractor of every raw channel: the identity encoding of each
    channel, i.e. EWMA + z-score with training statistics, no filter, no selection (the
    input of prefix-lr's statistics with ``channels="all"``)."""
    names = (channel_names if channel_names is not None
             else [f"ch{i}" for i in range(n_channels)])
    # One preprocessing path shared with the other methods.
    identity = FeatureConfig(filters=("identity",),
                             fixed_features=tuple(f"{n}_identity" for n in names))
    return make_feature_extractor(preprocess, identity, None, channel_names)


@dataclass(frozen=True, eq=False)
class LogisticState:
    """A fitted StandardScaler → binary LogisticRegression, reduced to its coefficients.

    decision(x) = ((x − mean) / scale) · coefᵀ + intercept, P(give) = 1 / (1 + e^−decision),
    label = decision > 0: the very operations (and shapes) scikit-learn's pipeline uses,
    so predictions are bit-identical to the pipeline it was made from, and a model file
    stores numbers only (no pickled scikit-learn object).
    """

    mean: np.ndarray
    scale: np.ndarray
    coef: np.ndarray
    intercept: float

    @classmethod
    def from_pipeline(cls, pipeline: Pipeline) -> LogisticState:
        scaler, lr = pipeline.named_steps["scale"], pipeline.named_steps["lr"]
        if list(lr.classes_) != [0, 1]:
            raise DataError("The logistic regression was fitted on one class only; it "
                            "needs give and keep events.")
        return cls(mean=np.asarray(scaler.mean_, dtype=np.float64).copy(),
                   scale=np.asarray(scaler.scale_, dtype=np.float64).copy(),
                   coef=np.asarray(lr.coef_, dtype=np.float64).reshape(1, -1).copy(),
                   intercept=float(lr.intercept_[0]))

    def decision_function(self, X: Any) -> FloatArray:
        Z = np.array(X, dtype=np.float64)
        if Z.ndim != 2 or Z.shape[1] != self.mean.shape[0]:
            raise DataError(f"X has {Z.shape[-1] if Z.ndim else 0} features, but the "
                            f"logistic regression is expecting {self.mean.shape[0]} features.")
        # A score that overflows is reported by the caller as a non-finite probability
        # naming the model (models._contract), not as numpy's RuntimeWarning before it.
        with np.errstate(over="ignore", invalid="ignore"):
            Z -= self.mean
            Z /= self.scale
            scores = Z @ self.coef.T + np.array([self.intercept])
        return scores.ravel()

    def predict_proba(self, X: Any) -> FloatArray:
        give = expit(self.decision_function(X))
        return np.vstack([1 - give, give]).T

    def predict(self, X: Any) -> np.ndarray:
        return (self.decision_function(X) > 0).astype(np.int64)

    def to_arrays(self) -> dict[str, np.ndarray]:
        return {"mean": self.mean, "scale": self.scale, "coef": self.coef,
                "intercept": np.array([self.intercept], dtype=np.float64)}

    @classmethod
    def from_arrays(cls, arrays: Any) -> LogisticState:
        """The state stored by `to_arrays`, every array checked (DataError)."""
        from cttm._validation import stored_array

        owner = "logistic regression"
        mean = stored_array(arrays, "mean", kind="f", shape=(None,), finite=True, owner=owner)
        d = mean.shape[0]
        scale = stored_array(arrays, "scale", kind="f", shape=(d,), finite=True, owner=owner)
        if d == 0 or np.any(scale <= 0):
            raise DataError(f"The stored {owner} needs d >= 1 features with positive scales.")
        coef = stored_array(arrays, "coef", kind="f", shape=(1, d), finite=True, owner=owner)
        b = stored_array(arrays, "intercept", kind="f", shape=(1,), finite=True, owner=owner)
        # The decision's slope in the raw input, Σ|coef_j / scale_j|: where it overflows,
        # most inputs give an infinite or NaN decision.
        with np.errstate(over="ignore", divide="ignore"):
            slope = float(np.sum(np.abs(coef[0]) / scale))
        if not math.isfinite(slope):
            raise DataError(f"The stored {owner}'s decision is unbounded in float64: "
                            "Σ|coef / scale| overflows.")
        return cls(mean=mean, scale=scale, coef=coef, intercept=float(b[0]))


class PrefixLogisticClassifier(EncodedPrefixMixin, EarlyPredictionMixin, ClassifierMixin,
                               BaseEstimator):
    """Prefix statistics and a balanced logistic regression per τ.

    Parameters
    ----------
    taus : sequence of float, default (0.1, 0.2, …, 1.0)
        Observation fractions to fit one regression each for.
    channels : {"all", "selected"}, default "all"
        "all": statistics of every raw channel after EWMA + training z-score (4·M
        columns). "selected": of the m χ²-selected encodings (4·m columns).
    C : float, default 1.0
        Inverse L2 regularisation strength of the logistic regression.
    max_iter : int, default 1000
    n_features : int or None
        m for ``channels="selected"``; None takes ``features.n_selected`` (10).
    preprocess : PreprocessConfig, optional
    features : FeatureConfig, optional
        Only its selection settings matter, and only for ``channels="selected"``.
    channel_names : sequence of str, optional
        Names of the M raw channels, recorded so predictions can match data by name.
    sample_rate_hz : float, optional
        Rate of the training data, recorded so data at another rate are refused.
    random_state : int or None
        Passed to LogisticRegression (lbfgs is deterministic; kept for uniformity).

    Attributes
    ----------
    feature_extractor_ : FeatureExtractor
        Fitted on the training events only.
    taus_ : ndarray of shape (n_taus,)
    models_ : list of LogisticState, one per τ
        The coefficients of StandardScaler → LogisticRegression(class_weight="balanced").
    statistic_names_ : list of str
        ``<statistic>:<column>`` for the 4·C descriptor columns.
    classes_ : ndarray ``[0, 1]``
    n_channels_in_ : int
    channel_names_in_ : ndarray of str or None
    sample_rate_hz_ : float or None

    Examples
    --------
    >>> rng = np.random.default_rng(0)
    >>> y = np.array([0, 1] * 10)
    >>> X = [rng.normal(size=(12, 3)) + 2.0 * label * (np.arange(3) == 1) for label in y]
    >>> clf = PrefixLogisticClassifier(taus=(0.5, 1.0)).fit(X, y)
    >>> clf.predict(X[:4]).tolist(), clf.predict([x[:6] for x in X[:4]], tau=0.5).tolist()
    ([0, 1, 0, 1], [0, 1, 0, 1])
    """

    _parameter_constraints: ClassVar[dict[str, Constraint]] = constraints(
        "taus", "n_features", "preprocess", "features", "channel_names", "sample_rate_hz",
        "random_state",
        channels=choice("all", "selected"), C=number_in(0.0, 1e12),
        max_iter=int_in(1, 10_000_000))

    def __init__(
        self,
        taus: Sequence[float] = PAPER_TAUS,
        channels: str = "all",
        C: float = 1.0,
        max_iter: int = 1000,
        n_features: int | None = None,
        preprocess: PreprocessConfig | None = None,
        features: FeatureConfig | None = None,
        channel_names: Sequence[str] | None = None,
        sample_rate_hz: float | None = None,
        random_state: int | None = None,
    ) -> None:
        self.taus = taus
        self.channels = channels
        self.C = C
        self.max_iter = max_iter
        self.n_features = n_features
        self.preprocess = preprocess
        self.features = features
        self.channel_names = channel_names
        self.sample_rate_hz = sample_rate_hz
        self.random_state = random_state

    _fitted_attributes = _FITTED

    def _extractor(self, n_channels: int) -> Any:
        if check_choice(self.channels, "channels", ("all", "selected")) == "selected":
            return make_feature_extractor(self.preprocess, self.features, self.n_features,
                                          self.channel_names)
        return raw_channel_extractor(self.preprocess, n_channels, self.channel_names)

    def _statistics(self, encoded: Sequence[FloatArray]) -> FloatArray:
        """`statistics_rows` of the encoded prefixes."""
        return statistics_rows(encoded)

    def fit(self, X: Sequence[Any], y: Any, groups: Any = None) -> PrefixLogisticClassifier:
        """Fit the preprocessing and one logistic regression per τ.

        Parameters
        ----------
        X : sequence of ndarray of shape (L_k, M)
            Training event matrices X_k, full length, raw channels.
        y : array-like of int, shape (n_events,)
            1 = turn-giving, 0 = turn-keeping.
        groups : array-like, optional
            Accepted for a uniform interface; not used (no hyper-parameter search).

        Returns
        -------
        self
        """
        self._check_parameters()
        taus = fitted_taus(self.taus)
        try:
            C = float(self.C)
        except (TypeError, ValueError):
            C = float("nan")
        if not np.isfinite(C) or C <= 0:
            raise ConfigError(f"The 'C' parameter must be a float in the range (0.0, inf). "
                              f"Got {self.C!r}.")
        events = check_raw_events(X)
        labels = check_labels(y, len(events))
        if np.unique(labels).size < 2:
            raise DataError(f"y holds only class {int(labels[0])}; a logistic regression needs "
                            "training events of both classes (1 = give, 0 = keep).")
        extractor = self._extractor(events[0].shape[1]).fit(events, labels)
        models = []
        # Every τ-prefix encoded from its own samples, each event smoothed and filtered once.
        for encoded in extractor.transform_prefixes(events, taus):
            stats = self._statistics(encoded)
            model = Pipeline([
                ("scale", StandardScaler()),
                ("lr", LogisticRegression(C=C, class_weight="balanced",
                                          max_iter=self.max_iter,
                                          random_state=self.random_state)),
            ])
            models.append(LogisticState.from_pipeline(model.fit(stats, labels)))
        columns = list(extractor.get_feature_names_out())
        self.feature_extractor_ = extractor
        self.taus_ = taus
        self.models_ = models
        self.statistic_names_ = [f"{s}:{c}" for s in STATISTICS for c in columns]
        self._record_input(events, self.channel_names, self.sample_rate_hz)
        return self

    def transform_statistics(self, X: Sequence[Any]) -> FloatArray:
        """The 4·C prefix statistics of each observed event, shape (n_events, 4·C)."""
        check_fitted(self, _FITTED)
        events = check_raw_events(X, self.n_channels_in_)
        return self._statistics(self.feature_extractor_.transform(events))

    def _fitted_taus(self) -> np.ndarray:
        check_fitted(self, _FITTED)
        return self.taus_

    def _model(self, tau: float) -> LogisticState:
        return self.models_[int(np.flatnonzero(self.taus_ == tau)[0])]

    def _predict_encoded(self, encoded: list[FloatArray], tau: float) -> tuple[np.ndarray,
                                                                               FloatArray]:
        """The regression fitted at τ on the prefix statistics: its labels and probabilities."""
        model = self._model(tau)
        stats = self._statistics(encoded)
        return model.predict(stats).astype(np.int64), model.predict_proba(stats)

    def decision_function(self, X: Sequence[Any], tau: float | None = None) -> FloatArray:
        """Log-odds of give of observed events at τ (τ = 1.0 when None), shape (n_events,)."""
        model = self._model(self._resolve_tau(tau))
        return model.decision_function(self.transform_statistics(X))

    # -- stored state (model files: cttm.models.persist) -------------------------------
    def model_state(self) -> tuple[dict[str, Any], dict[str, np.ndarray]]:
        """(meta, arrays): extractor and per-τ logistic coefficients."""
        from cttm.models._state import input_meta, prefixed

        check_fitted(self, _FITTED)
        arrays = {**prefixed("extractor/", self.feature_extractor_.to_arrays()),
                  "taus": np.asarray(self.taus_, dtype=np.float64)}
        for t, state in enumerate(self.models_):
            arrays.update(prefixed(f"lr{t}/", state.to_arrays()))
        return input_meta(self), arrays

    @classmethod
    def from_model_state(cls, params: dict[str, Any], meta: dict[str, Any],
                         arrays: dict[str, np.ndarray]) -> PrefixLogisticClassifier:
        """A fitted model from `model_state` output and its parameters (DataError if the
        pieces disagree)."""
        from cttm._validation import stored_array
        from cttm.models._state import restore_inputs, stored_taus, sub_arrays

        model = cls(**params)
        channels = stored_array(arrays, "extractor/channels", kind="U", shape=(None,),
                                owner="feature extractor")
        spec = model._extractor(channels.shape[0])
        ex = FeatureExtractor.from_arrays(sub_arrays(arrays, "extractor/"),
                                          **spec.get_params())
        columns = list(ex.get_feature_names_out())
        taus = stored_taus(arrays, fitted_taus(model.taus))
        models = [LogisticState.from_arrays(sub_arrays(arrays, f"lr{t}/"))
                  for t in range(taus.size)]
        if any(s.mean.shape[0] != 4 * len(columns) for s in models):
            raise DataError(f"The stored logistic regressions do not take the "
                            f"{4 * len(columns)} prefix statistics.")
        restore_inputs(model, meta, ex.n_channels_in_)
        model.feature_extractor_ = ex
        model.taus_ = taus
        model.models_ = models
        model.statistic_names_ = [f"{s}:{c}" for s in STATISTICS for c in columns]
        model.classes_ = np.array([0, 1])
        return model
