"""`cttm train / inspect / predict / raster`: every method deploys through the command line.

Each method trains on a small simulated dataset, writes its model file and Markdown card,
reloads, is inspected and predicts; the labels the CLI prints are the model's own (the
reloaded model's `predict_with_proba_taus`), and data without labels, with reordered
channels or from an XDF file are predicted by channel name.
"""

from __future__ import annotations

import json

import numpy as np
import pandas as pd
import pytest
from typer.testing import CliRunner
from xdf_writer import XdfWriter

from cttm.cli import app
from cttm.config import CTTMConfig, FeatureConfig, TrainingConfig, to_toml
from cttm.experiment import ANCHOR_METHODS, METHODS, resolve_dataset
from cttm.models.persist import load_model, load_model_file

runner = CliRunner()
# The anchors are not saved as model files (`cttm train` refuses them: test_anchors.py).
SAVED_METHODS = [m for m in METHODS if m not in ANCHOR_METHODS]
TAUS = "0.3,1.0"


@pytest.fixture(scope="module")
def workspace(tmp_path_factory):
    root = tmp_path_factory.mktemp("deploy")
    result = runner.invoke(app, ["simulate", "--out", str(root / "ds"), "--subjects", "3",
                                 "--trials", "1", "--seed", "4"])
    assert result.exit_code == 0, result.output
    fast = CTTMConfig(features=FeatureConfig(n_selected=3),
                      training=TrainingConfig(n_presentations=60))
    (root / "fast.toml").write_text(to_toml(fast), encoding="utf-8")
    return root


@pytest.fixture(scope="module")
def trained(workspace):
    paths = {}
    for method in SAVED_METHODS:
        out = workspace / "models" / f"{method}.cttm.npz"
        args = ["train", str(workspace / "ds"), "--method", method, "--out", str(out),
                "--taus", TAUS, "--config", str(workspace / "fast.toml"), "--n-jobs", "1"]
        if method == "prefix-lr":
            args.append("--cv")
        result = runner.invoke(app, args)
        assert result.exit_code == 0, (method, result.output)
        assert f"{method}: trained on 119 events of 3 subjects" in result.output
        paths[method] = out
    return paths


@pytest.mark.parametrize("method", SAVED_METHODS)
def test_every_method_trains_saves_reloads_inspects_and_predicts(workspace, trained, method):
    path = trained[method]
    card_md = path.with_suffix(".md")
    assert path.is_file() and card_md.is_file()
    loaded = load_model_file(path)
    assert loaded.header["method"] == method
    card = loaded.extra["card"]
    assert card["method"] == method and card["training_data"]["subjects"] == ["P01", "P02",
                                                                              "P03"]
    assert card["sample_rate_hz"] == 20.0 and len(card["channels"]) == 50
    # inspect: the Markdown card written at training time, and --json with the digest
    result = runner.invoke(app, ["inspect", str(path)])
    assert result.exit_code == 0, result.output
    assert result.output == card_md.read_text(encoding="utf-8")
    assert loaded.sha256 in result.output and "## Training data" in result.output
    result = runner.invoke(app, ["inspect", str(path), "--json"])
    assert result.exit_code == 0, result.output
    info = json.loads(result.output)
    assert info["sha256"] == loaded.sha256 and info["method"] == method
    assert info["card"]["training_data"]["counts"] == card["training_data"]["counts"]
    # predict: labels are the reloaded model's own, at every τ asked for
    out = workspace / f"pred-{method}.tsv"
    result = runner.invoke(app, ["predict", str(path), str(workspace / "ds"), "--tau", TAUS,
                                 "--out", str(out)])
    assert result.exit_code == 0, result.output
    assert "τ = 0.3: F1(give)" in result.output and "on 119 events" in result.output
    frame = pd.read_csv(out, sep="\t")
    ev = resolve_dataset(str(workspace / "ds")).events
    labels, proba = load_model(path).predict_with_proba_taus(list(ev.X), (0.3, 1.0))
    for t, tau in enumerate((0.3, 1.0)):
        part = frame[frame["tau"] == tau]
        assert part["predicted"].tolist() == labels[t].tolist()
        np.testing.assert_allclose(part["p_give"].to_numpy(), proba[t, :, 1], rtol=0,
                                   atol=1e-12)
        assert part["label"].tolist() == ev.y.tolist()


