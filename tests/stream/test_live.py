"""The whole loop on loopback: replay → live → decisions inlet; faults while running."""

import threading
import time

import numpy as np
import pytest
from xdf_writer import XdfWriter

from cttm.data.segment import Recording
from cttm.exceptions import DataError
from cttm.stream import lsl
from cttm.stream.live import LiveLoop
from cttm.stream.online import stream_recording
from cttm.stream.predictor import StreamingSpec, TriggerPolicy
from cttm.stream.replay import Replayer, streams_from_xdf


def _write_xdf(rec, ann, path, offset_s=1000.0):
    """The trial as an XDF file: one double64 stream per device and a Markers stream."""
    w = XdfWriter()
    t = rec.times_s + offset_s
    for device in ("Epoc", "Kinect", "Myo"):
        cols = [i for i, c in enumerate(rec.channel_names) if c.startswith(device + ".")]
        sid = w.add_stream(device, device, "double64", rec.sample_rate_hz,
                           labels=[rec.channel_names[i].split(".", 1)[1] for i in cols])
        w.samples(sid, list(t), rec.signals[:, cols])
    mk = w.add_stream("cttm-events", "Markers", "string", 0.0, labels=["event"])
    marks = sorted([(o + d, 0, f"{lab}_end") for o, d, lab in
                    zip(ann.onset_s, ann.duration_s, ann.label, strict=True)]
                   + [(o, 1, f"{lab}_start") for o, lab in
                      zip(ann.onset_s, ann.label, strict=True)])
    w.samples(mk, [m[0] + offset_s for m in marks], [m[2] for m in marks])
    return w.save(path)


def _pull_all(inlet, seconds):
    out, deadline = [], time.monotonic() + seconds
    while time.monotonic() < deadline:
        out += inlet.pull()
        time.sleep(0.02)
    return out


def test_replayed_xdf_through_the_live_loop_gives_the_offline_streaming_decisions(
        pylsl_loopback, unique_name, lr_event_model, held_out_trial, tmp_path):
    from cttm.data.xdf import read_xdf

    model, spec = lr_event_model
    spec = spec.with_policy(TriggerPolicy(threshold=0.5, min_samples=2))
    rec, ann = held_out_trial
    path = _write_xdf(rec, ann, tmp_path / "trial.xdf")

    # Offline: the file as the XDF reader reads it, streamed through the predictor.
    offline_rec, offline_ann, _ = read_xdf(path)
    order = model.column_order(offline_rec.channel_names)  # XDF order → the model's
    assert model.channel_names_in_.tolist() == list(spec.channel_names)
    offline_rec = Recording(signals=offline_rec.signals[:, order],
                            channel_names=tuple(spec.channel_names), sample_rate_hz=20.0,
                            subject="x", trial=1)
    ends: list = []
    _, offline = stream_recording(model, spec, offline_rec, offline_ann, event_ends=ends)
    assert offline, "the test needs at least one decision"
    offline = sorted(offline + ends, key=lambda d: d.time_s)

    prefix = unique_name("cttm")
    player = Replayer(streams_from_xdf(path), speed=4.0, stamps="recording")
    player.open()
    loop = LiveLoop(model, spec, "0" * 64, ["Epoc", "Kinect", "Myo"],
                    onset_stream="cttm-events", timeout_s=5.0, prefix=prefix,
                    # Generous waits: this machine is shared and loaded, and a starved
                    # replay thread must not look like a stale sensor here.
                    marker_delay_s=0.2, stale_after_s=3.0)
    decisions_in = lsl.MarkerInlet(f"{prefix}-decisions", timeout_s=5.0)
    pylsl = lsl.load_pylsl()
    proba_in = pylsl.StreamInlet(lsl.find_stream(f"{prefix}-probability", timeout_s=5.0))
    proba_in.open_stream(timeout=5.0)
    # Both outlets describe the model: hash, version, mode and policy.
    for info in (decisions_in._inlet.info(timeout=5.0), proba_in.info(timeout=5.0)):
        desc = info.desc()
        assert desc.child_value("model_sha256") == "0" * 64
        assert desc.child_value("mode") == "event" and desc.child_value("cttm_version")
        assert '"threshold": 0.5' in desc.child_value("policy")
    assert proba_in.info().channel_format() == pylsl.cf_float32
    try:
        thread = threading.Thread(target=player.run, kwargs={"lead_in_s": 0.3})
        thread.start()
        loop.run(duration_s=rec.duration_s / 4.0 + 1.5)
        thread.join(timeout=5.0)
        received = _pull_all(decisions_in, 0.5)
        p_values, _ = proba_in.pull_chunk(timeout=1.0, max_samples=100000)
    finally:
        proba_in.close_stream()
        decisions_in.close()
        loop.close()
        player.close()
    origin = loop.grid.origin_s

    def fields(text, shift):
        """The marker's words but its onset, and the onset in recording time."""
        words = text.split()
        return words[:-1], float(words[-1].removeprefix("onset=")) - shift

    live = [(round(t - origin, 6), *fields(text, origin)) for t, text in received]
    expected = [(round(d.time_s, 6), *fields(d.marker(), 0.0)) for d in offline
                if d.time_s <= loop.last_row_time - origin]
    assert [r[:2] for r in live] == [r[:2] for r in expected], (live, expected,
                                                                 list(loop.notes))
    np.testing.assert_allclose([r[2] for r in live], [r[2] for r in expected], atol=2e-6)
    assert {r[1][0] for r in expected} >= {"give", "keep"}  # both kinds were compared
    assert loop.n_invalid_rows == 0
    # One probability sample per grid row (NaN where no prediction was made).
    assert len(p_values) == loop.n_rows
    assert np.isnan(np.asarray(p_values, dtype=float)).any()


