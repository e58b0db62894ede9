"""results.json: the schema every evaluation writes, and its reader."""

from __future__ import annotations

import json
import platform
from collections.abc import Sequence
from importlib import metadata
from pathlib import Path
from typing import Any

import numpy as np

from cttm._version import __version__
from cttm.evaluation.bootstrap import (
    confusion_counts,
    early_decision_intervals,
    metric_intervals,
    paired_differences,
    paired_differences_from_counts,
    plan_bootstrap,
)
from cttm.evaluation.loso import EarlyEvaluation
from cttm.evaluation.metrics import early_decisions
from cttm.exceptions import ConfigError, DataError

__all__ = ["DEFAULT_REFERENCE", "TIMING_KEYS", "add_intervals", "build_results",
           "environment_versions", "group_confusions", "pair_many", "pair_results",
           "read_results", "strip_timing", "write_results"]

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
        "methods": {name: {**ev.to_dict(), "confusion_by_group": group_confusions(ev)}
                    for name, ev in evaluations.items()},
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


def group_confusions(evaluation: EarlyEvaluation) -> dict[str, list[list[int]]]:
    """Confusion counts of each tested subject (group) at each τ: {group: [[tn, fp, fn,
    tp] per τ]}, groups sorted.

    Every per-τ metric and its subject-bootstrap interval is a function of these counts,
    so two results files of the same events can be paired afterwards (`pair_results`).
    """
    tested = evaluation.tested_index()
    pred, _ = evaluation.pooled_predictions()
    groups = np.asarray(evaluation.groups)[tested].astype(str)
    units, index = np.unique(groups, return_inverse=True)
    counts = confusion_counts(evaluation.y[tested], pred[:, tested], index, units.size)
    return {str(u): counts[g].astype(np.int64).tolist() for g, u in enumerate(units)}


def _group_counts(results: dict[str, Any], method: str, source: str) -> tuple[
        np.ndarray, np.ndarray]:
    """The sorted groups and (G, n_τ, 4) counts of `method` in a results object."""
    methods = results.get("methods", {})
    if method not in methods:
        raise DataError(f"{source}: no method '{method}' (it holds: "
                        f"{', '.join(methods) or 'none'}).")
    by_group = methods[method].get("confusion_by_group")
    if not isinstance(by_group, dict) or not by_group:
        raise DataError(f"{source}: method '{method}' has no per-subject confusion counts "
                        "('confusion_by_group'; files of an older cttm lack them): "
                        "rerun its `cttm evaluate` to pair it with another file.")
    units = np.array(sorted(by_group), dtype=str)
    n_tau = len(results["taus"])
    try:
        counts = np.array([by_group[u] for u in units], dtype=np.float64)
    except (TypeError, ValueError):
        counts = np.empty(0)
    if counts.shape != (units.size, n_tau, 4) or not np.all(np.isfinite(counts)) \
            or np.any(counts < 0):
        raise DataError(f"{source}: method '{method}': 'confusion_by_group' must hold "
                        f"{n_tau} non-negative [tn, fp, fn, tp] rows per group.")
    return units, counts


