"""The main job: evaluate methods leave-one-subject-out on a dataset and write the results.

`run_experiment` resolves a dataset spec (`synthetic`, a dataset folder, `hri:PATH`,
`watch`, `blink`), builds each requested method's estimator, runs the early-evaluation
runner, and writes `results.json`, `report.md` and the figures into one folder. The CLI's
`cttm evaluate` and `cttm demo` only parse arguments and call it.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from cttm._validation import check_n_jobs
from cttm.config import PAPER_TAUS, CTTMConfig, config_to_dict
from cttm.data.specs import DatasetInfo, load_events
from cttm.evaluation.cluster import scheduler_context
from cttm.evaluation.loso import EarlyEvaluation, EvaluationTask, evaluate_early, evaluate_many
from cttm.evaluation.results import DEFAULT_REFERENCE, build_results, write_results
from cttm.exceptions import ConfigError
from cttm.models.registry import make_method, method_names

__all__ = ["ANCHOR_METHODS", "METHODS", "DatasetInfo", "check_experiment_options",
           "make_estimator", "resolve_dataset", "run_experiment"]

# Every method of the registry can be evaluated; all but the anchors can be trained for
# deployment and saved (cttm.models.persist). The field's anchors (cttm.anchors) are never
# saved as model files (aeon's fitted TEASER cannot leave its process as arrays;
# MiniRocket's transform and the tslearn classifier live outside cttm's model-file
# components), and not in `cttm demo`, which runs the paper's methods and our own.
METHODS = method_names()
ANCHOR_METHODS = method_names(role="anchor")


def resolve_dataset(spec: str, *, seed: int = 0, nan_policy: str = "raise") -> DatasetInfo:
    """The cut events of a dataset spec (`cttm.data.specs.load_events`, the one grammar:
    `synthetic`, `synthetic:S`, `synthetic:SxT`, a dataset folder, `hri:PATH`, `watch`,
    `blink`)."""
    return load_events(spec, seed=seed, nan_policy=nan_policy)


def make_estimator(method: str, *, channel_names: Sequence[str], seed: int, n_jobs: int,
                   config: CTTMConfig | None = None, sample_rate_hz: float = 20.0,
                   svm_search: str | None = None,
                   svm_neighbourhood: int | None = None) -> Any:
    """The estimator of one method name, with the experiment's seed, channels and rate.

    `svm_search` ('exhaustive', 'halving' or 'path'; see `cttm.models.svm.fit_rbf_svm`)
    replaces the default search of the methods whose readout is a searched RBF SVM (their
    estimators take a `search` parameter); the others ignore it. `svm_neighbourhood` (8 or
    4) replaces the climb's neighbourhood of those whose search is then 'path'. None keeps
    each default.
    """
    check_svm_search(svm_search, svm_neighbourhood)
    estimator = _estimator(method, channel_names=channel_names, seed=seed, n_jobs=n_jobs,
                           config=config, sample_rate_hz=sample_rate_hz)
    params = estimator.get_params(deep=False)
    if svm_search is not None and "search" in params:
        estimator.set_params(search=svm_search)
    if svm_neighbourhood is not None and "neighbourhood" in params and \
            estimator.get_params(deep=False)["search"] == "path":
        estimator.set_params(neighbourhood=svm_neighbourhood)
    return estimator


def check_svm_search(svm_search: str | None, svm_neighbourhood: int | None = None) -> None:
    """ConfigError unless `svm_search` is None or one of the SVM searches, and
    `svm_neighbourhood` None or a climb neighbourhood that the search can use."""
    from cttm.models.svm import NEIGHBOURHOODS, SEARCHES

    if svm_search is not None and svm_search not in SEARCHES:
        raise ConfigError(f"The SVM search must be one of {', '.join(SEARCHES)}. Got "
                          f"{svm_search!r}.")
    if svm_neighbourhood is None:
        return
    if isinstance(svm_neighbourhood, bool) or not isinstance(svm_neighbourhood, int) or \
            svm_neighbourhood not in NEIGHBOURHOODS:
        raise ConfigError(f"The 'svm_neighbourhood' parameter must be one of "
                          f"{', '.join(map(str, NEIGHBOURHOODS))} (grid neighbours the 'path' "
                          f"search's climb scores). Got {svm_neighbourhood!r}.")
    if svm_search is not None and svm_search != "path":
        raise ConfigError(f"The 'svm_neighbourhood' parameter ({svm_neighbourhood}) is for "
                          f"svm_search='path' only; got svm_search={svm_search!r}.")


def _estimator(method: str, *, channel_names: Sequence[str], seed: int, n_jobs: int,
               config: CTTMConfig | None, sample_rate_hz: float) -> Any:
    return make_method(method, channel_names=channel_names, seed=seed, n_jobs=n_jobs,
                       config=config, sample_rate_hz=sample_rate_hz)


def describe_params(estimator: Any) -> dict[str, Any]:
    """An estimator's parameters as JSON values: what actually ran, for results.json."""
    from dataclasses import is_dataclass

    def clean(value: Any) -> Any:
        if is_dataclass(value) and not isinstance(value, type):
            return config_to_dict(value)
        if isinstance(value, tuple | list):
            return [clean(v) for v in value]
        if isinstance(value, np.generic):
            return value.item()
        if value is None or isinstance(value, str | int | float | bool):
            return value
        return repr(value)

    params = estimator.get_params(deep=False)
    return {"class": type(estimator).__name__,
            **{k: clean(v) for k, v in sorted(params.items()) if k != "channel_names"}}


