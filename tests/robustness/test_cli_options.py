"""Bad options and output paths on the command line: one line, exit 1, before any work.

Each row is a command line over a tiny dataset (and a tiny saved model); the error line
must name the option (or path) at fault, nothing but that line is printed, and no input
file changes. Output paths are checked before the command computes anything.
"""

from __future__ import annotations

from pathlib import Path

import pytest
from _kit import assert_cli_error, hashes, run_cli, write_tiny_dataset

from cttm.config import CTTMConfig, FeatureConfig, TrainingConfig
from cttm.data.tables import load_dataset


@pytest.fixture(scope="module")
def workspace(tmp_path_factory) -> dict[str, Path]:
    """A tiny dataset, a tiny CTTM model trained on it, a plain file and a full folder."""
    from cttm.models.cttm import CTTMClassifier
    from cttm.models.persist import save_model

    root = tmp_path_factory.mktemp("cli")
    ds = write_tiny_dataset(root / "ds")
    events = load_dataset(ds).events
    config = CTTMConfig(features=FeatureConfig(n_selected=2),
                        training=TrainingConfig(n_presentations=40))
    model = CTTMClassifier(config, taus=(0.5, 1.0), channel_names=events.channel_names,
                           random_state=0).fit(list(events.X), events.y, groups=events.groups)
    save_model(model, root / "tiny.cttm.npz")
    (root / "a-file.txt").write_text("not a folder\n")
    (root / "full").mkdir()
    (root / "full" / "results.json").write_text("{}\n")
    (root / "m.toml").write_text('[[sessions]]\nxdf = "a.xdf"\nsubject = "P1"\n')
    (root / "one-class").mkdir()
    one = write_tiny_dataset(root / "one-class" / "ds")
    for events_tsv in one.rglob("events.tsv"):
        events_tsv.write_text(events_tsv.read_text().replace("\tkeep", "\tgive"))
    return {"root": root, "ds": ds, "model": root / "tiny.cttm.npz",
            "file": root / "a-file.txt", "full": root / "full", "one": one}


# (id, argv with {placeholders}, needles, defect)
ROWS = [
    ("simulate-out-is-file", "simulate --out {file} --subjects 2 --trials 1",
     ["--out", "a-file.txt", "is a file"], "--out that is a file: traceback"),
    ("simulate-out-exists", "simulate --out {full} --subjects 2 --trials 1",
     ["--out", "full", "already exists", "--force"], "existing output folder overwritten"),
    ("simulate-out-under-file", "simulate --out {file}/ds --subjects 2 --trials 1",
     ["--out", "a-file.txt is a file"], "--out that is a file: traceback"),
    ("evaluate-out-is-file", "evaluate {ds} --methods prefix-lr --out {file} --taus 1",
     ["--out", "is a file"], "--out that is a file: traceback"),
    ("evaluate-out-exists", "evaluate {ds} --methods prefix-lr --out {full} --taus 1",
     ["--out", "already exists", "--force"], "existing output folder overwritten"),
    ("evaluate-methods-comma", "evaluate {ds} --methods , --out {new}",
     ["--methods", "names no method", "','"], "--methods ',' says 'No evaluations'"),
    ("evaluate-methods-unknown", "evaluate {ds} --methods svm --out {new}",
     ["Unknown method", "'svm'"], ""),
    ("evaluate-n-jobs-zero", "evaluate {ds} --methods prefix-lr --n-jobs 0 --out {new}",
     ["--n-jobs", "Got 0"], "--n-jobs 0: traceback"),
    ("evaluate-taus-nan", "evaluate {ds} --taus nan --out {new}", ["taus", "[nan]"],
     "rich markup ate [nan]"),
    ("evaluate-taus-text", "evaluate {ds} --taus 0.5,abc --out {new}", ["--taus", "'0.5,abc'"],
     ""),
    ("evaluate-taus-above-one", "evaluate {ds} --taus 1.5 --out {new}", ["taus", "[1.5]"], ""),
    ("evaluate-taus-decreasing", "evaluate {ds} --taus 0.5,0.2 --out {new}",
     ["strictly increasing", "[0.5, 0.2]"], ""),
    ("evaluate-n-boot", "evaluate {ds} --methods prefix-lr --n-boot 10 --out {new}",
     ["--n-boot", "Got 10"], ""),
    ("evaluate-repeats", "evaluate {ds} --methods prefix-lr --repeats 0 --out {new}",
     ["--repeats", "Got 0"], ""),
    ("evaluate-nan-policy", "evaluate {ds} --nan-policy fill --out {new}",
     ["--nan-policy", "'fill'"], ""),
    ("evaluate-unknown-dataset", "evaluate nowhere-{new} --methods prefix-lr --out {new}",
     ["Unknown dataset", "nowhere-"], ""),
    ("evaluate-one-class", "evaluate {one} --methods prefix-lr --n-jobs 1 --taus 1 "
     "--n-boot 0 --no-figures --out {new}", ["only class 1", "both classes"],
     "one-class training data for prefix-lr: traceback"),
    ("demo-out-exists", "demo --out {full}", ["--out", "already exists"],
     "existing output folder overwritten"),
    ("train-out-is-folder", "train {ds} --out {full} --taus 1", ["--out", "is a folder"], ""),
    ("train-taus-zero", "train {ds} --out {new}.npz --taus 0", ["--taus", "'0'"], ""),
    ("predict-out-is-folder", "predict {model} {ds} --out {full}",
     ["--out", "is a folder"], "predict --out DIR: traceback"),
    ("predict-tau-nan", "predict {model} {ds} --taus nan", ["--taus", "nan"], ""),
    ("predict-tau-zero", "predict {model} {ds} --taus 0", ["--taus", "'0'"], ""),
    ("predict-tau-above-one", "predict {model} {ds} --taus 7", ["--taus", "'7'"], ""),
    ("predict-model-missing", "predict {root}/none.cttm.npz {ds}", ["none.cttm.npz"], ""),
    ("raster-tau-nan", "raster {model} {ds} --out {new}.png --tau nan", ["--tau", "nan"],
     "raster --tau nan: traceback"),
    ("raster-tau-above-one", "raster {model} {ds} --out {new}.png --tau 1.5",
     ["--tau", "1.5"], "raster --tau 1.5 silently accepted"),
    ("raster-event", "raster {model} {ds} --out {new}.png --event 99",
     ["--event", "[0, 24)", "Got 99"], "rich markup ate [0, 24)"),
    ("raster-feature", "raster {model} {ds} --out {new}.png --feature 5",
     ["--feature", "[0, 2)", "Got 5"], ""),
    ("raster-out-is-folder", "raster {model} {ds} --out {full}", ["--out", "is a folder"], ""),
    ("features-out-is-folder", "features {ds} --out {full}", ["--out", "is a folder"],
     "features --out DIR: traceback"),
    ("plot-trial-out-is-folder", "plot-trial {ds} --out {full}", ["--out", "is a folder"], ""),
    ("plot-trial-no-match", "plot-trial {ds} --out {new}.png --subject nobody",
     ["--subject nobody"], ""),
    ("info-nan-policy", "info {ds} --nan-policy fill", ["--nan-policy", "'fill'"],
     "hints name Python parameters on the CLI"),
    ("info-bracket-path", "info {root}/[x]", ["[x]", "no dataset.toml"],
     "bracketed path reported as another path"),
    ("info-not-a-folder", "info {file}", ["a-file.txt", "no dataset.toml"], ""),
    ("import-out-exists", "import {root}/m.toml --out {full}", ["--out", "already exists"],
     "existing output folder overwritten"),
    ("import-on-truncated", "import {root}/m.toml --out {new} --on-truncated maybe",
     ["--on-truncated", "'maybe'"], ""),
    ("import-manifest-missing", "import {root}/none.toml --out {new}",
     ["none.toml", "manifest not found"], ""),
    ("agreement-no-second", "agreement {root}/a.tsv", ["--tier2"], ""),
]


