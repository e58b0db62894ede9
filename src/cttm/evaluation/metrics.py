"""Classification and earliness metrics of early turn-taking prediction (§V-C).

F1 of the turn-giving class is the paper's measure; macro-F1 and balanced accuracy are
reported beside it because an all-"give" predictor scores a high F1(give) on data where
giving dominates. The early-decision policy follows early time-series classification
(aeon's TEASER): an event is decided at the first τ whose top class probability reaches a
threshold, and accuracy and earliness are combined by their harmonic mean.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from sklearn.metrics import (
    balanced_accuracy_score,
    confusion_matrix,
    f1_score,
    precision_score,
    recall_score,
)

from cttm.exceptions import DataError

__all__ = [
    "EARLY_THRESHOLDS",
    "all_give_f1",
    "choose_early_threshold",
    "classification_metrics",
    "early_decisions",
    "early_decision_sweep",
    "harmonic_mean_accuracy_earliness",
]


def classification_metrics(y_true: np.ndarray, y_pred: np.ndarray) -> dict[str, object]:
    """F1(give), macro-F1, balanced accuracy, precision, recall and the confusion matrix.

    The confusion matrix is [[keep→keep, keep→give], [give→keep, give→give]].
    """
    y_true = np.asarray(y_true)
    y_pred = np.asarray(y_pred)
    if y_true.shape != y_pred.shape:
        raise DataError(f"y_true {y_true.shape} and y_pred {y_pred.shape} differ in shape.")
    kw = {"zero_division": 0}
    return {
        "f1_give": float(f1_score(y_true, y_pred, pos_label=1, **kw)),
        "macro_f1": float(f1_score(y_true, y_pred, average="macro", labels=[0, 1], **kw)),
        "balanced_accuracy": float(balanced_accuracy_score(y_true, y_pred))
        if len(np.unique(y_true)) > 1 else float(np.mean(y_true == y_pred)),
        "precision": float(precision_score(y_true, y_pred, pos_label=1, **kw)),
        "recall": float(recall_score(y_true, y_pred, pos_label=1, **kw)),
        "accuracy": float(np.mean(y_true == y_pred)),
        "confusion": confusion_matrix(y_true, y_pred, labels=[0, 1]).tolist(),
    }


def all_give_f1(y_true: np.ndarray) -> float:
    """F1(give) of the floor predictor that always says "give": 2p / (1 + p)."""
    p = float(np.mean(np.asarray(y_true) == 1))
    return 2 * p / (1 + p) if p > 0 else 0.0


def harmonic_mean_accuracy_earliness(accuracy: float, earliness: float) -> float:
    """TEASER's HM = 2·acc·(1 − earliness) / (acc + 1 − earliness)."""
    denom = accuracy + (1.0 - earliness)
    return 0.0 if denom == 0 else 2.0 * accuracy * (1.0 - earliness) / denom


def early_decisions(
    proba: np.ndarray, taus: Sequence[float], threshold: float,
    labels: np.ndarray | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """Decide each event at the first τ whose max class probability ≥ threshold.

    Parameters
    ----------
    proba : ndarray of shape (n_taus, n_events, 2)
        P(keep), P(give) of every event at every τ, in increasing τ.
    taus : sequence of float
    threshold : float
    labels : ndarray of shape (n_taus, n_events), optional
        The estimator's own predictions; the decision is its label at the decision point
        (an SVM's sign can differ from the argmax of calibrated probabilities). Default:
        the argmax of `proba`.

    Returns
    -------
    decision : ndarray of shape (n_events,), int
        The predicted class at the decision point (the last τ when never confident).
    decided_tau : ndarray of shape (n_events,), float
    """
    proba = np.asarray(proba, dtype=np.float64)
    taus_arr = np.asarray(taus, dtype=np.float64)
    if proba.ndim != 3 or proba.shape[0] != taus_arr.size or proba.shape[2] != 2:
        raise DataError(
            f"proba must have shape (n_taus={taus_arr.size}, n_events, 2). Got {proba.shape}."
        )
    confident = proba.max(axis=2) >= threshold  # (n_taus, n_events)
    confident[-1] = True
    first = np.argmax(confident, axis=0)
    events = np.arange(proba.shape[1])
    if labels is None:
        decision = np.argmax(proba[first, events], axis=1)
    else:
        labels = np.asarray(labels)
        if labels.shape != proba.shape[:2]:
            raise DataError(f"labels must have shape {proba.shape[:2]}. Got {labels.shape}.")
        decision = labels[first, events]
    return decision.astype(np.int64), taus_arr[first]


EARLY_THRESHOLDS = tuple(float(t) for t in np.round(np.arange(0.5, 1.0001, 0.05), 2))


def early_decision_sweep(
    y_true: np.ndarray,
    proba: np.ndarray,
    taus: Sequence[float],
    thresholds: Sequence[float] = EARLY_THRESHOLDS,
    labels: np.ndarray | None = None,
) -> list[dict[str, float]]:
    """Accuracy, F1(give), mean earliness and their harmonic mean per threshold.

    `labels` (n_taus, n_events), when given, are the labels decided on (see
    `early_decisions`); the threshold always applies to the top class probability.
    """
    rows = []
    y_true = np.asarray(y_true)
    for thr in thresholds:
        decision, when = early_decisions(proba, taus, float(thr), labels)
        acc = float(np.mean(decision == y_true))
        earliness = float(np.mean(when))
        rows.append({
            "threshold": float(thr),
            "accuracy": acc,
            "f1_give": float(f1_score(y_true, decision, pos_label=1, zero_division=0)),
            "earliness": earliness,
            "harmonic_mean": harmonic_mean_accuracy_earliness(acc, earliness),
        })
    return rows


def choose_early_threshold(
    y_true: np.ndarray,
    proba: np.ndarray,
    taus: Sequence[float],
    labels: np.ndarray | None = None,
    thresholds: Sequence[float] = EARLY_THRESHOLDS,
) -> float:
    """The threshold with the best HM of accuracy and 1 − earliness on the given events.

    Meant for *training* subjects' out-of-sample predictions (an outer fold's inner
    validation): the chosen threshold is then applied, unchanged, to the held-out subject.
    Ties go to the lowest threshold (the earliest decisions).
    """
    rows = early_decision_sweep(y_true, proba, taus, thresholds=thresholds, labels=labels)
    best = max(range(len(rows)), key=lambda i: (rows[i]["harmonic_mean"], -i))
    return float(rows[best]["threshold"])
