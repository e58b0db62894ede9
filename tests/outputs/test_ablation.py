"""The ablation command: its paper row is CTTM, its table names what is missing."""

import json

import numpy as np
import pytest
from typer.testing import CliRunner

from cttm.ablation import render_ablation, run_ablation
from cttm.cli import app
from cttm.config import CTTMConfig, TrainingConfig
from cttm.data.synthetic import SimulatorConfig, simulate
from cttm.evaluation.loso import evaluate_early
from cttm.exceptions import ConfigError
from cttm.experiment import DatasetInfo
from cttm.models.cttm import CTTMClassifier

FAST = CTTMConfig(training=TrainingConfig(n_presentations=40))
TAUS = (0.3, 1.0)
runner = CliRunner()


@pytest.fixture(scope="module")
def info():
    return DatasetInfo(name="tiny", events=simulate(SimulatorConfig(n_subjects=3, n_trials=1),
                                                    seed=11).events)


@pytest.fixture(scope="module")
def ablation(info, tmp_path_factory):
    out = tmp_path_factory.mktemp("abl")
    res = run_ablation(info, out_dir=out, rows=["paper", "no-network", "readout-lr"],
                       taus=TAUS, n_jobs=1, n_boot=1000, config=FAST, command="cttm ablation x")
    return res, out


def test_paper_row_is_cttm(info, ablation):
    res, _ = ablation
    ev = info.events
    # The ablation's rows search each τ's grid exhaustively (the paper's search).
    cttm = evaluate_early(CTTMClassifier(FAST, random_state=0, search="exhaustive"),
                          list(ev.X), ev.y, ev.groups, taus=TAUS)
    rows = cttm.per_tau()
    np.testing.assert_allclose(res["rows"]["paper"]["macro_f1"], [r["macro_f1"] for r in rows])
    np.testing.assert_allclose(res["rows"]["paper"]["f1_give"], [r["f1_give"] for r in rows])


def test_rows_have_intervals_and_paired_differences(ablation):
    res, out = ablation
    for name in ("no-network", "readout-lr"):
        block = res["rows"][name]
        d = block["vs_paper"]
        want = np.subtract(block["macro_f1"], res["rows"]["paper"]["macro_f1"])
        np.testing.assert_allclose(d["diff"], want, atol=1e-12)
        for v, (lo, hi) in zip(block["macro_f1"], block["ci"]["macro_f1"], strict=True):
            assert lo <= v <= hi
    assert "vs_paper" not in res["rows"]["paper"]
    assert json.loads((out / "tiny.json").read_text())["rows"].keys() == res["rows"].keys()


def test_table_names_missing_cells_and_merges_later_rows(info, ablation, tmp_path):
    _, out = ablation
    doc = render_ablation(out, tmp_path / "ablation.md").read_text()
    assert "| no-network |" in doc and "`cttm ablation x`" in doc
    assert "Rows not run (yet):" in doc and "tiny: windowed" in doc
    assert "Datasets not run (yet): synthetic, hri, watch, blink." in doc
    assert "| windowed | not run |" in doc


def test_rendering_keeps_the_text_around_the_table(ablation, tmp_path):
    _, out = ablation
    path = tmp_path / "ablation.md"
    once = render_ablation(out, path).read_text().count("| no-network |")
    path.write_text("# Title\n\nFindings before.\n\n" + path.read_text().split("\n", 2)[2]
                    + "\nFindings after.\n")
    render_ablation(out, path)
    text = path.read_text()
    assert text.startswith("# Title\n\nFindings before.") and "Findings after." in text
    assert text.count("| no-network |") == once


def test_unknown_row_is_a_config_error(info):
    with pytest.raises(ConfigError, match="Unknown ablation row"):
        run_ablation(info, rows=["magic"])


def test_cli_renders_from_existing_results(ablation, tmp_path):
    _, out = ablation
    doc = tmp_path / "a.md"
    result = runner.invoke(app, ["ablation", "--out-dir", str(out), "--doc", str(doc)])
    assert result.exit_code == 0, result.output
    assert doc.read_text().startswith("# Ablation: why CTTM loses early")


def test_smaller_simulator_spec():
    from cttm.experiment import resolve_dataset

    info = resolve_dataset("synthetic:3x1", seed=2)
    assert len(set(info.events.groups)) == 3
    with pytest.raises(ConfigError, match="SUBJECTSxTRIALS"):
        resolve_dataset("synthetic:three")


def test_an_svm_row_is_cttm_plus_with_the_exhaustive_search(info, ablation):
    """Rows other than the paper's keep the search their published numbers ran: the
    no-network row is CTTMPlusClassifier with that one candidate and search="exhaustive"."""
    from cttm.models.cttm_plus import CTTMPlusClassifier

    res, _ = ablation
    ev = info.events
    plus = CTTMPlusClassifier(FAST, taus=TAUS, selection="events", n_features=10,
                              descriptor="input", readout="svm", search="exhaustive",
                              channel_names=list(ev.channel_names), random_state=0)
    rows = evaluate_early(plus, list(ev.X), ev.y, ev.groups, taus=TAUS).per_tau()
    np.testing.assert_allclose(res["rows"]["no-network"]["macro_f1"],
                               [r["macro_f1"] for r in rows])
    np.testing.assert_allclose(res["rows"]["no-network"]["f1_give"],
                               [r["f1_give"] for r in rows])
