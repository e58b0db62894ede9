"""Pieces the baseline estimators share: raw-input checks, feature extractors, templates.

The τ-prefix rule itself lives in `cttm._prefix` (foundation), the early-prediction
contract in `cttm.models._contract`.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence
from typing import Any

import numpy as np

from cttm._types import FloatArray
from cttm._validation import check_events, check_positive_int, check_taus
from cttm.config import FeatureConfig, PreprocessConfig
from cttm.exceptions import ConfigError, DataError
from cttm.features import FeatureExtractor
from cttm.models._contract import resolve_seed

__all__ = [
    "check_raw_events",
    "make_feature_extractor",
    "fitted_taus",
    "TemplateVoteMixin",
    "check_class_counts",
    "draw_templates",
]

RAW_HINT = "Pass the same raw channels, in the same order, as in fit."
# Training events a template method predicts for its inner validation: enough to choose
# an early-decision threshold, few enough not to double the cost of SNN-PNG's matching.
INNER_VALIDATION_EVENTS = 100


def fitted_taus(taus: Any) -> np.ndarray:
    """The `taus` constructor parameter, validated (strictly increasing, in (0, 1])."""
    return check_taus(taus)


def check_raw_events(X: Any, n_channels: int | None = None) -> list[FloatArray]:
    """Validate raw event matrices; with `n_channels`, also the channel count seen in fit."""
    return check_events(X, n_channels=n_channels, fitted_hint=RAW_HINT)


def make_feature_extractor(
    preprocess: PreprocessConfig | None,
    features: FeatureConfig | None,
    n_features: int | None,
    channel_names: Sequence[str] | None,
) -> FeatureExtractor:
    """An unfitted FeatureExtractor; `n_features`, when given, overrides ``n_selected``.

    A fixed encoding list (``FeatureConfig.fixed_features``) fixes m itself, so
    `n_features` is ignored then.
    """
    feat = FeatureConfig() if features is None else features
    if not isinstance(feat, FeatureConfig):
        raise ConfigError(
            f"The 'features' parameter must be a FeatureConfig or None. Got "
            f"{type(feat).__name__}."
        )
    if n_features is not None and feat.fixed_features is None:
        feat = dataclasses.replace(feat, n_selected=check_positive_int(n_features, "n_features"))
    return FeatureExtractor(preprocess=preprocess, features=feat, channel_names=channel_names)


def check_class_counts(labels: np.ndarray, n_neighbors: int) -> None:
    """A k-nearest-template rule needs at least k training events of each class."""
    counts = np.bincount(labels, minlength=2)
    if np.any(counts < n_neighbors):
        raise DataError(
            f"y has {counts[0]} keep and {counts[1]} give events; n_neighbors={n_neighbors} "
            f"needs at least {n_neighbors} of each class."
        )


def draw_templates(labels: np.ndarray, n_templates: int, random_state: int | None) -> np.ndarray:
    """Seeded random templates: up to `n_templates` training events per class (§V-C: 20).

    DTW-kNN and SNN-PNG both call this, so with the same seed they use one template set.
    Returns the sorted indices of the keep templates, then of the give templates.
    """
    rng = np.random.default_rng(random_state)
    chosen = []
    for c in (0, 1):
        members = np.flatnonzero(labels == c)
        size = min(n_templates, members.size)
        chosen.append(np.sort(rng.choice(members, size=size, replace=False)))
    return np.concatenate(chosen)


class TemplateVoteMixin:
    """The early-prediction hook and `decision_function` of a nearest-template classifier.

    The subclass supplies `_class_evidence(X, tau)` → (n, 2): how strongly each event
    supports keep (column 0) and give (column 1), larger meaning more support, e.g. the
    summed similarity to the class's nearest templates (SNN-PNG) or the distance to the
    *other* class's (DTW). Then P(give) = e_give / (e_keep + e_give) (0.5 when both are 0),
    decision = e_give − e_keep, and the prediction is give when e_give > e_keep (ties →
    keep), so `predict` is the argmax of `predict_proba` (ties aside). The probabilities
    are not calibrated; they are monotone in the evidence ratio.
    """

    def _class_evidence(self, X: Sequence[Any], tau: float | None) -> FloatArray:
        raise NotImplementedError  # pragma: no cover - every subclass defines it

    def _predict_tau(self, X: list[FloatArray], tau: float) -> tuple[np.ndarray, FloatArray]:
        """Nearest-template vote on observed prefixes compared with template prefixes at τ."""
        return self._vote(self._class_evidence(X, tau))

    @staticmethod
    def _vote(e: FloatArray) -> tuple[np.ndarray, FloatArray]:
        """Labels and probabilities from class evidence e (n, 2), the rule above."""
        total = e.sum(axis=1)
        give = np.where(total > 0, e[:, 1] / np.where(total > 0, total, 1.0), 0.5)
        labels = (e[:, 1] > e[:, 0]).astype(np.int64)
        return labels, np.column_stack([1.0 - give, give])

    def inner_predictions(self, X: Any, y: Any, groups: Any, taus: Sequence[float]) -> tuple[
            np.ndarray, np.ndarray, FloatArray]:
        """Predictions of training events that are not templates (no refit needed).

        A seeded sample of at most `INNER_VALIDATION_EVENTS` of them: for a template
        method, an event that is not a template is out of sample (only the feature
        extractor's statistics and selection saw it). See
        `EarlyPredictionMixin.inner_predictions`.
        """
        n = len(X)
        candidates = np.setdiff1d(np.arange(n), self.template_indices_)  # type: ignore[attr-defined]
        rng = np.random.default_rng(resolve_seed(getattr(self, "random_state", None)))
        if candidates.size > INNER_VALIDATION_EVENTS:
            candidates = np.sort(rng.choice(candidates, INNER_VALIDATION_EVENTS, replace=False))
        labels, proba = self.predict_with_proba_taus(  # type: ignore[attr-defined]
            [X[i] for i in candidates], taus)
        return candidates, labels, proba

    def decision_function(self, X: Sequence[Any], tau: float | None = None) -> FloatArray:
        """e_give − e_keep: positive when the give templates are nearer. Shape (n_events,)."""
        e = self._class_evidence(X, self._resolve_tau(tau))  # type: ignore[attr-defined]
        return e[:, 1] - e[:, 0]
