"""results.json: the schema every evaluation writes, and its reader."""

from __future__ import annotations

import json
import platform
from importlib import metadata
from pathlib import Path
from typing import Any

import numpy as np

from cttm._version import __version__
from cttm.evaluation.loso import EarlyEvaluation
from cttm.exceptions import DataError

__all__ = ["TIMING_KEYS", "build_results", "environment_versions", "read_results",
           "strip_timing", "write_results"]

# Keys whose values are wall-clock measurements: they differ between identical runs.
TIMING_KEYS = ("seconds", "fit_seconds", "predict_seconds")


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
) -> dict[str, Any]:
    """The results.json object (schema in the README)."""
    if not evaluations:
        raise DataError("No evaluations to report.")
    taus = next(iter(evaluations.values())).taus
    for name, ev in evaluations.items():
        if not np.array_equal(ev.taus, taus):
            raise DataError(f"Method '{name}' was evaluated at other taus than the rest.")
    return {
        "dataset": dataset,
        "taus": [float(t) for t in taus],
        "methods": {name: ev.to_dict() for name, ev in evaluations.items()},
        "early_decision": {name: ev.early_decision() for name, ev in evaluations.items()
                           if ev.early_decision() is not None},
        "config": config,
        "seed": int(seed),
        "versions": environment_versions(),
        "seconds": {k: float(v) for k, v in seconds.items()},
    }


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