def test_the_card_of_cttm_plus_lists_its_choice_per_tau(trained):
    model = load_model(trained["cttm-plus"])
    card = load_model_file(trained["cttm-plus"]).extra["card"]
    assert [(c["tau"], c["descriptor"], c["m"], c["readout"]) for c in card["inner_choice"]] \
        == [(c["tau"], c["descriptor"], c["m"], c["readout"]) for c in model.choices_]
    # the card says which grid search each τ's SVM candidates ran
    assert [c["search"] for c in card["inner_choice"]] == [model.search] * len(model.choices_)
    assert [s["name"] for s in card["selected_encodings"]] == list(
        model.front_end().extractor.selected_names_)
    text = trained["cttm-plus"].with_suffix(".md").read_text(encoding="utf-8")
    assert "## Readout chosen per τ by inner cross-validation" in text
    assert "| 0.3 | " + card["inner_choice"][0]["descriptor"] in text


def test_the_cv_scores_per_tau_are_stored_in_the_card(trained):
    card = load_model_file(trained["prefix-lr"]).extra["card"]
    cv = card["cross_validation"]
    assert "leave-one-subject-out over the 3 training subjects" in cv["protocol"]
    assert [row["tau"] for row in cv["rows"]] == [0.3, 1.0]
    assert all(0.0 <= row["f1_give"] <= 1.0 for row in cv["rows"])
    assert load_model_file(trained["ishii"]).extra["card"]["cross_validation"] is None
    text = trained["prefix-lr"].with_suffix(".md").read_text(encoding="utf-8")
    assert "| 0.3 |" in text and "leave-one-subject-out" in text


def _unlabelled_trial(workspace, reverse=True):
    trial = workspace / "ds" / "sub-P02" / "trial-1"
    signals = pd.read_parquet(trial / "signals.parquet")
    columns = [signals.columns[0], *(reversed(signals.columns[1:]) if reverse
                                     else signals.columns[1:])]
    signals[columns].to_csv(workspace / "signals.csv", index=False)
    events = pd.read_csv(trial / "events.tsv", sep="\t")
    events[["onset", "duration"]].to_csv(workspace / "onsets.tsv", sep="\t", index=False)
    return signals, events


@pytest.mark.parametrize("method", ["prefix-lr", "cttm"])
def test_a_signals_table_without_labels_in_another_column_order_is_used_by_name(
        workspace, trained, method):
    _, events = _unlabelled_trial(workspace)
    out = workspace / "unlabelled.tsv"
    result = runner.invoke(app, ["predict", str(trained[method]), str(workspace / "signals.csv"),
                                 "--events", str(workspace / "onsets.tsv"), "--out", str(out)])
    assert result.exit_code == 0, result.output
    assert "no labels in the data" in result.output
    got = pd.read_csv(out, sep="\t")
    assert "label" not in got.columns and len(got) == len(events)
    ev = resolve_dataset(str(workspace / "ds")).events
    mine = ev.subjects == "P02"
    labels, proba = load_model(trained[method]).predict_with_proba_taus(
        [x for x, keep in zip(ev.X, mine, strict=True) if keep], (1.0,))
    assert got["predicted"].tolist() == labels[0].tolist()
    np.testing.assert_allclose(got["p_give"], proba[0, :, 1], rtol=0, atol=1e-12)


