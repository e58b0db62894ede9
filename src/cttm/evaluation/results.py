"""results.json: the schema every evaluation writes, and its reader."""

from __future__ import annotations

import json
import platform
from importlib import metadata
from pathlib import Path
from typing import Any

import numpy as np

from cttm._version import __version__
from cttm.evaluation.bootstrap import (
    early_decision_intervals,
    metric_intervals,
    paired_differences,
    plan_bootstrap,
)
from cttm.evaluation.loso import EarlyEvaluation
from cttm.evaluation.metrics import early_decisions
from cttm.exceptions import ConfigError, DataError

__all__ = ["DEFAULT_REFERENCE", "TIMING_KEYS", "add_intervals", "build_results",
           "environment_versions", "read_results", "strip_timing", "write_results"]

# The method every other method's paired difference is taken against, by default.
DEFAULT_REFERENCE = "prefix-lr"

# Keys whose values are wall-clock measurements: they differ between identical runs.
TIMING_KEYS = ("seconds", "fit_seconds", "predict_seconds", "validation_seconds")


def environment_versions() -> dict[str, str]:
    versions = {"cttm": __version__, "python": platform.python_version()}
    for pkg in ("numpy", "scipy", "scikit-learn", "numba", "pandas", "joblib"):
        try:
            versions[pkg] = metadata.version(pkg)
        except metadata.PackageNotFoundError:  # pragma: no cover
            versions[pkg] = "absent"
    return versions


def build_results(
    *,
    dataset: dict[str, Any],
    evaluations: dict[str, EarlyEvaluation],
    config: dict[str, Any],
    seed: int,
    seconds: dict[str, float],
    data_seed: int | None = None,
    n_boot: int = 2000,
    bootstrap_seed: int | None = None,
    reference: str | None = DEFAULT_REFERENCE,
    level: float = 0.95,
) -> dict[str, Any]:
    """The results.json object (schema in docs/evaluate.md, "results.json"), with bootstrap
    intervals.

    Parameters
    ----------
    n_boot : int
        Subject-bootstrap replicates for the intervals (0: no intervals).
    bootstrap_seed : int, optional
        Seed of the replicates (default: `seed`).
    reference : str, optional
        Method the paired differences are taken against; when it was not evaluated, no
        differences are given (and the results say so).
    """
    if not evaluations:
        raise DataError("No evaluations to report.")
    taus = next(iter(evaluations.values())).taus
    for name, ev in evaluations.items():
        if not np.array_equal(ev.taus, taus):
            raise DataError(f"Method '{name}' was evaluated at other taus than the rest.")
    results = {
        "dataset": dataset,
        "taus": [float(t) for t in taus],
        "methods": {name: ev.to_dict() for name, ev in evaluations.items()},
        # The nested result: each fold's threshold chosen on its training subjects.
        "early_decision_nested": {name: ev.nested_early_decision()
                                  for name, ev in evaluations.items()},
        # The sweep over thresholds on the pooled test predictions: a curve, not a choice.
        "early_decision": {name: ev.early_decision() for name, ev in evaluations.items()},
        # Early classifiers that decide themselves when to stop (TEASER, NonMyopic): their
        # own decisions, beside the nested decisions cttm makes from their per-τ rows.
        **({"early_decision_own": own} if (own := {
            name: ev.own_early_decision() for name, ev in evaluations.items()
            if ev.has_own_decisions()}) else {}),
        "config": config,
        "seed": int(seed),
        **({} if data_seed is None else {"data_seed": int(data_seed)}),
        "versions": environment_versions(),
        "seconds": {k: float(v) for k, v in seconds.items()},
    }
    if n_boot:
        add_intervals(results, evaluations, n_boot=n_boot,
                      seed=seed if bootstrap_seed is None else bootstrap_seed,
                      reference=reference, level=level)
    return results