def _argv(template: str, ws: dict[str, Path], new: Path) -> list[str]:
    names = {k: str(v) for k, v in ws.items()}
    return template.format(new=new, **names).split()


@pytest.mark.parametrize("row", ROWS, ids=[r[0] for r in ROWS])
def test_bad_option_is_one_line_naming_it(row, workspace, tmp_path):
    _, template, needles, _ = row
    new = tmp_path / "new"
    before = hashes(workspace["root"])
    result = run_cli(_argv(template, workspace, new))
    assert_cli_error(result, needles)
    assert hashes(workspace["root"]) == before, "an input file changed"
    assert not new.exists() or not any(new.iterdir()), "an output was written"


def test_force_writes_into_an_existing_folder(workspace, tmp_path):
    target = tmp_path / "sim"
    target.mkdir()
    (target / "old.txt").write_text("kept\n")
    result = run_cli(["simulate", "--out", target, "--subjects", "2", "--trials", "1",
                      "--force"])
    assert result.exit_code == 0, result.output
    assert (target / "dataset.toml").is_file() and (target / "old.txt").read_text() == "kept\n"


def test_an_existing_output_file_is_replaced_with_a_note(workspace, tmp_path):
    target = tmp_path / "ranking.tsv"
    target.write_text("old\n")
    result = run_cli(["features", workspace["ds"], "--out", target])
    assert result.exit_code == 0, result.output
    assert "exists and will be replaced" in result.output and "old" not in target.read_text()
    quiet = run_cli(["features", workspace["ds"], "--out", target, "--force"])
    assert quiet.exit_code == 0 and "will be replaced" not in quiet.output


def test_an_empty_existing_folder_needs_no_force(tmp_path):
    result = run_cli(["simulate", "--out", tmp_path, "--subjects", "2", "--trials", "1"])
    assert result.exit_code == 0, result.output


def test_unexpected_errors_are_one_line_saying_bug_and_debug_shows_traceback(monkeypatch,
                                                                           tmp_path):
    """The last guard: an exception that is not a CTTMError is a bug, reported in one line."""
    import cttm.data.tables as tables

    def broken(*args, **kwargs):
        raise KeyError("boom")

    monkeypatch.setattr(tables, "load_dataset", broken)
    result = run_cli(["info", tmp_path])
    assert result.exit_code == 1 and "Traceback" not in result.output
    lines = [ln for ln in result.output.splitlines() if ln.strip()]
    assert len(lines) == 1 and lines[0].startswith("error: internal error"), result.output
    assert "bug" in lines[0] and "KeyError" in lines[0] and "--debug" in lines[0]
    assert "report it" in lines[0]
    debug = run_cli(["--debug", "info", tmp_path])
    assert isinstance(debug.exception, KeyError)  # re-raised: Python prints the traceback


def test_library_messages_are_printed_literally_not_as_markup(tmp_path):
    folder = tmp_path / "[bold]x[/bold]"
    result = run_cli(["info", folder])
    assert_cli_error(result, ["[bold]x[/bold]"])