def test_an_xdf_recording_with_an_events_table_is_predicted(workspace, trained):
    pytest.importorskip("pyxdf", reason="pyxdf (extra [xdf]) is not installed")
    signals, events = _unlabelled_trial(workspace, reverse=False)
    writer = XdfWriter()
    t0 = 50.0
    times = t0 + signals["time"].to_numpy()
    for device in ("Myo", "Kinect", "Epoc"):
        cols = [c for c in signals.columns[1:] if c.startswith(device + ".")]
        sid = writer.add_stream(device, "Signals", "double64", 20.0,
                                labels=[c.split(".", 1)[1] for c in cols])
        writer.samples(sid, times, signals[cols].to_numpy())
    path = writer.save(workspace / "trial.xdf")
    out = workspace / "xdf.tsv"
    result = runner.invoke(app, ["predict", str(trained["prefix-lr"]), str(path), "--events",
                                 str(workspace / "onsets.tsv"), "--out", str(out)])
    assert result.exit_code == 0, result.output
    got = pd.read_csv(out, sep="\t")
    assert len(got) == len(events) and set(got["predicted"]) <= {0, 1}
    assert got["p_give"].between(0, 1).all()


def test_a_missing_channel_or_another_rate_is_one_clear_line(workspace, trained):
    signals, _ = _unlabelled_trial(workspace)
    signals.drop(columns=["Myo.emg3"]).to_csv(workspace / "short.csv", index=False)
    result = runner.invoke(app, ["predict", str(trained["ishii"]), str(workspace / "short.csv"),
                                 "--events", str(workspace / "onsets.tsv")])
    assert result.exit_code == 1
    assert "lack channel(s) 'Myo.emg3'" in result.output and "Traceback" not in result.output
    slow = signals.iloc[::2].copy()
    slow.to_csv(workspace / "slow.csv", index=False)
    result = runner.invoke(app, ["predict", str(trained["ishii"]), str(workspace / "slow.csv"),
                                 "--events", str(workspace / "onsets.tsv"),
                                 "--sample-rate-hz", "10"])
    assert result.exit_code == 1
    assert "sampled at 10 Hz" in result.output and "fitted on 20 Hz" in result.output


