"""An unattended live node on loopback: status stream, decision log, silence notes, warm-up,
configuration file and flags."""

import json
import threading
import time

import numpy as np
import pytest
from typer.testing import CliRunner

from cttm.cli import app
from cttm.exceptions import ConfigError, DataError
from cttm.stream import lsl
from cttm.stream.live import DECISION_LOG_COLUMNS, LiveLoop, read_live_config
from cttm.stream.predictor import StreamingSpec, TriggerPolicy

runner = CliRunner()


class _Constant:
    def __init__(self):
        self.calls = 0

    def predict_proba(self, X, tau=None):
        self.calls += 1
        return np.tile([0.2, 0.8], (len(X), 1))


def _spec(*names):
    return StreamingSpec(mode="window", channel_names=tuple(f"{n}.x" for n in names),
                         sample_rate_hz=20.0, window_samples=4, hop_samples=1,
                         policy=TriggerPolicy(threshold=0.5, holdoff_s=0.0))


def _poll_for(loop, seconds):
    deadline = time.monotonic() + seconds
    while time.monotonic() < deadline:
        loop.poll()
        time.sleep(0.01)


def test_the_status_stream_reports_lag_rate_nan_channels_decisions_latency_and_digest(
        pylsl_loopback, unique_name, tmp_path):
    a = unique_name("A")
    prefix = unique_name("node")
    out_a = lsl.make_outlet(lsl.OutletSpec(a, "T", ("x",), 20.0, "double64"))
    loop = LiveLoop(_Constant(), _spec(a), "ab" * 32, [a], timeout_s=5.0, prefix=prefix,
                    decision_log=tmp_path / "decisions.tsv")
    status_inlet = None
    try:
        info = lsl.find_stream(f"{prefix}-status", timeout_s=5.0)
        status_inlet = pylsl_loopback.StreamInlet(info)
        status_inlet.open_stream(timeout=5.0)
        t0 = lsl.local_clock()
        for k in range(20):
            out_a.push_sample([float("nan") if k == 10 else 1.0], t0 + k / 20.0)
        # one report at the first poll, the next a second later
        reports = []
        deadline = time.monotonic() + 5.0
        while len(reports) < 2 and time.monotonic() < deadline:
            loop.poll()
            sample, _ = status_inlet.pull_sample(timeout=0.01)
            if sample is not None:
                reports.append(json.loads(sample[0]))
        assert len(reports) == 2
        report = reports[-1]  # a second after the samples were pushed
        (stream,) = report["streams"]
        assert stream["name"] == a and stream["samples"] == 20
        assert 0 <= stream["lag_s"] < 5
        # rates and NaN channels count since the previous report
        assert any(r["streams"][0]["samples_per_s"] > 0 for r in reports)
        assert [r["streams"][0]["nonfinite_channels"] for r in reports].count(
            [f"{a}.x"]) == 1
        assert report["model_sha256"] == "ab" * 32 and report["threshold"] == 0.5
        assert report["decisions"] == loop.n_decisions > 0
        assert report["last_decision"]["label"] == "give"
        assert report["last_decision"]["p_give"] == 0.8
        assert report["latency_ms"]["p50"] > 0 and report["latency_ms"]["p99"] > 0
        assert reports[0]["all_streams_stopped"] is False  # (a second later it is: no data)
    finally:
        if status_inlet is not None:
            status_inlet.close_stream()
        loop.close()
        del out_a
    lines = (tmp_path / "decisions.tsv").read_text().splitlines()
    assert lines[0].split("\t") == list(DECISION_LOG_COLUMNS)
    assert len(lines) == 1 + loop.n_decisions
    time_s, label, p_give, n_samples, onset = lines[1].split("\t")
    assert label == "give" and float(p_give) == 0.8 and n_samples == "4" and onset == ""
    assert float(time_s) == pytest.approx(loop.decisions[0].time_s, abs=1e-6)


