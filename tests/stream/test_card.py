"""`cttm train-live` writes a model card; `cttm inspect` shows a streaming model's mode,
threshold, policy and τ schedule."""

import itertools
import json

from typer.testing import CliRunner

from cttm.cli import app
from cttm.deploy import card_path_for, streaming_lines
from cttm.stream.modelfile import save_streaming_model

runner = CliRunner()


def test_train_live_writes_a_card_and_inspect_shows_the_streaming_settings(tmp_path):
    out = tmp_path / "lr.cttm.npz"
    result = runner.invoke(app, ["train-live", "synthetic", "--method", "prefix-lr",
                                 "--subjects", "2", "--taus", "0.5,1.0", "--threshold",
                                 "0.7", "--out", str(out)])
    assert result.exit_code == 0, result.output
    card_md = card_path_for(out)
    assert card_md.is_file() and str(card_md) in result.output.replace("\n", "")
    text = card_md.read_text()
    for needle in ("# Model card: prefix-lr", "## Training data", "subjects (2): P01, P02",
                   "## Streaming (cttm live)", "- mode: event (prefix-lr)",
                   "give when P(give) ≥ 0.700", "no decision before 2 samples",
                   "| n (samples since onset) | τ |"):
        assert needle in text, needle
    inspected = runner.invoke(app, ["inspect", str(out)])
    assert inspected.exit_code == 0 and inspected.output == text
    data = json.loads(runner.invoke(app, ["inspect", str(out), "--json"]).output)
    assert data["streaming"]["mode"] == "event"
    assert data["streaming"]["policy"]["threshold"] == 0.7
    assert data["card"]["method"] == "prefix-lr" and data["card"]["taus"] == [0.5, 1.0]
    schedule = data["streaming"]["tau_for_n"]
    table = text.split("| n (samples since onset) | τ |\n|---|---|\n", 1)[1].split("\n\n")[0]
    runs = 1 + sum(a != b for a, b in itertools.pairwise(schedule))
    assert len(table.splitlines()) == runs  # one row per run of equal τ
    assert table.splitlines()[-1].endswith(f"–{len(schedule)} | 1 |")
    assert data["card"]["training_data"]["counts"]["give"] > 0


def test_inspect_shows_a_window_models_settings_without_a_card(lr_window_model, tmp_path):
    model, spec = lr_window_model
    path = save_streaming_model(model, spec, tmp_path / "w.cttm.npz")
    result = runner.invoke(app, ["inspect", str(path)])
    assert result.exit_code == 0, result.output
    assert "No model card was stored" in result.output
    assert "- mode: window (prefix-lr)" in result.output
    assert (f"- window: the last {spec.window_samples} samples after every "
            f"{spec.hop_samples} sample(s)") in result.output
    assert "τ schedule" not in result.output


def test_the_schedule_is_shown_as_runs_of_equal_tau():
    lines = streaming_lines({"spec": {"mode": "event", "policy": {}, "max_samples": 5,
                                      "tau_for_n": [0.5, 0.5, 1.0, 1.0, 1.0]}})
    assert lines[-2:] == ["| 1–2 | 0.5 |", "| 3–5 | 1 |"]
