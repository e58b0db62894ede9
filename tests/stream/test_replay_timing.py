"""Replay timing: faster than real time, samples are stamped when pushed (never in the
future) and the rate is announced as it arrives; gaps of an XDF file are announced."""

import time

import numpy as np
import pytest
from typer.testing import CliRunner
from xdf_writer import XdfWriter

from cttm.cli import app
from cttm.exceptions import ConfigError
from cttm.stream import lsl
from cttm.stream.replay import Replayer, ReplayStream, gaps, streams_from_xdf

runner = CliRunner()


def test_a_fast_replay_stamps_samples_at_replay_time_and_announces_its_rate(
        pylsl_loopback, unique_name):
    """Before: at --speed 4 samples kept the recording's timing, stamped up to
    (1 − 1/4) of the recording's length in the future."""
    name = unique_name("Fast")
    times = 10.0 + np.arange(60) * 0.05  # 3 s at 20 Hz
    stream = ReplayStream(name, "T", ("x",), 20.0, "double64", times,
                          np.arange(60, dtype=np.float64)[:, None])
    player = Replayer([stream], speed=4.0)
    player.open()
    inlet = lsl.SensorInlet(name, timeout_s=5.0)
    try:
        assert inlet.nominal_srate_hz == 80.0
        player.run(duration_s=5.0, lead_in_s=0.3)
        got, ahead = [], []
        deadline = time.monotonic() + 3.0
        while sum(t.size for t in got) < times.size and time.monotonic() < deadline:
            t, _ = inlet.pull()
            if t.size:
                got.append(t)
                ahead.append(float(t.max()) - lsl.local_clock())
            time.sleep(0.02)
    finally:
        inlet.close()
        player.close()
    stamps = np.concatenate(got)
    assert stamps.size == times.size
    np.testing.assert_allclose(np.diff(stamps), 0.05 / 4, atol=1e-9)
    assert max(ahead) < 0.05  # nothing stamped in the future (transport aside)


def test_recording_stamps_keep_the_recordings_timing_and_rate(pylsl_loopback, unique_name):
    name = unique_name("Rec")
    times = np.arange(10) * 0.05
    player = Replayer([ReplayStream(name, "T", ("x",), 20.0, "double64", times,
                                    np.zeros((10, 1)))], speed=4.0, stamps="recording")
    player.open()
    inlet = lsl.SensorInlet(name, timeout_s=5.0)
    try:
        assert inlet.nominal_srate_hz == 20.0
        player.run(duration_s=3.0, lead_in_s=0.3)
        got = []
        deadline = time.monotonic() + 3.0
        while sum(t.size for t in got) < times.size and time.monotonic() < deadline:
            got.append(inlet.pull()[0])
            time.sleep(0.02)
    finally:
        inlet.close()
        player.close()
    np.testing.assert_allclose(np.diff(np.concatenate(got)), 0.05, atol=1e-9)
    with pytest.raises(ConfigError, match="'stamps'"):
        Replayer(player.streams, stamps="wall")


def test_a_gap_in_an_xdf_stream_is_announced_before_replaying(pylsl_loopback, tmp_path):
    w = XdfWriter()
    acc = w.add_stream("Acc", "IMU", "float32", 20.0, labels=["x"])
    t = np.concatenate([100.0 + np.arange(20) * 0.05, 103.0 + np.arange(20) * 0.05])
    w.samples(acc, list(t), np.zeros((40, 1), dtype=np.float32))
    mk = w.add_stream("Events", "Markers", "string", 0.0, labels=["event"])
    w.samples(mk, [100.5, 104.0], ["give_start", "give_end"])  # markers never have gaps
    path = w.save(tmp_path / "gap.xdf")
    streams = {s.name: s for s in streams_from_xdf(path)}
    (start, length), = gaps(streams["Acc"])
    assert start == pytest.approx(100.95) and length == pytest.approx(2.05)
    assert gaps(streams["Events"]) == []
    result = runner.invoke(app, ["replay", str(path), "--speed", "50", "--duration", "0.5",
                                 "--lead-in", "0"])
    assert result.exit_code == 0, result.output
    assert "gap: 'Acc' has no samples for 2.050 s after 0.950 s" in result.output
    assert "1000 Hz" in result.output  # 20 Hz at 50×, as announced
