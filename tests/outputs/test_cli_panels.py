"""The command line's shape: help panels, one spelling per option, old spellings as hidden
aliases with a note."""

import typer
from typer.testing import CliRunner

from cttm.cli import app
from cttm.cli._common import PANELS

PANEL_OF = {
    "Data": ["simulate", "info", "plot-trial", "import", "agreement", "features"],
    "Evaluate": ["evaluate", "demo", "ablation", "evaluate-online", "tables", "compare"],
    "Deploy": ["train", "inspect", "predict", "raster", "groups"],
    "Live": ["train-live", "replay", "live"],
    "Study": ["study"],
}


def _commands():
    return typer.main.get_command(app).commands


def test_every_command_sits_in_its_panel():
    commands = _commands()
    assert set(commands) == {c for names in PANEL_OF.values() for c in names}
    for panel, names in PANEL_OF.items():
        assert panel in PANELS
        for name in names:
            assert commands[name].rich_help_panel == panel, name
    text = CliRunner().invoke(app, ["--help"], env={"COLUMNS": "120"}).output
    # The panels appear in their stated order.
    positions = [text.index(f"─ {panel} ") for panel in PANELS]
    assert positions == sorted(positions)


def test_lists_of_tau_are_taus_and_one_tau_is_tau():
    commands = _commands()

    def visible(name):
        return {o for p in commands[name].params if not getattr(p, "hidden", False)
                for o in p.opts}

    for name in ("evaluate", "ablation", "train", "train-live", "predict"):
        assert "--taus" in visible(name) and "--tau" not in visible(name), name
    for name in ("raster", "groups"):
        assert "--tau" in visible(name), name
    for name in commands:
        if name != "study":
            assert "--out-dir" not in visible(name), name


def test_an_old_spelling_works_with_a_note_and_both_at_once_is_an_error(tmp_path):
    runner = CliRunner()
    old = runner.invoke(app, ["ablation", "--out-dir", str(tmp_path / "none"),
                              "--doc", str(tmp_path / "a.md")])
    assert old.exit_code == 0, old.output
    assert "--out-dir is now --out" in old.output
    new = runner.invoke(app, ["ablation", "--out", str(tmp_path / "none"),
                              "--doc", str(tmp_path / "b.md")])
    assert new.exit_code == 0 and "is now" not in new.output
    assert (tmp_path / "a.md").read_text() == (tmp_path / "b.md").read_text()
    both = runner.invoke(app, ["ablation", "--out", str(tmp_path / "x"), "--out-dir",
                               str(tmp_path / "y")])
    assert both.exit_code == 1
    assert "--out-dir is the old spelling of --out; give only --out" in " ".join(
        both.output.split())