def seed_spread(runs: dict[str, list[EarlyEvaluation]], seeds: Sequence[int]) -> dict[str, Any]:
    """Mean, sd, min, max and the values of each pooled metric over the model seeds."""
    out: dict[str, Any] = {"seeds": [int(s) for s in seeds], "methods": {}}
    for method, evs in runs.items():
        per_seed = [ev.per_tau() for ev in evs]
        block = {}
        for metric in ("f1_give", "macro_f1", "balanced_accuracy"):
            values = np.array([[row[metric] for row in rows] for rows in per_seed])
            block[metric] = {"mean": values.mean(axis=0).tolist(),
                             "sd": (values.std(axis=0, ddof=1) if len(evs) > 1
                                    else np.zeros(values.shape[1])).tolist(),
                             "min": values.min(axis=0).tolist(),
                             "max": values.max(axis=0).tolist(), "values": values.tolist()}
        out["methods"][method] = block
    return out


def svm_search_record(estimator_params: dict[str, dict[str, Any]]) -> dict[str, Any]:
    """How the methods with an SVM readout searched their grid (see fit_rbf_svm)."""
    from cttm.models.svm import HALVING_FACTOR, HALVING_MIN_TRAIN

    out: dict[str, Any] = {}
    for method, params in estimator_params.items():
        if "search" in params and "grid" in params:
            out[method] = {"grid": params["grid"], "search": params["search"]}
            if params["search"] == "path" and "neighbourhood" in params:
                out[method]["neighbourhood"] = params["neighbourhood"]
            if params["search"] == "halving":
                out[method].update(factor=HALVING_FACTOR, min_train_rows=HALVING_MIN_TRAIN)
    return out


def check_experiment_options(*, methods: Sequence[str], n_jobs: int = -1, n_boot: int = 2000,
                             repeats: int = 1, nan_policy: str = "raise",
                             svm_search: str | None = None,
                             svm_neighbourhood: int | None = None) -> None:
    """The checks `run_experiment` makes before any work; the CLI calls it up front too."""
    check_svm_search(svm_search, svm_neighbourhood)
    if isinstance(methods, str) or not methods:
        raise ConfigError(f"The 'methods' parameter must name at least one method of "
                          f"{', '.join(METHODS)}. Got {methods!r}.")
    check_n_jobs(n_jobs)
    unknown = [m for m in methods if m not in METHODS]
    if isinstance(repeats, bool) or not isinstance(repeats, int) or repeats < 1:
        raise ConfigError(f"The 'repeats' parameter must be an int >= 1. Got {repeats!r}.")
    if n_boot and (isinstance(n_boot, bool) or not isinstance(n_boot, int) or n_boot < 1000):
        raise ConfigError(f"The 'n_boot' parameter must be 0 (no intervals) or an int >= 1000. "
                          f"Got {n_boot!r}.")
    if unknown:
        raise ConfigError(f"Unknown method(s) {unknown}; known methods are {', '.join(METHODS)}.")
    anchors = [m for m in methods if m in ANCHOR_METHODS]
    if anchors:
        from cttm.anchors import check_anchor_available

        for method in anchors:  # a missing environment is named before any work
            check_anchor_available(method)
    if nan_policy not in ("raise", "interpolate"):
        raise ConfigError("The 'nan_policy' parameter must be 'raise' or 'interpolate'. "
                          f"Got {nan_policy!r}.")


