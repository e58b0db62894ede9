"""tslearn's NonMyopicEarlyClassifier (Dachraoui, Bondu & Cornuéjols, ECML PKDD 2015),
in-process: the cost-based early classifier that decides itself when to stop.

It clusters the training events (k-means, Euclidean), fits one classifier per time point
t = 1 … Q (1-nearest neighbour, Euclidean: tslearn's default) and estimates, per cluster,
each classifier's confusion on held-out half of the training events. An incoming prefix
is then classified at the first t where the expected cost of deciding now, P(error) plus
the cost of the time waited, is not above that of waiting for any later t. tslearn's time
cost is ``cost_time_parameter · t`` in points; here ``time_cost / Q`` per point, so that
waiting for the whole event costs `time_cost` misclassifications (1 by default), whatever
Q is.

Every event is put on Q grid points (`cttm.anchors._common`), on the same encoding as
prefix-lr. Two answers per held-out event:

- `own_early_decisions`: its decision on the whole event's Q points (tslearn cuts them
  itself): the label and τ = t / Q of the point where it decided;
- the per-τ rows of the contract: its classifier at point m_τ on the τ-prefix alone
  (probabilities: the 1-NN's vote, 0 or 1).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
from sklearn.base import BaseEstimator, ClassifierMixin

from cttm._types import FloatArray
from cttm._validation import check_fitted, check_labels, check_positive_int
from cttm.anchors._common import grid_lengths, identity_extractor, series_length, stack_series
from cttm.config import PAPER_TAUS, PreprocessConfig
from cttm.exceptions import ConfigError, DataError, OptionalDependencyError
from cttm.models._common import check_raw_events, fitted_taus
from cttm.models._contract import EarlyPredictionMixin, EncodedPrefixMixin, resolve_seed

__all__ = ["NonMyopicClassifier", "tslearn_early"]

_FITTED = ("feature_extractor_", "model_", "taus_", "n_channels_in_")


def tslearn_early() -> Any:
    """tslearn's NonMyopicEarlyClassifier class (OptionalDependencyError without tslearn)."""
    import warnings

    try:
        with warnings.catch_warnings():
            # tslearn warns at import that h5py (its HDF5 model files) is absent: unused here
            warnings.filterwarnings("ignore", message="h5py not installed")
            from tslearn.early_classification import NonMyopicEarlyClassifier
    except ImportError:
        raise OptionalDependencyError(
            "The method 'nonmyopic' needs tslearn: pip install 'cttm[anchors]' (or "
            "'tslearn>=0.6')") from None
    return NonMyopicEarlyClassifier