def test_all_streams_stopping_at_once_and_coming_back_is_noted(pylsl_loopback, unique_name):
    """Before: the grid waits for the next sample, so nothing said that every stream had
    stopped."""
    a, b = unique_name("A"), unique_name("B")
    out_a = lsl.make_outlet(lsl.OutletSpec(a, "T", ("x",), 20.0, "double64"))
    out_b = lsl.make_outlet(lsl.OutletSpec(b, "T", ("x",), 20.0, "double64"))
    loop = LiveLoop(_Constant(), _spec(a, b), "0" * 64, [a, b], timeout_s=5.0,
                    prefix=unique_name("node"), status=False)
    try:
        t0 = lsl.local_clock()
        for k in range(10):
            out_a.push_sample([1.0], t0 + k / 20.0)
            out_b.push_sample([1.0], t0 + k / 20.0)
        _poll_for(loop, 1.5)
        assert any("all streams stopped" in n for _, n in loop.note_log)
        assert loop.status_report()["all_streams_stopped"] is True
        for k in range(10, 20):
            out_a.push_sample([1.0], t0 + k / 20.0)
            out_b.push_sample([1.0], t0 + k / 20.0)
        _poll_for(loop, 0.3)
        assert any("streams are back after" in n for _, n in loop.note_log)
        assert loop.status_report()["all_streams_stopped"] is False
        numbers = [k for k, _ in loop.note_log]
        assert numbers == list(range(1, loop.n_notes + 1))  # every note kept, in order
    finally:
        loop.close()
        del out_a, out_b


def test_the_model_is_warmed_up_before_any_stream_is_resolved(pylsl_loopback, unique_name):
    model = _Constant()
    missing = unique_name("Missing")
    with pytest.raises(DataError, match=missing):
        LiveLoop(model, _spec(missing), "0" * 64, [missing], timeout_s=0.3)
    assert model.calls == 1  # one window, predicted before the lookup failed
    cold = _Constant()
    with pytest.raises(DataError, match=missing):
        LiveLoop(cold, _spec(missing), "0" * 64, [missing], timeout_s=0.3, warm=False)
    assert cold.calls == 0


def test_a_live_configuration_file_is_read_and_checked(tmp_path):
    path = tmp_path / "live.toml"
    path.write_text('model = "m.cttm.npz"\nstream = ["Epoc", "Kinect"]\n'
                    'onset-stream = "cttm-events"\nthreshold = 0.7\nlog = "d.tsv"\n'
                    "plain = true\n")
    settings = read_live_config(path)
    assert settings == {"model": str(tmp_path / "m.cttm.npz"), "stream": ["Epoc", "Kinect"],
                        "onset_stream": "cttm-events", "threshold": 0.7,
                        "log": str(tmp_path / "d.tsv"), "plain": True}
    for text, message in (('treshold = 0.7', "unknown key 'treshold'"),
                          ('threshold = "high"', "'threshold' must be int or float"),
                          ("plain = 1", "'plain' must be bool"),
                          ("min_samples = true", "'min_samples' must be int"),
                          ("stream = []", "'stream' must name one or more streams"),
                          ("stream = [", "is not valid TOML")):
        path.write_text(text + "\n")
        with pytest.raises(ConfigError, match=message) as info:
            read_live_config(path)
        assert str(path) in str(info.value)


def test_live_flags_override_the_configuration_file(pylsl_loopback, unique_name, tmp_path,
                                                    lr_window_model):
    from cttm.cli.live import _live_policy, _live_settings
    from cttm.stream.modelfile import save_streaming_model

    model, spec = lr_window_model
    save_streaming_model(model, spec, tmp_path / "m.cttm.npz")
    in_file, on_flag = unique_name("InFile"), unique_name("OnFlag")
    cfg = tmp_path / "live.toml"
    cfg.write_text(f'model = "m.cttm.npz"\nstream = "{in_file}"\ntimeout = 0.3\n'
                   "threshold = 0.7\nholdoff_s = 1.0\n")
    result = runner.invoke(app, ["live", "--config", str(cfg)])
    assert result.exit_code == 1 and in_file in result.output and "0.3 s" in result.output
    result = runner.invoke(app, ["live", "--config", str(cfg), "--stream", on_flag])
    assert result.exit_code == 1 and on_flag in result.output
    assert in_file not in result.output.split("Visible")[0]
    settings = _live_settings(cfg, {"threshold": 0.9, "stream": None})
    assert settings["stream"] == [in_file] and settings["timeout"] == 0.3
    live_spec = _live_policy(spec, settings)
    assert (live_spec.policy.threshold, live_spec.policy.holdoff_s) == (0.9, 1.0)
    assert live_spec.policy.min_samples == spec.policy.min_samples
    assert _live_policy(spec, _live_settings(None, {})) is spec  # the model's own