def add_intervals(results: dict[str, Any], evaluations: dict[str, EarlyEvaluation], *,
                  n_boot: int = 2000, seed: int = 0, reference: str | None = DEFAULT_REFERENCE,
                  level: float = 0.95) -> dict[str, Any]:
    """Add subject-bootstrap intervals and paired differences to a results object in place.

    Every method gets ``ci`` ({metric: [[low, high] per τ]}) in its block, every early-
    decision row a ``ci`` of its accuracy, F1(give), earliness and HM, and every method
    other than `reference` a ``differences[method]`` block (method − reference, paired on
    the same replicates). ``bootstrap`` records B, the seed, the unit and the reference.
    All methods are resampled with the same replicates (docs/bootstrap.md).
    """
    if not isinstance(n_boot, int) or n_boot < 1000:
        raise ConfigError(f"The 'n_boot' parameter must be an int >= 1000 for a {level:.0%} "
                          f"interval. Got {n_boot!r}.")
    first = next(iter(evaluations.values()))
    tested = first.tested_index()
    for name, ev in evaluations.items():
        if not np.array_equal(ev.tested_index(), tested) or not np.array_equal(ev.y, first.y):
            raise DataError(f"Method '{name}' was tested on other events than the rest; "
                            "paired intervals need the same events.")
    y = first.y[tested]
    groups = np.asarray(first.groups)[tested]
    plan = plan_bootstrap(groups, n_boot=n_boot, seed=seed)
    preds = {}
    for name, ev in evaluations.items():
        pred, proba = ev.pooled_predictions()
        preds[name] = pred[:, tested]
        results["methods"][name]["ci"] = metric_intervals(plan, y, preds[name], groups, level)
        sweep = results.get("early_decision", {}).get(name)
        if sweep and proba is not None:
            decided = [early_decisions(proba[:, tested], ev.taus, row["threshold"],
                                       labels=pred[:, tested]) for row in sweep]
            ci = early_decision_intervals(plan, y, np.stack([d[0] for d in decided]),
                                          np.stack([d[1] for d in decided]), groups, level)
            for i, row in enumerate(sweep):
                row["ci"] = {k: v[i] for k, v in ci.items()}
        nested = results.get("early_decision_nested", {}).get(name)
        if nested is not None:
            label, when = ev.nested_early_decisions()
            ci = early_decision_intervals(plan, y, label[None], when[None], groups, level)
            nested["ci"] = {k: v[0] for k, v in ci.items()}
        own = results.get("early_decision_own", {}).get(name)
        if own is not None:
            label, when = ev.own_early_decisions()
            ci = early_decision_intervals(plan, y, label[None], when[None], groups, level)
            own["ci"] = {k: v[0] for k, v in ci.items()}
    block: dict[str, Any] = {"n_boot": int(n_boot), "seed": int(seed), "level": float(level),
                             "unit": plan.unit, "n_units": int(plan.units.size),
                             "reference": reference if reference in evaluations else None,
                             "method": "percentile interval of a subject (group) bootstrap "
                                       "over pooled predictions; paired differences use the "
                                       "same replicates"}
    if reference is not None and reference not in evaluations:
        block["note"] = f"reference method '{reference}' was not evaluated: no differences"
    results["bootstrap"] = block
    if reference in evaluations:
        results["differences"] = {
            name: {"reference": reference,
                   **paired_differences(plan, y, preds[name], preds[reference], groups, level)}
            for name in evaluations if name != reference}
    return results


def _clean(value: Any) -> Any:
    if isinstance(value, dict):
        return {str(k): _clean(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_clean(v) for v in value]
    if isinstance(value, np.integer):
        return int(value)
    if isinstance(value, np.floating):
        return float(value)
    if isinstance(value, np.ndarray):
        return _clean(value.tolist())
    return value


def write_results(path: str | Path, results: dict[str, Any]) -> Path:
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(_clean(results), indent=2, sort_keys=False) + "\n",
                    encoding="utf-8")
    return path


def read_results(path: str | Path) -> dict[str, Any]:
    path = Path(path)
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, json.JSONDecodeError) as exc:
        raise DataError(f"{path}: not a readable results.json ({exc}).") from None
    for key in ("dataset", "taus", "methods"):
        if key not in data:
            raise DataError(f"{path}: missing key '{key}'; not a cttm results file.")
    return data


def strip_timing(value: Any) -> Any:
    """A copy of a results object without wall-clock fields (for determinism checks)."""
    if isinstance(value, dict):
        return {k: strip_timing(v) for k, v in value.items() if k not in TIMING_KEYS}
    if isinstance(value, list):
        return [strip_timing(v) for v in value]
    return value
