"""LSL on loopback: the configuration, resolution with a timeout, replay → inlets round trip."""

import os
import time
from pathlib import Path

import numpy as np
import pytest

from cttm.exceptions import DataError
from cttm.stream import lsl
from cttm.stream.replay import EVENT_STREAM, Replayer, ReplayStream, streams_from_recording


def test_loopback_config_restricts_liblsl_to_this_machine_and_silences_it(pylsl_loopback):
    path = Path(os.environ["LSLAPICFG"])
    text = path.read_text()
    assert "ResolveScope = machine" in text and "KnownPeers = {127.0.0.1}" in text
    assert "level = -3" in text and "IPv6 = disable" in text


def test_resolving_an_absent_stream_fails_in_time_and_says_what_is_visible(pylsl_loopback,
                                                                           unique_name):
    start = time.monotonic()
    with pytest.raises(DataError, match=r"No LSL stream named or typed 'nothing-.*' appeared "
                                        r"within 0.5 s"):
        lsl.find_stream(unique_name("nothing"), timeout_s=0.5)
    assert time.monotonic() - start < 3.0


def test_dataset_trial_becomes_one_stream_per_device_with_event_markers(short_trial):
    rec, ann = short_trial
    streams = streams_from_recording(rec, ann)
    names = [s.name for s in streams]
    assert names == ["Epoc", "Kinect", "Myo", EVENT_STREAM] or set(names) == {
        "Epoc", "Kinect", "Myo", EVENT_STREAM}
    labels = [f"{s.name}.{lab}" for s in streams if not s.is_marker for lab in s.channel_labels]
    assert sorted(labels) == sorted(rec.channel_names)
    markers = next(s for s in streams if s.is_marker)
    assert markers.values[0] == f"{ann.label[0]}_start"
    assert markers.times_s[0] == pytest.approx(ann.onset_s[0])


def test_replayed_streams_arrive_with_names_labels_values_and_timing(pylsl_loopback,
                                                                     unique_name, short_trial):
    rec, ann = short_trial
    streams = [ReplayStream(unique_name(s.name), s.type, s.channel_labels, s.nominal_srate_hz,
                            s.channel_format, s.times_s, s.values)
               for s in streams_from_recording(rec, ann)]
    player = Replayer(streams, speed=20.0, stamps="recording")
    player.open()
    sensor = next(s for s in streams if not s.is_marker)
    marker_stream = next(s for s in streams if s.is_marker)
    inlet = lsl.SensorInlet(sensor.name, timeout_s=5.0)
    markers = lsl.MarkerInlet(marker_stream.name, timeout_s=5.0)
    try:
        assert inlet.channel_names == tuple(f"{sensor.name}.{lab}"
                                            for lab in sensor.channel_labels)
        player.run(duration_s=5.0, lead_in_s=0.3)
        times, values, got_markers = [], [], []
        deadline = time.monotonic() + 3.0
        while sum(t.size for t in times) < sensor.times_s.size and time.monotonic() < deadline:
            t, v = inlet.pull()
            times.append(t)
            values.append(v)
            got_markers += markers.pull()
            time.sleep(0.02)
        got_markers += markers.pull()
    finally:
        inlet.close()
        markers.close()
        player.close()
    times = np.concatenate(times)
    values = np.vstack(values)
    np.testing.assert_array_equal(values, sensor.values)  # double64: bit for bit
    np.testing.assert_allclose(times - times[0], sensor.times_s - sensor.times_s[0],
                               atol=1e-9)
    assert [m[1] for m in got_markers] == list(marker_stream.values)
    np.testing.assert_allclose([m[0] - times[0] for m in got_markers],
                               marker_stream.times_s - sensor.times_s[0], atol=1e-9)


def test_xdf_streams_are_replayed_with_the_times_and_values_the_reader_uses(tmp_path):

    from xdf_writer import XdfWriter

    from cttm.data.xdf import read_xdf
    from cttm.stream.replay import streams_from_xdf

    w = XdfWriter()
    acc = w.add_stream("Acc", "IMU", "float32", 20.0, labels=["x", "y"])
    mk = w.add_stream("Events", "Markers", "string", 0.0, labels=["event"])
    t = 100.0 + np.arange(40) * 0.05
    w.samples(acc, list(t), np.column_stack([np.sin(t), np.cos(t)]).astype(np.float32))
    w.samples(mk, [100.5, 101.0], ["give_start", "give_end"])
    path = w.save(tmp_path / "rec.xdf")
    streams = {s.name: s for s in streams_from_xdf(path)}
    rec, ann, _ = read_xdf(path)
    assert streams["Acc"].channel_labels == ("x", "y") and streams["Acc"].type == "IMU"
    assert streams["Acc"].channel_format == "float32"
    np.testing.assert_array_equal(streams["Acc"].values, rec.signals)
    assert streams["Events"].values == ["give_start", "give_end"]
    assert ann.onset_s[0] == pytest.approx(streams["Events"].times_s[0] - t[0])


