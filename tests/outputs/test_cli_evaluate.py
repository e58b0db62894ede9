"""`cttm evaluate` and `cttm demo` end to end on a small simulated dataset with few τ."""

import json

import numpy as np
import pytest
from typer.testing import CliRunner

import cttm.experiment
from cttm.cli import app
from cttm.config import PAPER_TAUS, CTTMConfig, FeatureConfig, TrainingConfig
from cttm.experiment import resolve_dataset, run_experiment
from cttm.models.registry import method_names

# The demo runs every method but the anchors, which run only when named.
DEMO_METHODS = list(method_names(in_demo=True))  # what `cttm demo` runs

runner = CliRunner()
FAST = CTTMConfig(features=FeatureConfig(n_selected=2),
                  training=TrainingConfig(n_presentations=40))


@pytest.fixture(scope="module")
def dataset(tmp_path_factory):
    out = tmp_path_factory.mktemp("cli") / "ds"
    result = runner.invoke(app, ["simulate", "--out", str(out), "--subjects", "3", "--trials",
                                 "1", "--seed", "2", "--csv"])
    assert result.exit_code == 0, result.output
    return out


def test_evaluate_writes_results_report_and_figures(dataset, tmp_path):
    out = tmp_path / "run"
    result = runner.invoke(app, ["evaluate", str(dataset), "--methods", "prefix-lr,dtw",
                                 "--taus", "0.5,1.0", "--n-boot", "0", "--n-jobs", "1",
                                 "--out", str(out)])
    assert result.exit_code == 0, result.output
    assert "F1(give) by τ" in result.output and "all-give" in result.output
    results = json.loads((out / "results.json").read_text())
    assert results["taus"] == [0.5, 1.0]
    assert list(results["methods"]) == ["prefix-lr", "dtw"]
    for block in results["methods"].values():
        assert len(block["f1_give"]) == 2
        assert all(0.0 <= v <= 1.0 for v in block["f1_give"])
    assert (out / "report.md").read_text().strip()
    assert any(p.suffix == ".png" for p in out.rglob("*"))

    # the command adds nothing to the library's numbers
    direct = run_experiment(str(dataset), methods=["prefix-lr", "dtw"], out=tmp_path / "lib",
                            taus=(0.5, 1.0), n_boot=0, n_jobs=1, figures=False)
    for name in ("prefix-lr", "dtw"):
        np.testing.assert_array_equal(results["methods"][name]["f1_give"],
                                      direct["methods"][name]["f1_give"])


def test_evaluate_refuses_bad_taus_in_one_line(dataset, tmp_path):
    result = runner.invoke(app, ["evaluate", str(dataset), "--taus", "0.5,x",
                                 "--out", str(tmp_path / "run")])
    assert result.exit_code == 1 and "--taus must be comma-separated numbers" in result.output
    assert "Traceback" not in result.output


def test_demo_runs_every_method_on_the_built_in_dataset(dataset, tmp_path, monkeypatch):
    # demo's own choices are recorded; the run itself is shrunk to the small dataset,
    # a fast CTTM configuration and two τ so that it fits in a unit test.
    asked = {}
    real = cttm.experiment.run_experiment

    def shrunk(spec, **kwargs):
        asked.update(spec=spec, **kwargs)
        kwargs.update(taus=(0.5, 1.0), config=FAST, n_boot=0, figures=False)
        return real(resolve_dataset(str(dataset)), **kwargs)

    monkeypatch.setattr(cttm.experiment, "run_experiment", shrunk)
    out = tmp_path / "demo"
    result = runner.invoke(app, ["demo", "--out", str(out), "--n-jobs", "1", "--seed", "1"])
    assert result.exit_code == 0, result.output
    assert asked["spec"] == "synthetic" and asked["methods"] == DEMO_METHODS
    assert tuple(asked["taus"]) == PAPER_TAUS and asked["seed"] == 1
    results = json.loads((out / "results.json").read_text())
    assert list(results["methods"]) == DEMO_METHODS
    for name in DEMO_METHODS:
        assert name in result.output
        assert len(results["methods"][name]["f1_give"]) == 2


def test_demo_scheduler_option_reaches_the_experiment(dataset, tmp_path, monkeypatch):
    asked = {}
    real = cttm.experiment.run_experiment

    def shrunk(spec, **kwargs):
        asked.update(kwargs)
        kwargs.update(methods=["prefix-lr"], taus=(0.5, 1.0), n_boot=0, figures=False,
                      scheduler=None)
        return real(resolve_dataset(str(dataset)), **kwargs)

    monkeypatch.setattr(cttm.experiment, "run_experiment", shrunk)
    result = runner.invoke(app, ["demo", "--out", str(tmp_path / "demo"), "--scheduler",
                                 "tcp://10.0.0.5:8786"])
    assert result.exit_code == 0, result.output
    assert asked["scheduler"] == "tcp://10.0.0.5:8786"


