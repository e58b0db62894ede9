"""results.json, report.md and the F1 figure carry bootstrap intervals; --repeats spreads."""

import json

import numpy as np
import pytest
from typer.testing import CliRunner

from cttm.cli import app
from cttm.data.synthetic import SimulatorConfig, simulate
from cttm.evaluation import strip_timing
from cttm.experiment import DatasetInfo, run_experiment

runner = CliRunner()


@pytest.fixture(scope="module")
def info():
    ds = simulate(SimulatorConfig(n_subjects=4, n_trials=1), seed=3)
    return DatasetInfo(name="tiny", events=ds.events)


@pytest.fixture(scope="module")
def with_ci(info, tmp_path_factory):
    out = tmp_path_factory.mktemp("ci")
    res = run_experiment(info, methods=("dtw", "prefix-lr"), taus=(0.3, 1.0), seed=0,
                         n_jobs=1, out=out, n_boot=1000, repeats=2)
    return res, out


def test_every_metric_has_an_interval_around_its_point(with_ci):
    res, _ = with_ci
    assert res["bootstrap"]["n_boot"] == 1000 and res["bootstrap"]["unit"] == "subject"
    assert res["bootstrap"]["reference"] == "prefix-lr" and res["bootstrap"]["n_units"] == 4
    for block in res["methods"].values():
        for metric in ("f1_give", "macro_f1", "balanced_accuracy", "precision", "recall",
                       "accuracy"):
            ci = np.asarray(block["ci"][metric])
            assert ci.shape == (2, 2)
            assert np.all(ci[:, 0] <= np.asarray(block[metric]) + 1e-12)
            assert np.all(np.asarray(block[metric]) <= ci[:, 1] + 1e-12)
    for sweep in res["early_decision"].values():
        assert all(r["ci"]["accuracy"][0] <= r["accuracy"] <= r["ci"]["accuracy"][1]
                   for r in sweep)


def test_paired_difference_to_the_reference(with_ci):
    res, _ = with_ci
    assert set(res["differences"]) == {"dtw"}
    d = res["differences"]["dtw"]["macro_f1"]
    want = np.subtract(res["methods"]["dtw"]["macro_f1"], res["methods"]["prefix-lr"]["macro_f1"])
    np.testing.assert_allclose(d["diff"], want, atol=1e-12)
    assert all(lo <= v <= hi for v, (lo, hi) in zip(d["diff"], d["ci"], strict=True))


def test_intervals_leave_the_point_numbers_unchanged(info, with_ci, tmp_path):
    res, _ = with_ci
    plain = run_experiment(info, methods=("dtw", "prefix-lr"), taus=(0.3, 1.0), seed=0,
                           n_jobs=1, out=tmp_path, n_boot=0, figures=False)
    assert "bootstrap" not in plain and "ci" not in plain["methods"]["dtw"]
    for name in ("dtw", "prefix-lr"):
        a = strip_timing(plain["methods"][name])
        b = {k: v for k, v in strip_timing(res["methods"][name]).items() if k != "ci"}
        assert a == b


def test_repeats_report_the_spread_over_seeds(with_ci):
    res, _ = with_ci
    rep = res["repeats"]
    assert rep["seeds"] == [0, 1]
    lr = rep["methods"]["prefix-lr"]["macro_f1"]
    assert lr["sd"] == [0.0, 0.0]  # deterministic method: no seed spread
    dtw = rep["methods"]["dtw"]["macro_f1"]
    np.testing.assert_allclose(dtw["values"][0], res["methods"]["dtw"]["macro_f1"])
    assert all(lo <= m <= hi for m, lo, hi in zip(dtw["mean"], dtw["min"], dtw["max"],
                                                  strict=True))


def test_report_shows_intervals_and_differences(with_ci):
    _, out = with_ci
    report = (out / "report.md").read_text()
    assert "## Paired differences to prefix-lr" in report
    assert "percentile intervals of a subject bootstrap" in report
    assert "## Spread over model seeds" in report
    row = next(line for line in report.splitlines() if line.startswith("| dtw |"))
    assert "[" in row and "]" in row
    written = json.loads((out / "results.json").read_text())
    np.testing.assert_allclose(written["methods"]["dtw"]["ci"]["macro_f1"],
                               with_ci[0]["methods"]["dtw"]["ci"]["macro_f1"])
    assert (out / "f1_curve.png").read_bytes()[:4] == b"\x89PNG"


def test_cli_rejects_too_few_replicates(tmp_path):
    result = runner.invoke(app, ["evaluate", "synthetic", "--methods", "prefix-lr",
                                 "--n-boot", "10", "--out", str(tmp_path), "--taus", "1.0"])
    assert result.exit_code == 1 and "--n-boot" in result.output