def test_live_plain_prints_a_stop_and_return_of_every_stream(pylsl_loopback, unique_name,
                                                             tmp_path):
    """`cttm live --plain` with a model on one loopback stream that pauses for 1.5 s."""
    from cttm.models.prefix_lr import PrefixLogisticClassifier
    from cttm.stream.modelfile import save_streaming_model

    a = unique_name("A")
    rng = np.random.default_rng(0)
    X = [rng.normal(size=(4, 1)) + (k % 2) for k in range(40)]
    model = PrefixLogisticClassifier(taus=(1.0,), channel_names=[f"{a}.x"],
                                     sample_rate_hz=20.0).fit(X, np.arange(40) % 2)
    path = save_streaming_model(model, _spec(a), tmp_path / "m.cttm.npz")
    outlet = lsl.make_outlet(lsl.OutletSpec(a, "T", ("x",), 20.0, "double64"))
    stop = threading.Event()

    def push():
        t0 = lsl.local_clock() + 1.0
        for k in range(140):
            if stop.is_set():
                return
            if 40 <= k < 70:  # 1.5 s without samples
                time.sleep(0.05)
                continue
            while lsl.local_clock() < t0 + k / 20.0 and not stop.is_set():
                time.sleep(0.005)
            outlet.push_sample([float(rng.normal())], t0 + k / 20.0)

    thread = threading.Thread(target=push)
    thread.start()
    try:
        result = runner.invoke(app, ["live", str(path), "--stream", a, "--duration", "7",
                                     "--plain", "--prefix", unique_name("node"),
                                     "--timeout", "5", "--threshold", "0.99",
                                     "--log", str(tmp_path / "d.tsv")])
    finally:
        stop.set()
        thread.join(timeout=10)
        outlet = None  # the outlet after the command's inlets (closed when it ended)
    assert result.exit_code == 0, result.output
    assert "threshold 0.99" in result.output and "warm-up" in result.output
    assert "all streams stopped" in result.output
    assert "streams are back after" in result.output
    assert "logging decisions to" in result.output
    assert (tmp_path / "d.tsv").read_text().splitlines()[0].startswith("time_s\tlabel")


def test_inlet_buffers_hold_what_the_model_needs_not_six_minutes(pylsl_loopback,
                                                                 unique_name):
    """Before: every inlet kept 360 s, so after a stall the loop worked through minutes of
    backlog. Now a 4-sample window at 20 Hz keeps 1 + 2 s: older samples are dropped."""
    a = unique_name("A")
    spec = _spec(a)
    out_a = lsl.make_outlet(lsl.OutletSpec(a, "T", ("x",), 20.0, "double64"))
    loop = LiveLoop(_Constant(), spec, "0" * 64, [a], timeout_s=5.0,
                    prefix=unique_name("node"), status=False)
    try:
        assert loop.buffer_s == 3 and loop.inlets[0].buffer_s == 3
        t0 = lsl.local_clock()
        out_a.push_chunk(np.ones((400, 1)), [t0 + k / 20.0 for k in range(400)])  # 20 s
        time.sleep(0.3)
        times, _ = loop.inlets[0].pull()
        assert 0 < times.size <= 3 * 20 + 1  # the last 3 s only
        assert times[-1] == pytest.approx(t0 + 399 / 20.0)
    finally:
        loop.close()
        del out_a