def test_evaluate_svm_search_option_runs_and_records_the_search(dataset, tmp_path):
    # --svm-search reaches every method with a searched SVM (here Ishii), is recorded in
    # results.json, and gives what the estimator with that search gives; other methods
    # ignore it.
    from cttm.evaluation import evaluate_early
    from cttm.experiment import make_estimator

    out = tmp_path / "run"
    result = runner.invoke(app, ["evaluate", str(dataset), "--methods", "ishii,dtw",
                                 "--taus", "0.5,1.0", "--n-boot", "0", "--n-jobs", "1",
                                 "--svm-search", "exhaustive", "--out", str(out)])
    assert result.exit_code == 0, result.output
    results = json.loads((out / "results.json").read_text())
    assert results["config"]["svm_search"]["ishii"]["search"] == "exhaustive"
    assert results["config"]["estimators"]["ishii"]["search"] == "exhaustive"
    assert "dtw" not in results["config"]["svm_search"]
    ds = resolve_dataset(str(dataset))
    ev = ds.events
    est = make_estimator("ishii", channel_names=ev.channel_names, seed=0, n_jobs=1,
                         sample_rate_hz=ev.sample_rate_hz)
    assert est.get_params()["search"] == "path"  # the default the option replaced
    direct = evaluate_early(est.set_params(search="exhaustive"), list(ev.X), ev.y, ev.groups,
                            taus=(0.5, 1.0))
    np.testing.assert_array_equal(results["methods"]["ishii"]["f1_give"],
                                  [row["f1_give"] for row in direct.per_tau()])
    assert make_estimator("dtw", channel_names=ev.channel_names, seed=0, n_jobs=1,
                          svm_search="exhaustive").get_params().get("search") is None
    # cttm-plus's SVM candidates take it too
    assert make_estimator("cttm-plus", channel_names=ev.channel_names, seed=0, n_jobs=1,
                          svm_search="exhaustive").get_params()["search"] == "exhaustive"


def test_evaluate_svm_neighbourhood_option_reaches_the_path_searches_only(dataset, tmp_path):
    # --svm-neighbourhood sets the climb of the methods whose search is the path (Ishii by
    # default, whose own climb has 4 neighbours), is recorded in results.json, and gives
    # what the estimator with it gives.
    from cttm.evaluation import evaluate_early
    from cttm.experiment import make_estimator

    out = tmp_path / "run"
    result = runner.invoke(app, ["evaluate", str(dataset), "--methods", "ishii",
                                 "--taus", "0.5,1.0", "--n-boot", "0", "--n-jobs", "1",
                                 "--svm-neighbourhood", "8", "--out", str(out)])
    assert result.exit_code == 0, result.output
    results = json.loads((out / "results.json").read_text())
    assert results["config"]["svm_search"]["ishii"] == {"grid": "small", "search": "path",
                                                        "neighbourhood": 8}
    assert results["config"]["estimators"]["ishii"]["neighbourhood"] == 8
    ev = resolve_dataset(str(dataset)).events
    est = make_estimator("ishii", channel_names=ev.channel_names, seed=0, n_jobs=1,
                         sample_rate_hz=ev.sample_rate_hz)
    assert est.get_params()["neighbourhood"] == 4  # the default the option replaced
    direct = evaluate_early(est.set_params(neighbourhood=8), list(ev.X), ev.y, ev.groups,
                            taus=(0.5, 1.0))
    np.testing.assert_array_equal(results["methods"]["ishii"]["f1_give"],
                                  [row["f1_give"] for row in direct.per_tau()])
    # a method whose search is not the path keeps its neighbourhood (unused)
    assert make_estimator("cttm", channel_names=ev.channel_names, seed=0, n_jobs=1,
                          svm_neighbourhood=4).get_params()["neighbourhood"] == 8
    assert make_estimator("cttm", channel_names=ev.channel_names, seed=0, n_jobs=1,
                          svm_search="path", svm_neighbourhood=4).get_params()[
        "neighbourhood"] == 4


@pytest.mark.parametrize("args,needle", [
    (["--svm-neighbourhood", "6"], "The option --svm-neighbourhood must be one of 8, 4 "
                                   "(grid neighbours the 'path' search's climb scores). Got 6."),
    (["--svm-search", "exhaustive", "--svm-neighbourhood", "4"],
     "The option --svm-neighbourhood (4) is for --svm-search path only; got --svm-search "
     "exhaustive."),
])
def test_bad_svm_neighbourhood_is_a_one_line_error_before_any_work(dataset, tmp_path, args,
                                                                   needle):
    result = runner.invoke(app, ["evaluate", str(dataset), "--methods", "ishii", *args,
                                 "--out", str(tmp_path / "run")])
    assert result.exit_code == 1, result.output
    assert needle in " ".join(result.output.split())
    assert "Traceback" not in result.output and not (tmp_path / "run" / "results.json").exists()


@pytest.mark.parametrize("command", ["evaluate", "demo"])
def test_unknown_svm_search_is_a_one_line_error_before_any_work(dataset, tmp_path, command):
    args = ([command, str(dataset)] if command == "evaluate" else [command]) + [
        "--svm-search", "grid", "--out", str(tmp_path / "run")]
    result = runner.invoke(app, args)
    assert result.exit_code == 1, result.output
    assert "The SVM search must be one of exhaustive, halving, path. Got 'grid'." in \
        result.output
    assert "Traceback" not in result.output and not (tmp_path / "run" / "results.json").exists()