def pair_results(results: dict[str, Any], method: str, reference_results: dict[str, Any],
                 reference: str, *, sources: tuple[str, str] = ("results", "reference"),
                 n_boot: int | None = None, seed: int | None = None,
                 level: float = 0.95) -> dict[str, Any]:
    """Paired subject-bootstrap differences (method − reference) across two results files.

    The two runs must have tested the same events (same dataset, τ, subjects and each
    subject's class counts at every τ). The replicates are those an evaluation of both
    methods in one run would draw (same subjects, `n_boot` and `seed`; by default the
    reference file's), so the block equals that run's ``differences[method]``.

    Parameters
    ----------
    sources : (str, str)
        Names of the two files, for the errors.
    """
    for res, src in zip((results, reference_results), sources, strict=True):
        _require_keys(res, src)
    name_a, name_b = (_dataset_name(r) for r in (results, reference_results))
    if name_a != name_b:
        raise DataError(f"{sources[0]} is of dataset '{name_a}' and {sources[1]} of "
                        f"'{name_b}': paired differences need the same events.")
    taus_a, taus_b = results["taus"], reference_results["taus"]
    if len(taus_a) != len(taus_b) or not np.allclose(taus_a, taus_b, rtol=0, atol=1e-9):
        raise DataError(f"{sources[0]} and {sources[1]} were evaluated at different taus.")
    units_a, counts_a = _group_counts(results, method, sources[0])
    units_b, counts_b = _group_counts(reference_results, reference, sources[1])
    if not np.array_equal(units_a, units_b):
        raise DataError(f"{sources[0]} ('{method}') and {sources[1]} ('{reference}') tested "
                        "different subjects: paired differences need the same events.")
    for i, (a, b) in enumerate(zip(counts_a, counts_b, strict=True)):
        # tn + fp: the subject's keep events; fn + tp: its give events, at every τ.
        if not (np.array_equal(a[:, 0] + a[:, 1], b[:, 0] + b[:, 1])
                and np.array_equal(a[:, 2] + a[:, 3], b[:, 2] + b[:, 3])):
            raise DataError(f"Subject '{units_a[i]}' has other events in {sources[0]} "
                            f"('{method}') than in {sources[1]} ('{reference}'): paired "
                            "differences need the same events.")
    if units_a.size < 2:
        raise DataError("Pairing two results files resamples subjects: it needs at least 2 "
                        f"tested subjects ({sources[0]} has {units_a.size}).")
    boot = reference_results.get("bootstrap", {})
    n_boot = int(boot.get("n_boot", 2000)) if n_boot is None else n_boot
    seed = int(boot.get("seed", reference_results.get("seed", 0))) if seed is None else seed
    plan = plan_bootstrap(units_a, n_boot=n_boot, seed=seed)
    return {"reference": reference, "sources": list(sources), "n_boot": plan.n_boot,
            "seed": plan.seed, "n_units": int(units_a.size),
            **paired_differences_from_counts(plan, counts_a, counts_b, level)}


def pair_many(files: Sequence[tuple[str, dict[str, Any]]], reference: str, *,
              methods: Sequence[str] | None = None, n_boot: int | None = None,
              seed: int | None = None, level: float = 0.95) -> dict[str, Any]:
    """Every method of several results files paired with `reference` (`pair_results`).

    Parameters
    ----------
    files : sequence of (name, results object)
        Runs of the same dataset and folds. A method found in several files must have the
        same per-subject counts in each (the same run settings); the first file holding a
        method is the one cited.
    methods : sequence of str, optional
        The methods to pair (default: every method of the files but `reference`).

    Returns
    -------
    dict
        ``reference``, ``taus``, ``files`` (method → the file it was read from) and
        ``differences`` (method → its `pair_results` block), in the order asked for.
    """
    if not files:
        raise DataError("No results files to pair.")
    where: dict[str, tuple[str, dict[str, Any]]] = {}
    for name, res in files:
        for method in res.get("methods", {}):
            if method not in where:
                where[method] = (name, res)
                continue
            first, first_res = where[method]
            if first_res["methods"][method].get("confusion_by_group") != \
                    res["methods"][method].get("confusion_by_group"):
                raise DataError(f"Method '{method}' has other predictions in {name} than in "
                                f"{first}: the two runs differ (settings, seed or version), "
                                "so they cannot be paired as one.")
    if reference not in where:
        raise DataError(f"No file holds the reference method '{reference}' (they hold: "
                        f"{', '.join(where)}).")
    wanted = [m for m in where if m != reference] if methods is None else list(methods)
    for m in wanted:
        if m not in where:
            raise DataError(f"No file holds method '{m}' (they hold: {', '.join(where)}).")
    ref_name, ref_res = where[reference]
    out: dict[str, Any] = {"reference": reference, "taus": [float(t) for t in ref_res["taus"]],
                           "files": {m: where[m][0] for m in [*wanted, reference]},
                           "differences": {}}
    for m in wanted:
        name, res = where[m]
        out["differences"][m] = pair_results(res, m, ref_res, reference,
                                             sources=(name, ref_name), n_boot=n_boot,
                                             seed=seed, level=level)
    return out


def _dataset_name(results: dict[str, Any]) -> str:
    d = results["dataset"]
    return str(d.get("name")) if isinstance(d, dict) else str(d)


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
    _require_keys(data, str(path))
    return data


def _require_keys(data: dict[str, Any], source: str) -> None:
    for key in ("dataset", "taus", "methods"):
        if key not in data:
            raise DataError(f"{source}: missing key '{key}'; not a cttm results file.")


def strip_timing(value: Any) -> Any:
    """A copy of a results object without wall-clock fields (for determinism checks)."""
    if isinstance(value, dict):
        return {k: strip_timing(v) for k, v in value.items() if k not in TIMING_KEYS}
    if isinstance(value, list):
        return [strip_timing(v) for v in value]
    return value