def test_probabilities_go_out_as_one_chunk_per_poll_with_each_rows_time(pylsl_loopback,
                                                                        unique_name):
    a = unique_name("A")
    prefix = unique_name("node")
    out_a = lsl.make_outlet(lsl.OutletSpec(a, "T", ("x",), 20.0, "double64"))
    loop = LiveLoop(_Constant(), _spec(a), "0" * 64, [a], timeout_s=5.0, prefix=prefix,
                    status=False)
    calls = []
    real = loop.outlets.probability

    class Spy:
        def push_chunk(self, values, stamps):
            calls.append((np.asarray(values).copy(), list(stamps)))
            real.push_chunk(values, stamps)

        def push_sample(self, *args):
            raise AssertionError("one sample at a time")

    proba_in = None
    try:
        proba_in = pylsl_loopback.StreamInlet(lsl.find_stream(f"{prefix}-probability",
                                                              timeout_s=5.0))
        proba_in.open_stream(timeout=5.0)
        loop.outlets.probability = Spy()
        t0 = lsl.local_clock()
        out_a.push_chunk(np.ones((10, 1)), [t0 + k / 20.0 for k in range(10)])
        deadline = time.monotonic() + 3.0
        while loop.n_rows < 10 and time.monotonic() < deadline:
            loop.poll()
            time.sleep(0.01)
        assert loop.n_rows == 10
        stamps = [t for _, ts in calls for t in ts]
        assert stamps == pytest.approx([t0 + k / 20.0 for k in range(10)], abs=1e-9)
        assert len(calls) < 10  # rows of one poll share a chunk
        got, deadline = [], time.monotonic() + 3.0
        while len(got) < 10 and time.monotonic() < deadline:
            _, ts = proba_in.pull_chunk(timeout=0.2)
            got += ts
        assert got == pytest.approx(stamps, abs=1e-9)
    finally:
        if proba_in is not None:
            proba_in.close_stream()
        loop.outlets.probability = real
        loop.close()
        del out_a


def test_streams_of_other_machines_are_clock_synchronised(pylsl_loopback, unique_name,
                                                           monkeypatch):
    """liblsl's clock synchronisation is asked for when streams may come from elsewhere
    (as with --lan); on loopback the clocks are one."""
    flags = []
    real = pylsl_loopback.StreamInlet

    def spy(info, *args, processing_flags=0, **kwargs):
        flags.append(processing_flags)
        return real(info, *args, processing_flags=processing_flags, **kwargs)

    monkeypatch.setattr(pylsl_loopback, "StreamInlet", spy)
    a = unique_name("A")
    out_a = lsl.make_outlet(lsl.OutletSpec(a, "T", ("x",), 20.0, "double64"))
    for sync, expected in ((True, pylsl_loopback.proc_clocksync),
                           (None, pylsl_loopback.proc_none)):
        loop = LiveLoop(_Constant(), _spec(a), "0" * 64, [a], timeout_s=5.0,
                        prefix=unique_name("node"), status=False, clock_sync=sync)
        try:
            assert flags[-1] == expected and loop.inlets[0].clock_sync == bool(sync)
            t0 = lsl.local_clock()
            out_a.push_sample([1.0], t0)
            deadline, times = time.monotonic() + 3.0, np.empty(0)
            while times.size == 0 and time.monotonic() < deadline:
                times, _ = loop.inlets[0].pull()
                time.sleep(0.01)
            assert times[0] == pytest.approx(t0, abs=1e-3)  # one machine: same clock
        finally:
            loop.close()
    del out_a


def test_a_stream_that_changes_rate_live_is_noted_and_not_predicted_on(pylsl_loopback,
                                                                      unique_name):
    """Before: a 20 Hz stream that went on at 10 Hz was held onto the grid silently (every
    sample used twice) and predicted on."""
    a = unique_name("A")
    out_a = lsl.make_outlet(lsl.OutletSpec(a, "T", ("x",), 20.0, "double64"))
    model = _Constant()
    loop = LiveLoop(model, _spec(a), "0" * 64, [a], timeout_s=5.0,
                    prefix=unique_name("node"), status=False, warm=False)
    try:
        t = lsl.local_clock()
        stamps = [t + k * 0.05 for k in range(30)]  # 1.5 s at 20 Hz
        stamps += [stamps[-1] + k * 0.1 for k in range(1, 31)]  # 3 s at 10 Hz
        stamps += [stamps[-1] + k * 0.05 for k in range(1, 41)]  # 2 s at 20 Hz again
        for k, part in enumerate((stamps[:30], stamps[30:60], stamps[60:])):
            out_a.push_chunk(np.ones((len(part), 1)), part)
            _poll_for(loop, 0.3)
            if k < 2:
                assert loop.off_rate == [k == 1]
        notes = [n for _, n in loop.note_log]
        assert any(f"'{a}' now arrives at 10 Hz, not its announced 20 Hz" in n for n in notes)
        assert any(f"'{a}' is back at 20 Hz" in n for n in notes)
        assert loop.off_rate == [False] and loop.measured_rate_hz[0] == pytest.approx(20.0)
        assert loop.n_invalid_rows > 20  # the rows held from 10 Hz data were not predicted
        assert loop.status_report()["streams"][0]["rate_hz"] == pytest.approx(20.0)
    finally:
        loop.close()
        del out_a