class NonMyopicClassifier(EncodedPrefixMixin, EarlyPredictionMixin, ClassifierMixin,
                          BaseEstimator):
    """tslearn's NonMyopicEarlyClassifier under the early-prediction contract.

    Parameters
    ----------
    taus : sequence of float, default (0.1, …, 1.0)
    n_clusters : int, default 2
        tslearn's default.
    lamb : float, default 1.0
        tslearn's λ of the cluster membership P(c_k | prefix) (its default).
    time_cost : float, default 1.0
        The cost of waiting for the whole event, in misclassifications.
    n_timepoints : int or None
        Q; None takes the longest training event.
    preprocess : PreprocessConfig, optional
    channel_names, sample_rate_hz
    random_state : int or None
        The k-means and the half split's seed.

    Attributes
    ----------
    model_ : tslearn NonMyopicEarlyClassifier
    n_points_ : int
    """

    _fitted_attributes = _FITTED

    def __init__(self, taus: Sequence[float] = PAPER_TAUS, n_clusters: int = 2,
                 lamb: float = 1.0, time_cost: float = 1.0, n_timepoints: int | None = None,
                 preprocess: PreprocessConfig | None = None,
                 channel_names: Sequence[str] | None = None,
                 sample_rate_hz: float | None = None, random_state: int | None = None) -> None:
        self.taus = taus
        self.n_clusters = n_clusters
        self.lamb = lamb
        self.time_cost = time_cost
        self.n_timepoints = n_timepoints
        self.preprocess = preprocess
        self.channel_names = channel_names
        self.sample_rate_hz = sample_rate_hz
        self.random_state = random_state

    def fit(self, X: Sequence[Any], y: Any, groups: Any = None) -> NonMyopicClassifier:
        """Fit the encoding, then tslearn's classifier on the training events' Q points.

        Parameters
        ----------
        X : sequence of ndarray of shape (L_k, M)
        y : array-like of int, shape (n_events,)
        groups : array-like, optional
            Not used.

        Returns
        -------
        self
        """
        taus = fitted_taus(self.taus)
        n_clusters = check_positive_int(self.n_clusters, "n_clusters")
        costs = {}
        for name in ("lamb", "time_cost"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int | float | np.number) \
                    or not np.isfinite(value) or value < 0:
                raise ConfigError(f"The '{name}' parameter must be a finite number >= 0. "
                                  f"Got {value!r}.")
            costs[name] = float(value)
        early = tslearn_early()
        events = check_raw_events(X)
        labels = check_labels(y, len(events))
        if np.unique(labels).size < 2:
            raise DataError(f"y holds only class {int(labels[0])}; the early classifier "
                            "needs training events of both classes (1 = give, 0 = keep).")
        q = series_length(self.n_timepoints, [e.shape[0] for e in events], taus)
        extractor = identity_extractor(self.preprocess, self.channel_names,
                                       events[0].shape[1]).fit(events, labels)
        series = stack_series(extractor.transform(events), q, channels_first=False)
        model = early(n_clusters=n_clusters, lamb=costs["lamb"],
                      cost_time_parameter=costs["time_cost"] / q, min_t=1,
                      random_state=resolve_seed(self.random_state))
        try:
            model.fit(series, labels)
        except ValueError as exc:
            raise DataError(f"tslearn's NonMyopicEarlyClassifier cannot be fitted on these "
                            f"{len(events)} events ({exc}); it splits them in halves "
                            f"stratified by {n_clusters} clusters, each needing 2+ "
                            "events.") from None
        self.feature_extractor_ = extractor
        self.taus_ = taus
        self.n_points_ = q
        self.grid_lengths_ = grid_lengths(taus, q)
        self.model_ = model
        self._record_input(events, self.channel_names, self.sample_rate_hz)
        return self

    def _fitted_taus(self) -> np.ndarray:
        check_fitted(self, _FITTED)
        return self.taus_

    def _predict_encoded(self, encoded: list[FloatArray], tau: float) -> tuple[np.ndarray,
                                                                               FloatArray]:
        """The classifier at point m_τ on the τ-prefixes' m_τ points."""
        m = int(self.grid_lengths_[int(np.flatnonzero(self.taus_ == tau)[0])])
        classifier = self.model_.classifiers_[m]
        proba = np.asarray(classifier.predict_proba(
            stack_series(encoded, m, channels_first=False)), dtype=np.float64)
        give = proba[:, int(np.flatnonzero(np.asarray(classifier.classes_) == 1)[0])]
        labels = np.asarray(classifier.predict(stack_series(encoded, m, channels_first=False)))
        return labels.astype(np.int64), np.column_stack([1.0 - give, give])

    def own_early_decisions(self, X: Any) -> tuple[np.ndarray, np.ndarray]:
        """Its own decision on each whole event: the label and τ = t / Q it decided at.

        Returns
        -------
        labels : ndarray of int, shape (n_events,)
        taus : ndarray of float, shape (n_events,)
        """
        events = self._checked_events(X)
        series = stack_series(self.feature_extractor_.transform(events), self.n_points_,
                              channels_first=False)
        labels, times = self.model_.predict_class_and_earliness(series)
        return (np.asarray(labels, dtype=np.int64),
                np.asarray(times, dtype=np.float64) / self.n_points_)

    def fold_info(self) -> dict[str, Any]:
        """The grid and tslearn's version, for results.json."""
        from importlib import metadata

        return {"n_points": int(self.n_points_), "tslearn": metadata.version("tslearn")}
