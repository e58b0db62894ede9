"""Subject (session) bootstrap confidence intervals of the per-τ metrics, and paired differences.

Events of one subject are not independent, so the resampling unit is the subject (the
LOSO group, or a dataset's session or pseudo-group): each replicate draws the tested
subjects with replacement and pools their events' predictions. Every metric reported per
τ (F1(give), macro-F1, balanced accuracy, precision, recall, accuracy) is a function of the
pooled confusion matrix, so a replicate is one matrix product: the per-subject confusion
counts (G, n_τ, 4) weighted by the replicate's subject counts (B, G). B = 2000 replicates
of 10 τ on 12 subjects take milliseconds.

A paired difference (method − reference) uses the same replicates for both methods, so the
subject-to-subject variation that both share cancels; its interval is the percentile
interval of the replicate differences. See docs/bootstrap.md.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from cttm.exceptions import ConfigError, DataError

__all__ = [
    "CI_METRICS",
    "BootstrapPlan",
    "confusion_counts",
    "metrics_from_counts",
    "paired_differences_from_counts",
    "percentile_interval",
    "plan_bootstrap",
    "unit_counts",
]

# Metrics derived from the pooled confusion matrix, in the order results.json lists them.
CI_METRICS = ("f1_give", "macro_f1", "balanced_accuracy", "precision", "recall", "accuracy")


@dataclass(frozen=True)
class BootstrapPlan:
    """The replicates of one subject bootstrap: which subjects, how often.

    Attributes
    ----------
    units : ndarray of shape (G,)
        The resampled subjects (sorted unique groups of the tested events).
    weights : ndarray of shape (B, G), float
        How often replicate b drew subject g (each row sums to G).
    seed : int
    unit : str
        "subject" (the groups), or "event" when fewer than 2 subjects were tested.
    """

    units: np.ndarray
    weights: np.ndarray
    seed: int
    unit: str

    @property
    def n_boot(self) -> int:
        return int(self.weights.shape[0])


def plan_bootstrap(groups: Any, *, n_boot: int = 2000, seed: int = 0) -> BootstrapPlan:
    """Draw `n_boot` subject resamples of the given tested events' groups.

    Parameters
    ----------
    groups : array-like of shape (n,)
        Subject of each tested event.
    n_boot : int
        B, the number of replicates (≥ 1000 for a 95 % interval).
    seed : int
        Seed of the draws: the same seed gives the same replicates.

    With fewer than two subjects there is nothing to resample between subjects; the
    events themselves are resampled then and `unit` says so.
    """
    if isinstance(n_boot, bool) or not isinstance(n_boot, int | np.integer) or n_boot < 1:
        raise ConfigError(f"The 'n_boot' parameter must be an int >= 1. Got {n_boot!r}.")
    g = np.asarray(groups)
    if g.ndim != 1 or g.size == 0:
        raise DataError(f"groups must be a non-empty 1-D array. Got shape {g.shape}.")
    units = np.unique(g.astype(str))
    unit = "subject"
    if units.size < 2:
        units = np.arange(g.size).astype(str)
        unit = "event"
    rng = np.random.default_rng(np.random.SeedSequence(seed))
    n_units = units.size
    draws = rng.integers(0, n_units, size=(int(n_boot), n_units))
    # Counts per replicate and unit, without a Python loop over replicates.
    flat = draws + (np.arange(int(n_boot))[:, None] * n_units)
    weights = np.bincount(flat.ravel(), minlength=int(n_boot) * n_units).reshape(
        int(n_boot), n_units).astype(np.float64)
    return BootstrapPlan(units=units, weights=weights, seed=int(seed), unit=unit)


def confusion_counts(y_true: np.ndarray, y_pred: np.ndarray, unit_of_event: np.ndarray,
                     n_units: int) -> np.ndarray:
    """Per-unit confusion counts (tn, fp, fn, tp) of predictions at several τ.

    Parameters
    ----------
    y_true : ndarray of shape (n,)
    y_pred : ndarray of shape (n_τ, n)
    unit_of_event : ndarray of shape (n,), int
        Index of each event's unit in [0, n_units).

    Returns
    -------
    ndarray of shape (n_units, n_τ, 4), float
    """
    y_true = np.asarray(y_true, dtype=np.int64)
    y_pred = np.atleast_2d(np.asarray(y_pred, dtype=np.int64))
    if y_pred.shape[1] != y_true.shape[0]:
        raise DataError(f"y_pred {y_pred.shape} does not match y_true {y_true.shape}.")
    cell = 2 * y_true[None, :] + y_pred  # 0 tn, 1 fp, 2 fn, 3 tp
    n_tau = y_pred.shape[0]
    index = (unit_of_event[None, :] * n_tau + np.arange(n_tau)[:, None]) * 4 + cell
    counts = np.bincount(index.ravel(), minlength=n_units * n_tau * 4)
    return counts.reshape(n_units, n_tau, 4).astype(np.float64)


def _ratio(num: np.ndarray, den: np.ndarray) -> np.ndarray:
    # scikit-learn's zero_division=0: an undefined ratio counts as 0.
    return np.divide(num, den, out=np.zeros_like(num, dtype=np.float64), where=den > 0)


def metrics_from_counts(counts: np.ndarray) -> dict[str, np.ndarray]:
    """The CI metrics of confusion counts (..., 4) = (tn, fp, fn, tp), elementwise.

    Matches `cttm.evaluation.metrics.classification_metrics` on the same predictions
    (zero_division=0; balanced accuracy is accuracy when only one class is present).
    """
    tn, fp, fn, tp = (counts[..., i] for i in range(4))
    n = tn + fp + fn + tp
    precision = _ratio(tp, tp + fp)
    recall = _ratio(tp, tp + fn)
    f1_give = _ratio(2 * tp, 2 * tp + fp + fn)
    f1_keep = _ratio(2 * tn, 2 * tn + fn + fp)
    accuracy = _ratio(tp + tn, n)
    specificity = _ratio(tn, tn + fp)
    both = ((tp + fn) > 0) & ((tn + fp) > 0)
    balanced = np.where(both, (recall + specificity) / 2, accuracy)
    return {"f1_give": f1_give, "macro_f1": (f1_give + f1_keep) / 2,
            "balanced_accuracy": balanced, "precision": precision, "recall": recall,
            "accuracy": accuracy}


def percentile_interval(replicates: np.ndarray, level: float = 0.95) -> np.ndarray:
    """Percentile interval over axis 0: shape (2, ...) = (low, high)."""
    if not 0.0 < level < 1.0:
        raise ConfigError(f"The 'level' parameter must be in (0, 1). Got {level!r}.")
    alpha = (1.0 - level) / 2.0
    return np.quantile(replicates, [alpha, 1.0 - alpha], axis=0)


def unit_index(plan: BootstrapPlan, groups: np.ndarray) -> np.ndarray:
    """Index into `plan.units` of each event (its subject, or itself for an event plan)."""
    g = np.asarray(groups)
    if plan.unit == "event":
        if g.size != plan.units.size:
            raise DataError("An event bootstrap plan needs the same events it was drawn for.")
        return np.arange(g.size)
    idx = np.searchsorted(plan.units, g.astype(str))
    if np.any(idx >= plan.units.size) or np.any(plan.units[np.minimum(idx, plan.units.size - 1)]
                                                 != g.astype(str)):
        raise DataError("Some events belong to subjects the bootstrap plan does not hold.")
    return idx


def unit_counts(plan: BootstrapPlan, y_true: np.ndarray, y_pred: np.ndarray,
                groups: np.ndarray) -> np.ndarray:
    """Confusion counts (tn, fp, fn, tp) per unit of `plan` and τ: (G, n_τ, 4)."""
    return confusion_counts(y_true, y_pred, unit_index(plan, groups), plan.units.size)


def replicate_metrics(plan: BootstrapPlan, y_true: np.ndarray, y_pred: np.ndarray,
                      groups: np.ndarray) -> dict[str, np.ndarray]:
    """Every CI metric in every replicate: dict of (B, n_τ) arrays."""
    return _replicates(plan, unit_counts(plan, y_true, y_pred, groups))


def _replicates(plan: BootstrapPlan, per_unit: np.ndarray) -> dict[str, np.ndarray]:
    pooled = np.einsum("bg,gtc->btc", plan.weights, per_unit, optimize=True)
    return metrics_from_counts(pooled)


def metric_intervals(plan: BootstrapPlan, y_true: np.ndarray, y_pred: np.ndarray,
                     groups: np.ndarray, level: float = 0.95,
                     metrics: Sequence[str] = CI_METRICS) -> dict[str, list[list[float]]]:
    """95 % (or `level`) interval of each metric at each τ: {metric: [[low, high] per τ]}."""
    reps = replicate_metrics(plan, y_true, y_pred, groups)
    return {m: percentile_interval(reps[m], level).T.tolist() for m in metrics}


def paired_differences(plan: BootstrapPlan, y_true: np.ndarray, y_pred: np.ndarray,
                       y_ref: np.ndarray, groups: np.ndarray, level: float = 0.95,
                       metrics: Sequence[str] = CI_METRICS) -> dict[str, dict[str, list]]:
    """Paired bootstrap of (method − reference) per metric and τ on the same replicates.

    Returns
    -------
    dict
        {metric: {"diff": [point difference per τ], "ci": [[low, high] per τ],
        "p_greater": [share of replicates with difference > 0, per τ]}}
    """
    return paired_differences_from_counts(plan, unit_counts(plan, y_true, y_pred, groups),
                                          unit_counts(plan, y_true, y_ref, groups), level,
                                          metrics)


def paired_differences_from_counts(plan: BootstrapPlan, counts: np.ndarray,
                                   counts_ref: np.ndarray, level: float = 0.95,
                                   metrics: Sequence[str] = CI_METRICS) -> dict[
                                       str, dict[str, list]]:
    """`paired_differences` from per-unit confusion counts (G, n_τ, 4) of both methods.

    Every metric is a function of the pooled counts, so the per-unit counts of two methods
    on the same events are all a paired difference needs: this is how two results files
    of the same folds are paired after the fact (`cttm.evaluation.results.pair_results`).
    """
    counts, counts_ref = (np.asarray(c, dtype=np.float64) for c in (counts, counts_ref))
    if counts.ndim != 3 or counts.shape != counts_ref.shape \
            or counts.shape[0] != plan.units.size or counts.shape[2] != 4:
        raise DataError(f"Per-unit counts must both have shape (n_units={plan.units.size}, "
                        f"n_taus, 4). Got {counts.shape} and {counts_ref.shape}.")
    ones = BootstrapPlan(units=plan.units, weights=np.ones((1, plan.units.size)),
                         seed=plan.seed, unit=plan.unit)
    point_a, point_b = _replicates(ones, counts), _replicates(ones, counts_ref)
    reps_a, reps_b = _replicates(plan, counts), _replicates(plan, counts_ref)
    out: dict[str, dict[str, list]] = {}
    for m in metrics:
        diff = reps_a[m] - reps_b[m]
        out[m] = {"diff": (point_a[m][0] - point_b[m][0]).tolist(),
                  "ci": percentile_interval(diff, level).T.tolist(),
                  "p_greater": np.mean(diff > 0, axis=0).tolist()}
    return out


def early_decision_intervals(plan: BootstrapPlan, y_true: np.ndarray, decisions: np.ndarray,
                             decided_tau: np.ndarray, groups: np.ndarray,
                             level: float = 0.95) -> dict[str, list[list[float]]]:
    """Intervals of the early-decision accuracy, F1(give), earliness and HM per threshold.

    Parameters
    ----------
    decisions, decided_tau : ndarray of shape (n_thresholds, n)
        The decided label and the τ of decision of each event at each threshold.
    """
    idx = unit_index(plan, groups)
    per_unit = confusion_counts(y_true, decisions, idx, plan.units.size)
    n_thr = decisions.shape[0]
    flat = (idx[None, :] * n_thr + np.arange(n_thr)[:, None]).ravel()
    when = np.bincount(flat, weights=np.asarray(decided_tau, dtype=np.float64).ravel(),
                       minlength=plan.units.size * n_thr).reshape(plan.units.size, n_thr)
    pooled = np.einsum("bg,gtc->btc", plan.weights, per_unit, optimize=True)
    n = pooled.sum(axis=2)
    earliness = _ratio(plan.weights @ when, n)
    m = metrics_from_counts(pooled)
    acc = m["accuracy"]
    hm = _ratio(2 * acc * (1 - earliness), acc + 1 - earliness)
    reps = {"accuracy": acc, "f1_give": m["f1_give"], "earliness": earliness,
            "harmonic_mean": hm}
    return {k: percentile_interval(v, level).T.tolist() for k, v in reps.items()}