def test_model_command_errors_are_one_line(workspace, trained):
    bad = workspace / "bad.cttm.npz"
    data = bytearray(trained["prefix-lr"].read_bytes())
    data[len(data) // 2] ^= 0xFF
    bad.write_bytes(bytes(data))
    for args in (["inspect", str(bad)], ["predict", str(bad), str(workspace / "ds")],
                 ["predict", str(trained["dtw"]), str(workspace / "ds"), "--out",
                  str(workspace)],
                 ["predict", str(trained["dtw"]), str(workspace / "ds"), "--tau", "nan"],
                 ["train", str(workspace / "ds"), "--method", "svm", "--out",
                  str(workspace / "x.npz")],
                 ["train", str(workspace / "ds"), "--out", str(workspace)],
                 ["raster", str(trained["prefix-lr"]), str(workspace / "ds"), "--out",
                  str(workspace / "r.png")],
                 ["raster", str(trained["cttm"]), str(workspace / "ds"), "--out",
                  str(workspace / "r.png"), "--tau", "1.5"]):
        result = runner.invoke(app, args)
        assert result.exit_code == 1, (args, result.output)
        assert result.output.count("\n") <= 2 and "Traceback" not in result.output, args
        assert "error:" in result.output


@pytest.mark.parametrize("method", ["cttm", "snn-png", "cttm-plus"])
def test_raster_plots_a_network_of_a_saved_model(workspace, trained, method):
    out = workspace / f"raster-{method}.png"
    result = runner.invoke(app, ["raster", str(trained[method]), str(workspace / "ds"),
                                 "--out", str(out), "--tau", "0.5", "--feature", "1"])
    assert result.exit_code == 0, result.output
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_inspect_a_model_saved_without_a_card_lists_its_other_sections(workspace):
    from cttm.models import PrefixLogisticClassifier, save_model

    ev = resolve_dataset(str(workspace / "ds")).events
    model = PrefixLogisticClassifier(taus=(1.0,), random_state=0).fit(list(ev.X), ev.y)
    path = save_model(model, workspace / "plain.cttm.npz", extra={"streaming": {"mode": "x"}})
    result = runner.invoke(app, ["inspect", str(path)])
    assert result.exit_code == 0, result.output
    assert "No model card was stored" in result.output
    assert "further sections stored with the model: streaming" in result.output
    info = json.loads(runner.invoke(app, ["inspect", str(path), "--json"]).output)
    assert info["card"] is None and info["extra_sections"] == ["streaming"]


def test_train_svm_search_option_reaches_the_model_and_its_card(workspace, tmp_path):
    # --svm-search as in `cttm evaluate`: Ishii trained with the paper's exhaustive search
    # (its default is the path) records it in the model, the card and the card's table.
    out = tmp_path / "ishii.cttm.npz"
    result = runner.invoke(app, ["train", str(workspace / "ds"), "--method", "ishii",
                                 "--out", str(out), "--taus", TAUS, "--n-jobs", "1",
                                 "--svm-search", "exhaustive"])
    assert result.exit_code == 0, result.output
    model = load_model(out)
    assert model.search == "exhaustive"
    from cttm.deploy import card_path_for, model_card

    rows = model_card(out)["card"]["inner_search"]
    assert len(rows) == 2 and {r["search"] for r in rows} == {"exhaustive"}
    assert "| exhaustive |" in card_path_for(out).read_text(encoding="utf-8")
    bad = runner.invoke(app, ["train", str(workspace / "ds"), "--method", "ishii", "--out",
                              str(tmp_path / "x.cttm.npz"), "--svm-search", "grid"])
    assert bad.exit_code == 1 and "The SVM search must be one of" in bad.output
    assert not (tmp_path / "x.cttm.npz").exists()


def test_train_svm_neighbourhood_option_reaches_the_model_and_its_card(workspace, tmp_path):
    # --svm-neighbourhood as in `cttm evaluate`: Ishii's path climbs with 8 neighbours
    # instead of its default 4, recorded in the model, the card's rows and its table.
    out = tmp_path / "ishii8.cttm.npz"
    result = runner.invoke(app, ["train", str(workspace / "ds"), "--method", "ishii",
                                 "--out", str(out), "--taus", TAUS, "--n-jobs", "1",
                                 "--svm-neighbourhood", "8"])
    assert result.exit_code == 0, result.output
    model = load_model(out)
    assert model.search == "path" and model.neighbourhood == 8
    from cttm.deploy import card_path_for, model_card

    rows = model_card(out)["card"]["inner_search"]
    assert len(rows) == 2 and {(r["search"], r["neighbourhood"]) for r in rows} == {("path", 8)}
    assert "| path (8 neighbours) |" in card_path_for(out).read_text(encoding="utf-8")
    bad = runner.invoke(app, ["train", str(workspace / "ds"), "--method", "ishii", "--out",
                              str(tmp_path / "x.cttm.npz"), "--svm-neighbourhood", "6"])
    assert bad.exit_code == 1 and "--svm-neighbourhood must be one of 8, 4" in bad.output
    assert not (tmp_path / "x.cttm.npz").exists()


def test_groups_draws_an_snn_png_network_and_its_card_counts_the_groups(workspace, trained):
    out = workspace / "groups.png"
    result = runner.invoke(app, ["groups", str(trained["snn-png"]), str(workspace / "ds"),
                                 "--out", str(out), "--feature", "1", "--n-groups", "2"])
    assert result.exit_code == 0, result.output
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert "network 1 (" in result.output and "groups; give event" in result.output
    info = json.loads(runner.invoke(app, ["inspect", str(trained["snn-png"]), "--json"]).output)
    model = load_model(trained["snn-png"])
    assert [g["groups"] for g in info["polychronous_groups"]] == model.n_groups_
    card = runner.invoke(app, ["inspect", str(trained["snn-png"])]).output
    assert "## Polychronous groups (SNN-PNG's features)" in card
    for args, words in (
            (["groups", str(trained["cttm"]), str(workspace / "ds"), "--out",
              str(workspace / "g2.png")], "has no polychronous groups"),
            (["groups", str(trained["snn-png"]), str(workspace / "ds"), "--out",
              str(workspace / "g3.png"), "--keep-event", "-1"], "--keep-event must be in")):
        result = runner.invoke(app, args)
        assert result.exit_code == 1 and words in result.output, result.output