def test_an_event_without_a_give_gets_a_keep_marker_at_its_end(pylsl_loopback, unique_name,
                                                                tmp_path):
    class _Low:
        def predict_proba(self, X, tau=None):
            return np.tile([0.8, 0.2], (len(X), 1))

    a, ev, prefix = unique_name("A"), unique_name("ev"), unique_name("node")
    spec = StreamingSpec(mode="event", channel_names=(f"{a}.x",), sample_rate_hz=20.0,
                         max_samples=10, taus=(1.0,), tau_for_n=(1.0,) * 10,
                         policy=TriggerPolicy(threshold=0.9))
    out_a = lsl.make_outlet(lsl.OutletSpec(a, "T", ("x",), 20.0, "double64"))
    out_ev = lsl.make_outlet(lsl.OutletSpec(ev, "Markers", ("e",), 0.0, "string"))
    loop = LiveLoop(_Low(), spec, "0" * 64, [a], onset_stream=ev, timeout_s=5.0,
                    prefix=prefix, status=False, decision_log=tmp_path / "d.tsv")
    decisions_in = None
    try:
        decisions_in = lsl.MarkerInlet(f"{prefix}-decisions", timeout_s=5.0)
        t0 = lsl.local_clock()
        out_ev.push_sample(["give_start"], t0)
        out_ev.push_sample(["give_end"], t0 + 0.3)
        out_a.push_chunk(np.ones((20, 1)), [t0 + k / 20.0 for k in range(20)])
        _poll_for(loop, 0.5)
        got, deadline = [], time.monotonic() + 3.0
        while not got and time.monotonic() < deadline:
            got = decisions_in.pull()
            time.sleep(0.02)
    finally:
        if decisions_in is not None:
            decisions_in.close()
        loop.close()
        del out_a, out_ev
    assert loop.n_decisions == 0 and loop.n_event_ends == 1
    ((stamp, text),) = got
    assert text == f"keep p=0.20 n=6 onset={t0:.6f}"
    assert stamp == pytest.approx(t0 + 0.3, abs=1e-6)
    row = (tmp_path / "d.tsv").read_text().splitlines()[1].split("\t")
    assert row[1:4] == ["keep", "0.200000", "6"] and float(row[4]) == pytest.approx(t0)


def test_a_long_run_keeps_a_bounded_latency_history(pylsl_loopback, unique_name):
    """Before: the loop kept two latencies per predicted row for ever (≈ 4 MiB per hour at
    20 Hz in window mode, measured by the soak run), so an unattended node grew without
    bound."""
    from cttm.stream.live import LATENCY_HISTORY

    a = unique_name("A")
    out_a = lsl.make_outlet(lsl.OutletSpec(a, "T", ("x",), 20.0, "double64"))
    loop = LiveLoop(_Constant(), _spec(a), "0" * 64, [a], timeout_s=5.0,
                    prefix=unique_name("node"), status=False, warm=False)
    try:
        t0, chunk = lsl.local_clock(), 40  # 2 s of data per push: within the 3 s buffer
        n = LATENCY_HISTORY + 2 * chunk
        for k0 in range(0, n, chunk):
            out_a.push_chunk(np.ones((chunk, 1)), [t0 + k / 20.0 for k in range(k0, k0 + chunk)])
            deadline = time.monotonic() + 3.0
            while loop.n_rows < k0 + chunk - 1 and time.monotonic() < deadline:
                loop.poll()
                time.sleep(0.002)
        predicted = loop.n_rows - 3  # the first 3 rows fill the 4-sample window
        assert predicted > LATENCY_HISTORY
        assert len(loop.latencies_s) == len(loop.end_to_end_s) == LATENCY_HISTORY
        assert loop.first_latency_s > 0
        report = loop.status_report()
        assert report["latency_ms"]["p99"] > 0
    finally:
        loop.close()
        del out_a
