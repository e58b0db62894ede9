"""`plot_trial` and `cttm plot-trial` on any dataset: channels from the data, a checked window."""

import numpy as np
import pytest
from typer.testing import CliRunner

import cttm.plots
from cttm.cli import app
from cttm.data.segment import Annotations, Recording
from cttm.data.synthetic import SimulatorConfig, simulate, simulate_trial
from cttm.data.tables import save_dataset
from cttm.exceptions import ConfigError, DataError
from cttm.plots import DEFAULT_TRIAL_CHANNELS, plot_trial, trial_channels

pytest.importorskip("matplotlib")
runner = CliRunner()
PNG = b"\x89PNG\r\n\x1a\n"


def _recording(names=("x", "y", "z"), n=200, subject="s1", trial=1):
    rng = np.random.default_rng(0)
    return Recording(signals=rng.normal(size=(n, len(names))), channel_names=names,
                     sample_rate_hz=20.0, subject=subject, trial=trial)


def _annotations():
    return Annotations(onset_s=np.array([1.0, 3.0]), duration_s=np.array([1.0, 1.5]),
                       label=np.array(["keep", "give"]))


@pytest.fixture()
def small_dataset(tmp_path):
    recs = [_recording(subject="s1"), _recording(subject="s2", trial=2)]
    return save_dataset(tmp_path / "ds", recs, [_annotations(), _annotations()],
                        signal_format="csv")


def test_default_channels_come_from_the_data():
    assert trial_channels(_recording()) == ("x", "y", "z")
    nine = tuple(f"c{i}" for i in range(9))
    assert trial_channels(_recording(nine)) == nine[:8]
    mixed = ("Kinect.lean_x", "other", "Epoc.gyro_y")
    assert trial_channels(_recording(mixed)) == ("Epoc.gyro_y", "Kinect.lean_x")
    rec, _ = simulate_trial("P01", 1)
    assert trial_channels(rec) == DEFAULT_TRIAL_CHANNELS


def test_plot_trial_draws_one_axis_per_channel_and_checks_its_arguments():
    fig = plot_trial(_recording(), _annotations(), window_s=(0.0, 5.0))
    assert len(fig.axes) == 3
    fig = plot_trial(_recording(), _annotations(), channels=["z"], window_s=None)
    assert [ax.get_ylabel() for ax in fig.axes] == ["z"]
    with pytest.raises(DataError, match=r"no channel\(s\) \['w'\]; its channels are x, y, z"):
        plot_trial(_recording(), _annotations(), channels=["x", "w"])
    with pytest.raises(ConfigError, match="must start before it stops"):
        plot_trial(_recording(), _annotations(), window_s=(6.0, 2.0))
    with pytest.raises(DataError, match="no samples in 100.0–200.0 s"):
        plot_trial(_recording(), _annotations(), window_s=(100.0, 200.0))


def test_cli_plots_a_dataset_without_the_paper_channels(small_dataset, tmp_path):
    out = tmp_path / "t.png"
    result = runner.invoke(app, ["plot-trial", str(small_dataset), "--out", str(out),
                                 "--subject", "s2", "--stop-s", "5"])
    assert result.exit_code == 0, result.output
    assert out.read_bytes()[:8] == PNG
    result = runner.invoke(app, ["plot-trial", str(small_dataset), "--out", str(out),
                                 "--channels", "z, x"])
    assert result.exit_code == 0, result.output
    result = runner.invoke(app, ["plot-trial", str(small_dataset), "--out", str(out),
                                 "--channels", "nope"])
    assert result.exit_code == 1 and "no channel(s) ['nope']" in result.output
    result = runner.invoke(app, ["plot-trial", str(small_dataset), "--out", str(out),
                                 "--subject", "s9"])
    assert result.exit_code == 1 and "subject/trial pairs: s1/1, s2/2" in result.output


def test_cli_refuses_a_start_after_the_stop(tmp_path):
    result = runner.invoke(app, ["plot-trial", "synthetic", "--out", str(tmp_path / "t.png"),
                                 "--start-s", "20", "--stop-s", "10"])
    assert result.exit_code == 1
    assert "--start-s (20.0) must be before --stop-s (10.0)" in result.output
    assert "Traceback" not in result.output


def test_cli_subject_and_trial_pick_that_trial_of_the_built_in_dataset(tmp_path, monkeypatch):
    seen = {}

    def capture(rec, ann, **kwargs):
        seen.update(rec=rec, ann=ann, **kwargs)

    monkeypatch.setattr(cttm.plots, "plot_trial", capture)
    result = runner.invoke(app, ["plot-trial", "synthetic", "--out", str(tmp_path / "t.png"),
                                 "--subject", "P03", "--trial", "2", "--seed", "5"])
    assert result.exit_code == 0, result.output
    full = simulate(SimulatorConfig(n_subjects=3, n_trials=2), seed=5)
    assert (seen["rec"].subject, seen["rec"].trial) == ("P03", 2)
    np.testing.assert_array_equal(seen["rec"].signals, full.recordings[-1].signals)
    np.testing.assert_array_equal(seen["ann"].onset_s, full.annotations[-1].onset_s)
    for bad, words in ((["--subject", "P13"], "no subject 'P13'"),
                       (["--trial", "6"], "no trial 6"), (["--trial", "two"], "trial number")):
        result = runner.invoke(app, ["plot-trial", "synthetic", "--out",
                                     str(tmp_path / "t.png"), *bad])
        assert result.exit_code == 1 and words in result.output, result.output