class _Constant:
    def predict_proba(self, X, tau=None):
        return np.tile([0.2, 0.8], (len(X), 1))


def test_a_stream_that_stops_and_sends_nan_is_reported_and_the_loop_recovers(
        pylsl_loopback, unique_name):
    a, b = unique_name("A"), unique_name("B")
    spec = StreamingSpec(mode="window", channel_names=(f"{a}.x", f"{b}.y"),
                         sample_rate_hz=20.0, window_samples=4, hop_samples=1,
                         policy=TriggerPolicy(threshold=0.5, holdoff_s=0.0))
    out_a = lsl.make_outlet(lsl.OutletSpec(a, "T", ("x",), 20.0, "double64"))
    out_b = lsl.make_outlet(lsl.OutletSpec(b, "T", ("y",), 20.0, "double64"))
    loop = LiveLoop(_Constant(), spec, "0" * 64, [a, b], timeout_s=5.0,
                    prefix=unique_name("cttm"))
    try:
        t0 = lsl.local_clock()

        def push(outlet, k0, k1, value=1.0):
            for k in range(k0, k1):
                outlet.push_sample([value], t0 + k / 20.0)

        push(out_a, 0, 20)
        push(out_b, 0, 20)
        time.sleep(0.2)
        loop.poll()
        assert loop.n_rows == 20 and loop.n_decisions == 17  # full windows from row 4 on
        push(out_a, 20, 40)  # B stops for 1 s
        time.sleep(0.5)  # and stays silent in wall time too
        loop.poll()
        before = loop.n_decisions
        assert loop.n_invalid_rows > 0 and loop.inlets[1].health.status.startswith("stale")
        assert any("is stale" in n for n in loop.notes)
        push(out_b, 20, 40)  # B is back (its late samples fill in)
        push(out_a, 40, 60)
        push(out_b, 40, 60)
        push(out_a, 60, 61, value=float("nan"))
        push(out_b, 60, 61)
        time.sleep(0.2)
        loop.poll()
        assert any("NaN/inf" in n for n in loop.notes)
        assert loop.inlets[0].health.n_nonfinite == 1
        assert loop.n_decisions > before  # decisions again once the data are back
    finally:
        loop.close()
        out_a = out_b = None


@pytest.mark.parametrize("rate_hz", [10.0, 40.0])
def test_a_stream_at_another_rate_than_the_models_is_refused_at_start(pylsl_loopback,
                                                                       unique_name, rate_hz):
    """Before: a 10 Hz stream into a 20 Hz model was held onto the grid silently, which
    changed P(give) (an extra false give)."""
    a, b = unique_name("A"), unique_name("B")
    spec = StreamingSpec(mode="window", channel_names=(f"{a}.x", f"{b}.y"),
                         sample_rate_hz=20.0, window_samples=4, hop_samples=1)
    out_a = lsl.make_outlet(lsl.OutletSpec(a, "T", ("x",), 20.0, "double64"))
    out_b = lsl.make_outlet(lsl.OutletSpec(b, "T", ("y",), rate_hz, "double64"))
    try:
        with pytest.raises(DataError) as info:
            LiveLoop(_Constant(), spec, "0" * 64, [a, b], timeout_s=5.0,
                     prefix=unique_name("cttm"))
    finally:
        del out_a, out_b  # outlets after the loop's inlets (closed by the refusal)
    message = str(info.value)
    assert "\n" not in message
    for needle in (f"'{b}'", f"{rate_hz:g} Hz", "20 Hz"):
        assert needle in message, message
    assert a not in message  # the stream at the model's rate is not blamed


def test_a_stream_without_a_nominal_rate_is_noted(pylsl_loopback, unique_name):
    a = unique_name("A")
    spec = StreamingSpec(mode="window", channel_names=(f"{a}.x",), sample_rate_hz=20.0,
                         window_samples=4, hop_samples=1)
    out_a = lsl.make_outlet(lsl.OutletSpec(a, "T", ("x",), 0.0, "double64"))
    loop = LiveLoop(_Constant(), spec, "0" * 64, [a], timeout_s=5.0,
                    prefix=unique_name("cttm"))
    try:
        assert any(f"'{a}' announces no nominal rate" in n for n in loop.notes)
    finally:
        loop.close()
        del out_a
