"""XDF reading: stream selection by name/type, channel names, causal 20 Hz sample-and-hold,
markers → annotations, gaps and clock resets reported, and the two LabRecorder example files."""

from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("pyxdf", reason="pyxdf (extra [xdf]) is not installed")

from xdf_writer import XdfWriter

from cttm.data.segment import segment
from cttm.data.xdf import (
    list_streams,
    markers_to_annotations,
    read_xdf,
    sample_and_hold,
)
from cttm.exceptions import DataError, DatasetFormatError

DATA = Path(__file__).resolve().parent


def multirate_file(path, *, emg_tail=None, markers=True):
    """EMG at 200 Hz (2 ch), IMU at 50 Hz (3 ch, float64), Kinect at 30 Hz (int16, no labels),
    and a marker stream; written in interleaved chunks as LabRecorder does."""
    w = XdfWriter()
    emg = w.add_stream("Myo", "EMG", "float32", 200.0, labels=["emg1", "emg2"])
    imu = w.add_stream("Imu", "IMU", "double64", 50.0, labels=["ax", "ay", "az"])
    kin = w.add_stream("Kinect", "Mocap", "int16", 30.0, channel_count=1)
    mrk = w.add_stream("Turns", "Markers", "string", 0.0) if markers else None
    t0 = 100.0
    t_emg = t0 + 0.013 + np.arange(2000) / 200.0
    v_emg = np.column_stack([np.sin(t_emg), np.cos(t_emg)]).astype(np.float32)
    if emg_tail is not None:
        v_emg[1000:] = emg_tail
    t_imu = t0 + 0.05 + np.arange(500) / 50.0
    v_imu = np.column_stack([t_imu, 2 * t_imu, -t_imu])
    t_kin = t0 + 0.02 + np.arange(300) / 30.0
    v_kin = (np.arange(300) % 100).reshape(-1, 1)
    for lo in range(0, 2000, 500):
        w.samples(emg, t_emg[lo:lo + 500], v_emg[lo:lo + 500])
        w.samples(imu, t_imu[lo // 4:lo // 4 + 125], v_imu[lo // 4:lo // 4 + 125])
        w.samples(kin, t_kin[lo * 3 // 20:(lo + 500) * 3 // 20],
                  v_kin[lo * 3 // 20:(lo + 500) * 3 // 20])
    if mrk is not None:
        w.samples(mrk, [t0 + 1.05, t0 + 2.05, t0 + 3.0, t0 + 5.05, t0 + 6.05],
                  ["keep_start", "keep_end", "sync", "give_start", "give_end"])
    return w.save(path), (t_emg, v_emg, t_imu, v_imu, t_kin, v_kin)


def test_sample_and_hold_takes_last_sample_at_or_before_each_grid_time():
    times = np.array([0.0, 0.04, 0.05, 0.12])
    vals = np.array([[1.0], [2.0], [3.0], [4.0]])
    out = sample_and_hold(times, vals, np.array([0.0, 0.05, 0.10, 0.15]))
    assert out.ravel().tolist() == [1.0, 3.0, 3.0, 4.0]


def test_sample_and_hold_refuses_grid_before_first_sample():
    with pytest.raises(DataError, match="precedes the first sample"):
        sample_and_hold(np.array([1.0]), np.array([[1.0]]), np.array([0.5]))


def test_multirate_streams_resampled_to_common_20hz_grid(tmp_path):
    path, (t_emg, v_emg, t_imu, v_imu, t_kin, v_kin) = multirate_file(tmp_path / "m.xdf")
    rec, ann, report = read_xdf(path, streams=["EMG", "Imu", "Kinect"])
    assert rec.sample_rate_hz == 20.0
    assert rec.channel_names == ("Myo.emg1", "Myo.emg2", "Imu.ax", "Imu.ay", "Imu.az",
                                 "Kinect.ch0")
    # grid starts at the latest first sample (IMU at 100.05) and ends by the earliest last.
    assert report.time_origin_s == pytest.approx(100.05)
    assert rec.start_time_s == 0.0
    assert report.grid_end_s <= min(t_emg[-1], t_imu[-1], t_kin[-1]) - 100.05 + 1e-9
    grid = 100.05 + np.arange(rec.n_samples) / 20.0
    for g_idx in (0, 1, 7, 50, rec.n_samples - 1):
        g = grid[g_idx]
        i = np.searchsorted(t_emg, g + 1e-9, side="right") - 1
        assert rec.signals[g_idx, 0] == pytest.approx(float(v_emg[i, 0]))
        j = np.searchsorted(t_imu, g + 1e-9, side="right") - 1
        assert rec.signals[g_idx, 2] == pytest.approx(v_imu[j, 0])
        k = np.searchsorted(t_kin, g + 1e-9, side="right") - 1
        assert rec.signals[g_idx, 5] == v_kin[k, 0]
    assert ann is None
    assert report.gaps == () and report.clock_resets == ()


def test_prefix_of_resampled_recording_does_not_change_when_later_samples_change(tmp_path):
    a, _ = multirate_file(tmp_path / "a.xdf")
    b, (t_emg, *_) = multirate_file(tmp_path / "b.xdf", emg_tail=123.0)
    rec_a, _, _ = read_xdf(a, streams=["Myo", "Imu"])
    rec_b, _, _ = read_xdf(b, streams=["Myo", "Imu"])
    changed_from_s = t_emg[1000] - 100.05
    n_prefix = int(np.floor(changed_from_s * 20.0 - 1e-9)) + 1  # grid times < change
    assert rec_a.times_s[n_prefix - 1] < changed_from_s <= rec_a.times_s[n_prefix]
    np.testing.assert_array_equal(rec_a.signals[:n_prefix], rec_b.signals[:n_prefix])
    assert not np.array_equal(rec_a.signals[n_prefix:], rec_b.signals[n_prefix:])


def test_markers_become_annotations_in_recording_time(tmp_path):
    path, _ = multirate_file(tmp_path / "m.xdf")
    rec, ann, report = read_xdf(path, streams=["Myo", "Turns"])
    # origin = Myo's first sample at 100.013
    assert ann.label.tolist() == ["keep", "give"]
    np.testing.assert_allclose(ann.onset_s, [1.05 - 0.013, 5.05 - 0.013])
    np.testing.assert_allclose(ann.duration_s, [1.0, 1.0])
    assert report.n_other_markers == 1
    np.testing.assert_allclose(report.marker_times_s("sync"), [3.0 - 0.013])
    events, _ = segment(rec, ann)
    assert events.lengths.tolist() == [20, 20]


def test_unknown_stream_is_an_error_listing_available_streams(tmp_path):
    path, _ = multirate_file(tmp_path / "m.xdf")
    with pytest.raises(DataError, match=r"no stream named or typed 'EEG'.*'Myo' \(type 'EMG'"):
        read_xdf(path, streams=["EEG"])


def test_stream_order_in_file_does_not_matter(tmp_path):
    w1, w2 = XdfWriter(), XdfWriter()
    for w, order in ((w1, ["A", "B"]), (w2, ["B", "A"])):
        ids = {name: w.add_stream(name, "X", "float32", 10.0, labels=["v"]) for name in order}
        w.samples(ids["A"], [0.0, 0.1, 0.2], [[1], [2], [3]])
        w.samples(ids["B"], [0.0, 0.1, 0.2], [[7], [8], [9]])
    r1, _, _ = read_xdf(w1.save(tmp_path / "1.xdf"), streams=["A", "B"])
    r2, _, _ = read_xdf(w2.save(tmp_path / "2.xdf"), streams=["A", "B"])
    assert r1.channel_names == r2.channel_names == ("A.v", "B.v")
    np.testing.assert_array_equal(r1.signals, r2.signals)


def test_gaps_are_reported_with_times_and_held_not_filled(tmp_path):
    w = XdfWriter()
    s = w.add_stream("S", "X", "float32", 20.0, labels=["v"])
    t = np.r_[np.arange(20) / 20.0, 2.0 + np.arange(20) / 20.0]
    w.samples(s, t, np.arange(40.0).reshape(-1, 1))
    rec, _, report = read_xdf(w.save(tmp_path / "g.xdf"))
    assert len(report.gaps) == 1
    gap = report.gaps[0]
    assert (gap.stream, gap.start_s, gap.end_s) == ("S", pytest.approx(0.95), pytest.approx(2.0))
    assert "gap" in report.messages[0]
    held = rec.signals[(rec.times_s > 0.95) & (rec.times_s < 2.0), 0]
    assert set(held.tolist()) == {19.0}


def test_clock_reset_raises_by_default_and_is_dropped_and_reported_on_request(tmp_path):
    w = XdfWriter()
    s = w.add_stream("S", "X", "double64", 10.0, labels=["v"])
    w.samples(s, [0.0, 0.1, 0.2, 0.15, 0.3, 0.4], [[0], [1], [2], [99], [3], [4]])
    path = w.save(tmp_path / "r.xdf")
    with pytest.raises(DataError, match="clock reset.*0.150 s"):
        read_xdf(path, synchronize_clocks=False)
    rec, _, report = read_xdf(path, synchronize_clocks=False, on_clock_reset="drop",
                              sample_rate_hz=10.0)
    assert report.n_dropped == 1 and len(report.clock_resets) == 1
    assert 99.0 not in rec.signals


def test_string_and_integer_formats_and_missing_timestamps(tmp_path):
    w = XdfWriter()
    s = w.add_stream("I", "X", "int64", 10.0, labels=["a", "b"])
    w.samples(s, [1.0, None, 1.2], [[1, -2], [3, -4], [2**40, 6]])
    rec, _, _ = read_xdf(w.save(tmp_path / "i.xdf"), sample_rate_hz=10.0,
                         synchronize_clocks=False)
    np.testing.assert_array_equal(rec.signals, [[1, -2], [3, -4], [2**40, 6]])


def test_marker_grammar_errors_name_time():
    with pytest.raises(DataError, match="'give_end' at 2.000 s ends an event that was not"):
        markers_to_annotations([2.0], ["give_end"])
    with pytest.raises(DataError, match="'give_start' at 1.000 s has no matching _end"):
        markers_to_annotations([1.0], ["give_start"])
    with pytest.raises(DataError, match="gives no duration"):
        markers_to_annotations([1.0], ["keep"])
    ann, _other = markers_to_annotations([1.0, 3.0], ["Request", "operate:2"],
                                        label_map={"request": "give", "operate": "keep"},
                                        marker_duration_s=0.5)
    assert ann.label.tolist() == ["give", "keep"] and ann.duration_s.tolist() == [0.5, 2.0]


def test_minimal_example_file_values_match_its_readme():
    infos = {i.name: i for i in list_streams(DATA / "minimal.xdf")}
    assert infos["SendDataC"].channel_count == 3 and infos["SendDataC"].n_samples == 9
    assert infos["SendDataString"].is_marker
    rec, ann, report = read_xdf(DATA / "minimal.xdf", streams=["EEG", "StringMarker"],
                                sample_rate_hz=10.0, synchronize_clocks=False)
    assert rec.channel_names == ("SendDataC.ch0", "SendDataC.ch1", "SendDataC.ch2")
    assert report.time_origin_s == pytest.approx(5.1)
    np.testing.assert_array_equal(rec.signals[:, 0], [192, 12, 13, 14, 15, 12, 13, 14, 15])
    np.testing.assert_array_equal(rec.signals[-1], [15, 25, 35])
    assert len(ann) == 0 and report.n_other_markers == 9
    assert report.markers["value"].iloc[1:5].tolist() == ["Hello", "World", "from", "LSL"]
    # the README: clock offsets of -0.1 s move the EEG stream by -0.1 s when synchronised.
    _, _, synced = read_xdf(DATA / "minimal.xdf", streams=["SendDataC"], sample_rate_hz=10.0)
    assert synced.time_origin_s == pytest.approx(5.0)


def test_empty_streams_example_file():
    infos = {i.name: i for i in list_streams(DATA / "empty_streams.xdf")}
    assert infos["Empty data stream: test stream 0 counter"].n_samples == 0
    with pytest.raises(DataError, match="holds no samples"):
        read_xdf(DATA / "empty_streams.xdf",
                 streams=["Empty data stream: test stream 0 counter"])
    rec, _, report = read_xdf(DATA / "empty_streams.xdf",
                              streams=["Data stream: test stream 0 counter"],
                              sample_rate_hz=1.0, synchronize_clocks=False)
    assert rec.channel_names == ("Data stream: test stream 0 counter.ch:00",)
    np.testing.assert_array_equal(rec.signals[:, 0], np.arange(10))
    assert report.gaps == ()
    # synchronised, the drifting clock offsets (README: ≅ -2e-5 .. -4e-5 s) shorten the
    # 9 s span by microseconds, so the last 1 Hz grid point no longer fits.
    # selecting by type skips the type's empty streams.
    rec_sync, _, _ = read_xdf(DATA / "empty_streams.xdf", streams=["data"], sample_rate_hz=1.0)
    np.testing.assert_array_equal(rec_sync.signals[:, 0], np.arange(9))


def test_unreadable_file_is_a_format_error(tmp_path):
    bad = tmp_path / "bad.xdf"
    bad.write_bytes(b"not an xdf file")
    with pytest.raises(DatasetFormatError, match="bad.xdf"):
        read_xdf(bad)


def test_sample_and_hold_prefix_is_causal_for_random_irregular_samples():
    rng = np.random.default_rng(7)
    times = np.sort(rng.uniform(0, 10, size=400))
    times[0] = 0.0
    values = rng.normal(size=(400, 3))
    grid = np.arange(0, 10, 0.05)
    base = sample_and_hold(times, values, grid)
    for cut_s in (0.5, 3.3, 7.77):
        changed = values.copy()
        changed[times > cut_s] += 100.0
        out = sample_and_hold(times, changed, grid)
        prefix = grid <= cut_s
        np.testing.assert_array_equal(out[prefix], base[prefix])
        assert not np.array_equal(out[~prefix], base[~prefix])
