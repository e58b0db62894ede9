"""Outer folds on a loopback dask LocalCluster give the results of a local run."""

import json

import pytest

from cttm.config import CTTMConfig, FeatureConfig, TrainingConfig
from cttm.data.synthetic import SimulatorConfig, simulate
from cttm.evaluation import strip_timing
from cttm.evaluation.cluster import scheduler_context
from cttm.exceptions import ConfigError
from cttm.experiment import DatasetInfo, run_experiment

pytest.importorskip("dask.distributed", reason="the cluster path needs the 'dask' extra")

FAST = CTTMConfig(features=FeatureConfig(n_selected=3), training=TrainingConfig(n_presentations=60))


def test_local_cluster_results_equal_the_local_run(tmp_path):
    info = DatasetInfo(name="tiny", events=simulate(SimulatorConfig(n_subjects=3, n_trials=1),
                                                    seed=5).events)
    # two seeds per method: on the cluster all (method, seed, fold) tasks go out at once
    # (evaluate_many) and must come back to the right method and seed
    kwargs = dict(methods=("ishii", "prefix-lr"), taus=(0.5, 1.0), seed=2, n_jobs=1,
                  config=FAST, figures=False, repeats=2)
    local = run_experiment(info, out=tmp_path / "local", **kwargs)
    cluster = run_experiment(info, out=tmp_path / "cluster", scheduler="local", **kwargs)
    assert strip_timing(cluster) == strip_timing(local)
    on_disk = [json.loads((tmp_path / d / "results.json").read_text())
               for d in ("local", "cluster")]
    assert strip_timing(on_disk[0]) == strip_timing(on_disk[1])
    assert len(local["methods"]["ishii"]["folds"]) == 3
    assert local["repeats"]["seeds"] == [2, 3] and set(local["repeats"]["methods"]) == {
        "ishii", "prefix-lr"}
    spread = local["repeats"]["methods"]["ishii"]["f1_give"]["values"]
    assert spread[0] == local["methods"]["ishii"]["f1_give"]  # the tables are seed 2's


def test_scheduler_context_hands_joblib_to_dask():
    from joblib import Parallel, delayed

    with scheduler_context("local", n_workers=1) as client:
        assert client is not None and client.scheduler.address.startswith("tcp://127.0.0.1")
        assert Parallel(n_jobs=-1)(delayed(pow)(i, 2) for i in range(4)) == [0, 1, 4, 9]
    with scheduler_context(None) as none:
        assert none is None


def test_bad_scheduler_is_a_config_error():
    with pytest.raises(ConfigError, match="--scheduler"), scheduler_context(" "):
        pass
    with pytest.raises(ConfigError, match="Cannot reach the dask scheduler"), \
            scheduler_context("tcp://127.0.0.1:9", timeout_s=2):
        pass


def test_split_fits_send_the_per_tau_searches_out_and_change_nothing():
    from dask.distributed import get_task_stream

    from cttm.evaluation import EvaluationTask, evaluate_early, evaluate_many
    from cttm.experiment import make_estimator

    events = simulate(SimulatorConfig(n_subjects=3, n_trials=1), seed=5).events
    taus = (0.5, 1.0)
    tasks = [EvaluationTask(m, make_estimator(m, channel_names=events.channel_names, seed=1,
                                              n_jobs=1, config=FAST))
             for m in ("cttm", "cttm-plus")]
    local = [evaluate_early(t.estimator, list(events.X), events.y, events.groups, taus=taus,
                            method=t.method) for t in tasks]
    with scheduler_context("local", n_workers=2) as client, get_task_stream(client) as stream:
        split, _ = evaluate_many(tasks, list(events.X), events.y, events.groups, taus=taus,
                                 split_fits=True)
    for a, b in zip(local, split, strict=True):
        assert strip_timing(a.to_dict()) == strip_timing(b.to_dict())
        for fa, fb in zip(a.folds, b.folds, strict=True):
            assert (fa.proba == fb.proba).all() and fa.early_threshold == fb.early_threshold
    # every piece of each method's 3 folds went out as a task of its own: CTTM's one per τ
    # (exhaustive), CTTM+'s one per SVM candidate (the τ path) and one per logistic
    # candidate and τ
    pieces = [t for t in stream.data if t["key"].startswith("_run_piece")]
    assert len(pieces) == 3 * (len(taus) + 2 + 2 * len(taus))
