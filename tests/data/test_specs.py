"""The one dataset grammar (cttm.data.specs) and the commands that read it."""

from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from cttm.data.specs import DatasetSpec, load_events, load_recordings, parse_spec
from cttm.data.synthetic import SimulatorConfig, simulate
from cttm.exceptions import ConfigError


@pytest.mark.parametrize(("text", "expected"), [
    ("synthetic", DatasetSpec("synthetic", "synthetic")),
    ("synthetic:3", DatasetSpec("synthetic", "synthetic:3", n_subjects=3)),
    ("synthetic:4x2", DatasetSpec("synthetic", "synthetic:4x2", n_subjects=4, n_trials=2)),
    ("synthetic:4X2", DatasetSpec("synthetic", "synthetic:4X2", n_subjects=4, n_trials=2)),
    ("watch", DatasetSpec("named", "watch", name="watch")),
    ("hri:some/where", DatasetSpec("named", "hri:some/where", name="hri",
                                   path=Path("some/where"))),
])
def test_the_grammar(text, expected):
    assert parse_spec(text) == expected


@pytest.mark.parametrize(("text", "needle"), [
    ("synthetic:0x2", "synthetic:SUBJECTSxTRIALS"),
    ("synthetic:ax2", "synthetic:SUBJECTSxTRIALS"),
    ("synthetic:3x", "synthetic:SUBJECTSxTRIALS"),
    ("no/such/folder", "Unknown dataset 'no/such/folder'"),
    ("missing.xdf", "missing.xdf: no such XDF file"),
])
def test_bad_specs_say_what_to_write(text, needle):
    with pytest.raises(ConfigError, match=needle):
        parse_spec(text)


def test_folders_files_and_xdf(tmp_path):
    assert parse_spec(tmp_path) == DatasetSpec("folder", str(tmp_path), path=tmp_path)
    table = tmp_path / "a.csv"
    table.write_text("time,x\n")
    with pytest.raises(ConfigError, match="is a file"):
        parse_spec(table)
    xdf = tmp_path / "r.xdf"
    xdf.write_bytes(b"XDF:")
    assert parse_spec(xdf).kind == "xdf"
    with pytest.raises(ConfigError, match="import it into a dataset folder first"):
        load_events(xdf)
    with pytest.raises(ConfigError, match="needs continuous recordings"):
        load_recordings(xdf)


def test_simulated_sizes_are_the_simulator_s():
    info = load_events("synthetic:2x1", seed=5)
    ds = simulate(SimulatorConfig(n_subjects=2, n_trials=1), seed=5)
    assert len(info.events) == len(ds.events)
    for a, b in zip(info.events.X, ds.events.X, strict=True):
        np.testing.assert_array_equal(a, b)
    name, recs, anns = load_recordings("synthetic:2x1", seed=5)
    assert sorted({r.subject for r in recs}) == ["P01", "P02"] and len(recs) == len(anns) == 2
    assert "2 subjects" in name
    # `synthetic:S` keeps the default trials per subject.
    _, recs3, _ = load_recordings("synthetic:1", seed=5)
    assert len(recs3) == SimulatorConfig().n_trials


def test_the_public_sets_hold_no_continuous_recordings():
    with pytest.raises(ConfigError, match="hold cut events only"):
        load_recordings("watch")


def test_plot_trial_reads_the_same_grammar(tmp_path):
    from cttm.cli import app

    result = CliRunner().invoke(app, ["plot-trial", "watch", "--out", str(tmp_path / "t.png")])
    assert result.exit_code == 1
    assert "continuous trial" in " ".join(result.output.split())
    ok = CliRunner().invoke(app, ["plot-trial", "synthetic:2x1", "--out",
                                  str(tmp_path / "t.png"), "--stop-s", "5"])
    assert ok.exit_code == 0, ok.output
    assert (tmp_path / "t.png").stat().st_size > 1000
