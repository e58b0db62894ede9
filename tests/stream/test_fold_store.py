"""evaluate-online's fold files: a stopped run goes on with --resume and gives the results of
a run made at once; a fold file made with other data or settings, or damaged, is refused
with its name, never silently reused."""

import json

import numpy as np
import pytest

from cttm.data.segment import Recording
from cttm.exceptions import DataError
from cttm.stream.evaluate import evaluate_online
from cttm.stream.trigger import OperatingGoal, mode_policy

TIMING = ("seconds", "fold_seconds", "folds_reused")


def _small_data(seed=0):
    from cttm.data.synthetic import SimulatorConfig, simulate

    ds = simulate(SimulatorConfig(n_subjects=3, n_trials=1, requests_per_trial=6,
                                  requests_spread=1), seed=seed)
    return list(ds.recordings), list(ds.annotations)


class _Counting:
    """A prefix-lr factory that counts the estimators it makes (one per fit)."""

    def __init__(self, C=1.0):
        self.calls = 0
        self.C = C

    def __call__(self):
        from cttm.models.prefix_lr import PrefixLogisticClassifier

        self.calls += 1
        return PrefixLogisticClassifier(random_state=0, C=self.C)


def _run(recs, anns, folds, *, resume=False, factory=None, n_jobs=1, thresholds=None):
    kwargs = {} if thresholds is None else {"thresholds": thresholds}
    return evaluate_online(recs, anns, factory or _Counting(), mode="window",
                           method="prefix-lr", policy=mode_policy("window"),
                           goal=OperatingGoal(max_false_per_min=1.0), train_hop_samples=10,
                           n_boot=200, seed=0, n_jobs=n_jobs, fold_dir=folds, resume=resume,
                           **kwargs)


def _same(a, b):
    def strip(block):
        return json.dumps({k: v for k, v in block.items() if k not in TIMING},
                          sort_keys=True, default=str)

    return strip(a) == strip(b)


@pytest.fixture(scope="module")
def first(tmp_path_factory):
    recs, anns = _small_data()
    folds = tmp_path_factory.mktemp("first") / "folds"
    return recs, anns, folds, _run(recs, anns, folds)


def test_each_fold_is_written_when_it_ends(first):
    _, _, folds, result = first
    names = sorted(p.name for p in folds.iterdir())
    assert names == ["prefix-lr-window-P01.npz", "prefix-lr-window-P02.npz",
                     "prefix-lr-window-P03.npz"]
    assert result["folds_reused"] == 0 and result["fold_seconds"] > 0
    with np.load(folds / names[0], allow_pickle=False) as z:
        header = json.loads(str(z["header"]))
        assert header["held_out"] == "P01" and header["seconds"] > 0
        assert z["p_give_0"].shape == (first[0][0].n_samples,)


def test_a_resumed_run_reuses_the_folds_it_has_and_equals_a_run_made_at_once(first, tmp_path):
    import shutil

    recs, anns, folds, result = first
    again = tmp_path / "folds"
    shutil.copytree(folds, again)
    (again / "prefix-lr-window-P02.npz").unlink()  # the run stopped during fold P02
    (again / "prefix-lr-window-P02.npz.part").write_bytes(b"half a file")  # left by a kill
    counting = _Counting()
    resumed = _run(recs, anns, again, resume=True, factory=counting)
    assert resumed["folds_reused"] == 2
    # the fingerprint's estimator, P02's model and its 2 inner fits (two training subjects)
    assert counting.calls == 1 + 1 + 2
    assert _same(resumed, result)
    fresh = _Counting()
    _run(recs, anns, tmp_path / "fresh", factory=fresh)
    assert fresh.calls == 1 + 3 * 3  # nothing to reuse: every fold is fitted
    # fold files from a parallel run are the same folds
    parallel = _run(recs, anns, again, resume=True, n_jobs=2)
    assert parallel["folds_reused"] == 3 and _same(parallel, result)


def test_without_resume_every_fold_is_run_again(first, tmp_path):
    import shutil

    recs, anns, folds, result = first
    again = tmp_path / "folds"
    shutil.copytree(folds, again)
    counting = _Counting()
    rerun = _run(recs, anns, again, factory=counting)
    assert rerun["folds_reused"] == 0 and counting.calls == 1 + 3 * 3 and _same(rerun, result)


