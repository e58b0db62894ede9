"""Percentile quantiser: continuous features → V discrete levels (§IV-B, docs/methods.md §3).

Per feature, the fences r1 and r99 are the 1st and 99th percentiles of the training frames
(numpy's default linear interpolation); a sample s maps to

    q = int((s − r1) / (r99 − r1) · V), clipped to [0, V − 1].

``int`` truncates towards zero while ``floor`` rounds down; they differ only on (−1, 0),
which the clip sends to 0 either way, so the code uses floor.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
from sklearn.base import BaseEstimator, TransformerMixin

from cttm._types import FloatArray, IntArray
from cttm._validation import check_choice, check_events, check_fitted, check_positive_int
from cttm.config import QuantizeConfig
from cttm.exceptions import ConfigError, DataError

__all__ = ["PercentileQuantizer", "quantize_levels"]

_FITTED = ("low_", "high_", "constant_", "n_features_in_")


def quantize_levels(
    values: FloatArray,
    low: FloatArray,
    high: FloatArray,
    n_levels: int,
    constant: Any = None,
) -> IntArray:
    """Levels q of `values` given per-feature fences (the formula of §IV-B).

    Parameters
    ----------
    values : ndarray of shape (L, m)
    low, high : ndarray of shape (m,)
        Fences r1 and r99 per feature.
    n_levels : int
        V.
    constant : ndarray of bool, shape (m,), optional
        Features whose fences coincide; they map to the middle level V // 2.

    Returns
    -------
    ndarray of int64, shape (L, m), values in [0, V − 1]

    Examples
    --------
    >>> quantize_levels(np.array([[0.0], [0.5], [1.0], [-3.0]]), np.array([0.0]),
    ...                 np.array([1.0]), 40).ravel().tolist()
    [0, 20, 39, 0]
    """
    v = np.asarray(values, dtype=np.float64)
    low = np.asarray(low, dtype=np.float64)
    high = np.asarray(high, dtype=np.float64)
    const = np.zeros(low.shape, dtype=bool) if constant is None else np.asarray(constant, bool)
    span = np.where(const, 1.0, high - low)
    with np.errstate(over="ignore", invalid="ignore"):
        q = np.floor((v - low) / span * n_levels)
    q = np.clip(q, 0, n_levels - 1).astype(np.int64)
    if const.any():
        q[:, const] = n_levels // 2
    return q


class PercentileQuantizer(TransformerMixin, BaseEstimator, auto_wrap_output_keys=None):
    """Quantise each feature into V levels between its training percentiles (§IV-B).

    Parameters
    ----------
    n_levels : int, default 40
        V.
    low_percentile, high_percentile : float, default 1 and 99
        The fences r1, r99 as percentiles of the training frames.
    constant_feature : {"error", "middle"}, default "error"
        What to do with a feature whose fences coincide (r99 = r1): raise a DataError
        naming it, or map every sample of it to level V // 2.
    feature_names : sequence of str, optional
        Names used in messages (e.g. ``FeatureExtractor.selected_names_``); default
        ``feature0 …``.

    Attributes
    ----------
    low_, high_ : ndarray of shape (m,)
        Fences r1 and r99 per feature.
    constant_ : ndarray of bool, shape (m,)
        Features with r99 = r1 (only when ``constant_feature="middle"``).
    n_features_in_ : int
        m.
    feature_names_in_ : ndarray of str, shape (m,)

    Examples
    --------
    >>> X = [np.arange(101, dtype=float)[:, None]]
    >>> qz = PercentileQuantizer(n_levels=4, low_percentile=0, high_percentile=100).fit(X)
    >>> qz.transform([np.array([[0.0], [30.0], [99.0], [500.0]])])[0].ravel().tolist()
    [0, 1, 3, 3]
    """

    def __init__(
        self,
        n_levels: int = 40,
        low_percentile: float = 1.0,
        high_percentile: float = 99.0,
        constant_feature: str = "error",
        feature_names: Sequence[str] | None = None,
    ) -> None:
        self.n_levels = n_levels
        self.low_percentile = low_percentile
        self.high_percentile = high_percentile
        self.constant_feature = constant_feature
        self.feature_names = feature_names

    @classmethod
    def from_config(
        cls, config: QuantizeConfig, feature_names: Sequence[str] | None = None
    ) -> PercentileQuantizer:
        """A quantiser with the V, fences and constant-feature policy of `config`."""
        return cls(
            n_levels=config.n_levels,
            low_percentile=config.low_percentile,
            high_percentile=config.high_percentile,
            constant_feature=config.constant_feature,
            feature_names=feature_names,
        )

    def _check_params(self) -> int:
        n_levels = check_positive_int(self.n_levels, "n_levels", minimum=2)
        try:
            low, high = float(self.low_percentile), float(self.high_percentile)
        except (TypeError, ValueError):
            raise ConfigError(
                "The 'low_percentile' and 'high_percentile' parameters must be numbers. Got "
                f"{self.low_percentile!r}, {self.high_percentile!r}."
            ) from None
        if not 0.0 <= low < high <= 100.0:
            raise ConfigError(
                "Percentile fences must satisfy 0 <= low_percentile < high_percentile <= 100. "
                f"Got low_percentile={self.low_percentile}, "
                f"high_percentile={self.high_percentile}."
            )
        check_choice(self.constant_feature, "constant_feature", ("error", "middle"))
        return n_levels

    def _names(self, m: int) -> list[str]:
        if self.feature_names is None:
            return [f"feature{i}" for i in range(m)]
        names = [str(n) for n in self.feature_names]
        if isinstance(self.feature_names, str) or len(names) != m:
            raise DataError(
                f"feature_names must name each of the {m} features. Got {self.feature_names!r}."
            )
        return names

    def fit(self, X: Sequence[Any], y: Any = None) -> PercentileQuantizer:
        """Fit the fences r1, r99 of each feature on training frames.

        Parameters
        ----------
        X : sequence of ndarray of shape (L_k, m)
            Training events (e.g. `FeatureExtractor.transform` output).
        y : ignored

        Returns
        -------
        self
        """
        n_levels = self._check_params()
        events = check_events(X)
        names = self._names(events[0].shape[1])
        frames = np.concatenate(events, axis=0)
        low = np.percentile(frames, float(self.low_percentile), axis=0)
        high = np.percentile(frames, float(self.high_percentile), axis=0)
        constant = ~(high > low)
        if constant.any() and self.constant_feature == "error":
            j = int(np.flatnonzero(constant)[0])
            raise DataError(
                f"Feature {names[j]!r} (column {j}) is constant between its fences on the "
                f"training frames (r{self.low_percentile:g} = r{self.high_percentile:g} = "
                f"{low[j]:g}), so it cannot be quantised. Drop it, or pass "
                f"constant_feature='middle' to map it to level {n_levels // 2}."
            )
        self.low_ = low
        self.high_ = high
        self.constant_ = constant
        self.n_features_in_ = frames.shape[1]
        self.feature_names_in_ = np.asarray(names, dtype=object)
        return self

    def transform(self, X: Sequence[Any]) -> list[IntArray]:
        """Levels q ∈ [0, V − 1] of each event (or prefix): a per-sample map, so causal.

        Parameters
        ----------
        X : sequence of ndarray of shape (L_k, m)

        Returns
        -------
        list of ndarray of int64, shape (L_k, m)
        """
        check_fitted(self, _FITTED)
        n_levels = self._check_params()
        events = check_events(
            X, n_channels=self.n_features_in_,
            fitted_hint="Did you apply the same PercentileQuantizer?",
            estimator_name=type(self).__name__,
        )
        # One elementwise pass over all frames (the same levels as event by event, without
        # a numpy round per event), split back into events.
        levels = quantize_levels(np.concatenate(events), self.low_, self.high_, n_levels,
                                 self.constant_)
        return np.split(levels, np.cumsum([x.shape[0] for x in events])[:-1])

    def fit_transform(self, X: Sequence[Any], y: Any = None, **fit_params: Any) -> list[IntArray]:
        """`fit(X)` then `transform(X)`."""
        return self.fit(X, y, **fit_params).transform(X)

    def get_feature_names_out(self, input_features: Any = None) -> np.ndarray:
        """The feature names (quantising keeps columns)."""
        check_fitted(self, _FITTED)
        return self.feature_names_in_.copy()

    # -- stored state (model files) ------------------------------------------------------
    def to_arrays(self) -> dict[str, np.ndarray]:
        """The fitted fences as named arrays, for model files (see `from_arrays`)."""
        check_fitted(self, _FITTED)
        return {
            "low": np.asarray(self.low_, dtype=np.float64),
            "high": np.asarray(self.high_, dtype=np.float64),
            "constant": np.asarray(self.constant_, dtype=bool),
            "features": np.asarray([str(n) for n in self.feature_names_in_], dtype=np.str_),
        }

    @classmethod
    def from_arrays(cls, arrays: Any, **params: Any) -> PercentileQuantizer:
        """A fitted quantiser from `to_arrays` output and the constructor `params`.

        Every array is checked (DataError): m fences, finite, r99 > r1 where not constant.
        """
        from cttm._validation import stored_array

        qu = cls(**params)
        qu._check_params()
        owner = "quantiser"
        names = stored_array(arrays, "features", kind="U", shape=(None,), owner=owner)
        m = names.shape[0]
        low = stored_array(arrays, "low", kind="f", shape=(m,), finite=True, owner=owner)
        high = stored_array(arrays, "high", kind="f", shape=(m,), finite=True, owner=owner)
        constant = stored_array(arrays, "constant", kind="b", shape=(m,), owner=owner)
        if m == 0 or np.any(~constant & ~(high > low)):
            raise DataError(f"The stored {owner} needs m >= 1 features with high > low fences "
                            "(or marked constant).")
        if qu.feature_names is not None and [str(n) for n in qu.feature_names] != names.tolist():
            raise DataError(f"The stored {owner}'s feature names differ from its "
                            "'feature_names' parameter.")
        qu.low_, qu.high_, qu.constant_ = low, high, constant
        qu.n_features_in_ = m
        qu.feature_names_in_ = np.asarray(names.tolist(), dtype=object)
        return qu
