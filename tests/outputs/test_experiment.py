"""The main job end to end on a tiny dataset: files, schema, determinism, CLI commands."""

import json

import pytest
from typer.testing import CliRunner

from cttm.cli import app
from cttm.config import CTTMConfig, FeatureConfig, TrainingConfig
from cttm.data.synthetic import SimulatorConfig, simulate
from cttm.data.tables import save_dataset
from cttm.evaluation import strip_timing
from cttm.experiment import DatasetInfo, run_experiment

FAST = CTTMConfig(features=FeatureConfig(n_selected=3), training=TrainingConfig(n_presentations=60))
runner = CliRunner()


@pytest.fixture(scope="module")
def tiny():
    return simulate(SimulatorConfig(n_subjects=3, n_trials=1), seed=7)


def test_run_experiment_writes_schema_report_and_figures(tmp_path, tiny):
    info = DatasetInfo(name="tiny", events=tiny.events)
    kwargs = dict(methods=("cttm", "prefix-lr"), taus=(0.5, 1.0), seed=1, n_jobs=1,
                  config=FAST)
    a = run_experiment(info, out=tmp_path / "a", **kwargs)
    written = json.loads((tmp_path / "a" / "results.json").read_text())
    assert written["dataset"]["counts"] == tiny.events.counts()
    assert written["dataset"]["n_subjects"] == 3 and written["taus"] == [0.5, 1.0]
    for method in ("cttm", "prefix-lr"):
        block = written["methods"][method]
        for key in ("f1_give", "f1_give_fold_mean", "f1_give_fold_sd", "macro_f1",
                    "balanced_accuracy", "precision", "recall"):
            assert len(block[key]) == 2 and all(0 <= v <= 1 for v in block[key])
    assert set(written["early_decision"]) == {"cttm", "prefix-lr"}
    assert written["config"]["cttm"]["training"]["n_presentations"] == 60
    assert {"numpy", "cttm", "scikit-learn"} <= set(written["versions"])
    for name in ("f1_curve.png", "firing_maps.png", "nhnf.png"):
        assert (tmp_path / "a" / name).read_bytes()[:4] == b"\x89PNG"
    report = (tmp_path / "a" / "report.md").read_text()
    assert "| cttm |" in report and "paper, private data" not in report  # text, not points
    assert "0.683" in report and "human observers" in report.lower()
    # same seed → identical results apart from timing
    b = run_experiment(info, out=tmp_path / "b", **kwargs)
    assert strip_timing({k: v for k, v in a.items() if k != "figures"}) == strip_timing(
        {k: v for k, v in b.items() if k != "figures"})


def test_unknown_method_and_dataset_are_one_line_errors(tmp_path):
    result = runner.invoke(app, ["evaluate", "synthetic", "--methods", "magic", "--out",
                                 str(tmp_path)])
    assert result.exit_code == 1 and "Unknown method(s) ['magic']" in result.output
    result = runner.invoke(app, ["evaluate", str(tmp_path / "nowhere")])
    assert result.exit_code == 1 and "Unknown dataset" in result.output
    assert "Traceback" not in result.output


def test_features_train_predict_raster_commands(tmp_path, tiny):
    folder = tmp_path / "ds"
    save_dataset(folder, tiny.recordings, tiny.annotations, name="tiny", units=tiny.units)
    result = runner.invoke(app, ["features", str(folder), "--top", "5"])
    assert result.exit_code == 0, result.output
    assert "Top 5 encodings" in result.output and (folder / "features.tsv").is_file()
    model = tmp_path / "m.cttm.npz"
    result = runner.invoke(app, ["train", str(folder), "--out", str(model), "--taus", "0.5,1.0"])
    assert result.exit_code == 0, result.output
    result = runner.invoke(app, ["predict", str(model), str(folder), "--tau", "0.5", "--out",
                                 str(tmp_path / "p.tsv")])
    assert result.exit_code == 0, result.output
    assert "F1(give)" in result.output
    lines = (tmp_path / "p.tsv").read_text().splitlines()
    assert len(lines) == len(tiny.events) + 1 and lines[0].startswith("subject")
    result = runner.invoke(app, ["raster", str(model), str(folder), "--event", "3", "--out",
                                 str(tmp_path / "r.png")])
    assert result.exit_code == 0, result.output
    assert (tmp_path / "r.png").read_bytes()[:4] == b"\x89PNG"
    result = runner.invoke(app, ["predict", str(model), str(folder), "--tau", "0.3"])
    assert result.exit_code == 1 and "has no model for τ = 0.3" in result.output


def test_results_record_the_dataset_spec_as_given(tmp_path):
    out = run_experiment("synthetic:3x1", methods=("prefix-lr",), taus=(1.0,), seed=0,
                         n_jobs=1, out=tmp_path / "r", figures=False, n_boot=0, data_seed=7)
    written = json.loads((tmp_path / "r" / "results.json").read_text())
    assert written["dataset"]["spec"] == out["dataset"]["spec"] == "synthetic:3x1"
    assert written["dataset"]["n_subjects"] == 3
    info = DatasetInfo(name="tiny", events=simulate(SimulatorConfig(n_subjects=3, n_trials=1),
                                                      seed=7).events)
    given = run_experiment(info, methods=("prefix-lr",), taus=(1.0,), n_jobs=1,
                           out=tmp_path / "s", figures=False, n_boot=0)
    assert given["dataset"]["spec"] is None
    # Same data either way: the spec only says how it was named.
    assert given["methods"]["prefix-lr"]["f1_give"] == written["methods"]["prefix-lr"]["f1_give"]