@pytest.mark.parametrize("change", ["data", "estimator", "thresholds"])
def test_a_fold_file_made_otherwise_is_refused_with_its_name(first, tmp_path, change):
    import shutil

    recs, anns, folds, _ = first
    again = tmp_path / "folds"
    shutil.copytree(folds, again)
    kwargs = {}
    if change == "data":  # P03's recording altered: every fold's training or test data differ
        r = recs[2]
        recs = recs[:2] + [Recording(signals=r.signals + 1e-9, channel_names=r.channel_names,
                                     sample_rate_hz=r.sample_rate_hz, subject=r.subject,
                                     trial=r.trial)]
    elif change == "estimator":
        kwargs["factory"] = _Counting(C=0.5)
    else:
        kwargs["thresholds"] = (0.5, 0.9)
    with pytest.raises(DataError, match="prefix-lr-window-P01.npz was made with other data "
                                        "or settings"):
        _run(recs, anns, again, resume=True, **kwargs)


def test_threads_do_not_change_the_fingerprint():
    from cttm.models.cttm import CTTMClassifier
    from cttm.stream.evaluate import estimator_fingerprint

    one = estimator_fingerprint(CTTMClassifier(random_state=0, n_jobs=1))
    two = estimator_fingerprint(CTTMClassifier(random_state=0, n_jobs=2))
    other = estimator_fingerprint(CTTMClassifier(random_state=1, n_jobs=1))
    assert one == two and one != other
    assert one["class"] == "cttm.models.cttm.CTTMClassifier" and "config" in one


@pytest.mark.parametrize("damage", ["garbage", "short_trace", "no_seconds"])
def test_a_damaged_fold_file_is_refused_with_its_name(first, tmp_path, damage):
    import shutil

    recs, anns, folds, _ = first
    again = tmp_path / "folds"
    shutil.copytree(folds, again)
    path = again / "prefix-lr-window-P02.npz"
    if damage == "garbage":
        path.write_bytes(b"PK\x03\x04 not a zip")
        message = "prefix-lr-window-P02.npz is not a readable fold file"
    else:
        with np.load(path, allow_pickle=False) as z:
            arrays = {k: z[k] for k in z.files}
        header = json.loads(str(arrays["header"]))
        if damage == "short_trace":
            arrays["p_give_0"] = arrays["p_give_0"][:-1]
            message = "does not hold the traces of subject P02's 1 recordings"
        else:
            del header["seconds"]
            arrays["header"] = np.array(json.dumps(header))
            message = "lacks the fold's seconds"
        with open(path, "wb") as fh:
            np.savez(fh, **arrays)
    with pytest.raises(DataError, match=message):
        _run(recs, anns, again, resume=True)


def test_the_cli_goes_on_with_resume_and_refuses_a_full_folder_without_it(tmp_path):
    from typer.testing import CliRunner

    from cttm.cli import app

    runner = CliRunner()
    out = tmp_path / "online"
    args = ["evaluate-online", "synthetic", "--methods", "prefix-lr", "--mode", "event",
            "--subjects", "3", "--n-boot", "200", "--n-jobs", "1", "--out", str(out)]
    result = runner.invoke(app, args)
    assert result.exit_code == 0, result.output
    first = json.loads((out / "results.json").read_text())["online"]
    (out / "folds" / "prefix-lr-event-P03.npz").unlink()
    refused = runner.invoke(app, args)
    assert refused.exit_code == 1 and "--force" in refused.output
    resumed = runner.invoke(app, [*args, "--resume"])
    assert resumed.exit_code == 0, resumed.output
    again = json.loads((out / "results.json").read_text())["online"]
    a, b = (x["methods"]["prefix-lr"]["event"] for x in (first, again))
    assert b["folds_reused"] == 2 and _same(a, b)
    assert "prefix-lr (event): 2 of 3 folds read back from" in resumed.output
    assert "folds_reused" in (out / "online_summary.tsv").read_text()