@pytest.fixture
def slow_answers(monkeypatch, pylsl_loopback):
    """Streams that take 0.1 s to answer a query (a loaded machine, a network): a resolve
    given less time than that finds nothing."""
    for fname in ("resolve_byprop", "resolve_bypred", "resolve_streams"):
        real = getattr(pylsl_loopback, fname)

        def slow(*args, _real=real, **kwargs):
            timeout = kwargs.get("timeout", args[-1] if args else 1.0)
            if timeout < 0.1:
                time.sleep(timeout)
                return []
            return _real(*args, **kwargs)
        monkeypatch.setattr(pylsl_loopback, fname, slow)


@pytest.mark.parametrize("by", ["name", "type"])
def test_a_stream_is_found_by_name_or_by_type_within_the_same_timeout(
        pylsl_loopback, unique_name, slow_answers, by):
    """Before: the type was asked for 0.05 s per round, so a stream answering in 0.1 s was
    never found by its type, and the error listed that very stream as visible."""
    name, kind = unique_name("Tracker"), unique_name("Gaze")
    outlet = lsl.make_outlet(lsl.OutletSpec(name, kind, ("x",), 20.0, "double64"))
    try:
        start = time.monotonic()
        found = lsl.find_stream(name if by == "name" else kind, timeout_s=2.0)
        took_s = time.monotonic() - start
    finally:
        del outlet
    assert found.name() == name and found.type() == kind
    assert took_s < 2.0


def test_a_stream_named_as_another_streams_type_is_preferred(pylsl_loopback, unique_name):
    """'--stream X' means the stream named X when there is one, else one of type X."""
    word = unique_name("Myo")
    typed = lsl.make_outlet(lsl.OutletSpec(unique_name("arm"), word, ("x",), 20.0,
                                           "double64"))
    named = lsl.make_outlet(lsl.OutletSpec(word, "EMG", ("x",), 20.0, "double64"))
    try:
        assert lsl.find_stream(word, timeout_s=2.0).name() == word
    finally:
        del named, typed


def test_an_inlet_wakes_on_data_and_keeps_the_sample_it_woke_on(pylsl_loopback, unique_name):
    import threading

    pylsl = pylsl_loopback
    name = unique_name("wake")
    info = pylsl.StreamInfo(name, "EEG", 2, 20.0, "float32", name)
    outlets = [pylsl.StreamOutlet(info)]  # dropped after the inlet is closed
    inlet = lsl.SensorInlet(name, timeout_s=5.0)
    try:
        time.sleep(0.3)  # the inlet's connection settles
        start = time.monotonic()
        assert not inlet.wait_for_data(0.1)  # nothing sent: waits its timeout, then False
        assert time.monotonic() - start >= 0.09
        timer = threading.Timer(0.2, lambda: outlets[0].push_chunk([[1.0, 2.0], [3.0, 4.0]],
                                                                   [50.0, 50.05]))
        timer.start()
        start = time.monotonic()
        assert inlet.wait_for_data(5.0)
        waited = time.monotonic() - start
        assert 0.15 <= waited < 2.0  # woke on the sample, long before the timeout
        deadline = time.monotonic() + 2.0
        times, values = inlet.pull()
        while times.size < 2 and time.monotonic() < deadline:
            more_t, more_v = inlet.pull()
            times, values = np.concatenate([times, more_t]), np.vstack([values, more_v])
        # The sample the wait took comes first, nothing lost or repeated.
        np.testing.assert_allclose(times, [50.0, 50.05])
        np.testing.assert_allclose(values, [[1.0, 2.0], [3.0, 4.0]])
        assert inlet.health.n_samples == 2
        timer.join(timeout=1.0)
    finally:
        inlet.close()
        outlets.clear()