def run_experiment(
    dataset: str | DatasetInfo,
    *,
    methods: Sequence[str] = ("cttm",),
    out: str | Path = "runs/evaluate",
    taus: Sequence[float] = PAPER_TAUS,
    seed: int = 0,
    data_seed: int = 0,
    n_jobs: int = -1,
    config: CTTMConfig | None = None,
    figures: bool = True,
    on_fold: Callable[[str, int, int], None] | None = None,
    on_stage: Callable[[str, str, int, int], None] | None = None,
    n_boot: int = 2000,
    reference: str | None = DEFAULT_REFERENCE,
    repeats: int = 1,
    scheduler: str | None = None,
    nan_policy: str = "raise",
    svm_search: str | None = None,
    svm_neighbourhood: int | None = None,
) -> dict[str, Any]:
    """Evaluate `methods` on `dataset` and write results.json, report.md and figures.

    Parameters
    ----------
    seed : int
        Model seed: every estimator's `random_state` (and the bootstrap's seed).
    data_seed : int
        Seed of the simulated dataset when `dataset` is 'synthetic'; kept apart from the
        model seed so that a rerun with another model seed is on the same data.
    n_jobs : int
        Outer folds in parallel (joblib); −1 uses every core. With 1, folds run one after
        another and each method may use every core itself (CTTM's threads), which also
        enables per-stage progress (`on_stage`).
    on_fold : callable, optional
        on_fold(method, folds_done, n_folds).
    on_stage : callable, optional
        on_stage(method, stage, done, total), sequential runs only.
    n_boot : int
        Subject-bootstrap replicates for the 95 % intervals (≥ 1000; 0 turns them off).
    reference : str, optional
        Method the paired bootstrap differences are taken against (default prefix-lr).
    repeats : int
        K ≥ 1: rerun every method with K model seeds (seed, seed + 1, …) on the same data
        and folds, and report the spread of each metric in ``results["repeats"]``; the
        main tables are those of `seed`.
    scheduler : str, optional
        Run the outer folds on a dask.distributed cluster: 'local' (a LocalCluster on
        127.0.0.1) or a scheduler address (`cttm.evaluation.cluster`). Folds then use every
        worker whatever `n_jobs` says; the results are those of a local run.
    svm_search : {'exhaustive', 'halving', 'path'}, optional
        The grid search of every method with a searched SVM readout (CTTM, CTTM+,
        Ishii); None keeps each method's default (exhaustive for CTTM and CTTM+, the τ
        path for Ishii). results.json's ``config.svm_search`` records what ran.
    svm_neighbourhood : {8, 4}, optional
        The climb's neighbourhood of every method whose search is the 'path' (see
        `cttm.models.svm.fit_rbf_svm`); None keeps each default. Recorded as
        ``config.svm_search[method].neighbourhood``.

    Returns
    -------
    dict
        The results object written to results.json.
    """
    check_experiment_options(methods=methods, n_jobs=n_jobs, n_boot=n_boot, repeats=repeats,
                             nan_policy=nan_policy, svm_search=svm_search,
                             svm_neighbourhood=svm_neighbourhood)
    t_start = time.perf_counter()
    info = dataset if isinstance(dataset, DatasetInfo) else resolve_dataset(
        dataset, seed=data_seed, nan_policy=nan_policy)
    t_data = time.perf_counter()
    events = info.events
    out_dir = Path(out)
    out_dir.mkdir(parents=True, exist_ok=True)
    inner_jobs = -1 if n_jobs == 1 and scheduler is None else 1
    splits = None
    if info.split is not None:
        # A dataset with its own train/test split is evaluated on that split (one fold).
        split = np.asarray(info.split)
        splits = [(np.flatnonzero(split == "train"), np.flatnonzero(split == "test"))]
    evaluations: dict[str, EarlyEvaluation] = {}
    seconds: dict[str, float] = {"dataset": t_data - t_start}
    repeat_runs: dict[str, list[EarlyEvaluation]] = {}
    estimator_params: dict[str, dict[str, Any]] = {}

    def estimator(method: str, k: int) -> Any:
        return make_estimator(method, channel_names=events.channel_names, seed=seed + k,
                              n_jobs=inner_jobs, config=config,
                              sample_rate_hz=events.sample_rate_hz, svm_search=svm_search,
                              svm_neighbourhood=svm_neighbourhood)

    def keep(method: str, k: int) -> str:
        return "last" if (k == 0 and figures and method == "cttm") else "none"

    with scheduler_context(scheduler):
        if scheduler is not None:
            # On a cluster every (method, seed, fold) is one task, all submitted at once,
            # and a fold's independent fit parts (per-τ readout searches) tasks of their own.
            tasks = [EvaluationTask(method, estimator(method, k), keep(method, k))
                     for method in methods for k in range(repeats)]
            done, finished = evaluate_many(
                tasks, list(events.X), events.y, events.groups, taus=taus, n_jobs=-1,
                splits=splits, split_fits=True, progress=None if on_fold is None else (
                    lambda i, d, t: on_fold(tasks[i].method, d, t)))
            for j, method in enumerate(methods):
                repeat_runs[method] = done[j * repeats:(j + 1) * repeats]
                seconds[method] = finished[(j + 1) * repeats - 1]
        else:
            for method in methods:
                t0 = time.perf_counter()
                repeat_runs[method] = [evaluate_early(
                    estimator(method, k), list(events.X), events.y, events.groups,
                    taus=taus, method=method, n_jobs=n_jobs,
                    progress=None if on_fold is None else (
                        lambda d, t, m=method: on_fold(m, d, t)),
                    stage_hook=None if on_stage is None else
                    (lambda s, d, t, m=method: on_stage(m, s, d, t)),
                    keep_estimators=keep(method, k), splits=splits,
                ) for k in range(repeats)]
                seconds[method] = time.perf_counter() - t0
    for method in methods:
        evaluations[method] = repeat_runs[method][0]
        recorded = describe_params(estimator(method, 0))
        if "taus" in recorded:  # the runner sets the evaluation's τ on every estimator
            recorded["taus"] = [float(t) for t in taus]
        estimator_params[method] = recorded
    counts = events.counts()
    dataset_block = {
        "name": info.name,
        # The spec as given (`cttm.data.specs`), so that a command can be rebuilt from it.
        "spec": None if isinstance(dataset, DatasetInfo) else str(dataset),
        "n_events": len(events),
        "n_subjects": int(np.unique(events.groups).size),
        "counts": {"give": counts["give"], "keep": counts["keep"]},
        "n_channels": events.n_channels, "sample_rate_hz": events.sample_rate_hz,
        "source": info.source, "licence": info.licence, "notes": info.notes,
        "protocol": "given train/test split" if splits is not None
        else "leave-one-group-out",
    }
    cfg = config if config is not None else CTTMConfig()
    results = build_results(
        dataset=dataset_block, evaluations=evaluations,
        config={"cttm": config_to_dict(cfg), "methods": list(methods),
                "n_jobs": n_jobs, "taus": [float(t) for t in taus], "repeats": repeats,
                "estimators": estimator_params, "svm_search": svm_search_record(estimator_params)},
        seed=seed, data_seed=data_seed, seconds=seconds, n_boot=n_boot, reference=reference,
    )
    if repeats > 1:
        results["repeats"] = seed_spread(repeat_runs, [seed + k for k in range(repeats)])
    figure_paths: dict[str, str] = {}
    if figures:
        from cttm.report import write_figures

        figure_paths = write_figures(results, evaluations, events, out_dir)
    results["seconds"]["total"] = time.perf_counter() - t_start
    results["figures"] = figure_paths
    write_results(out_dir / "results.json", results)
    from cttm.report import write_report

    write_report(results, out_dir / "report.md")
    return results
