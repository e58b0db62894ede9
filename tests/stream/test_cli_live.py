"""The live commands end to end: replay, live (with a saved model), evaluate-online."""

import json
import os
import signal
import threading
import time

import pytest
from typer.testing import CliRunner

from cttm.cli import app
from cttm.stream.modelfile import save_streaming_model
from cttm.stream.predictor import TriggerPolicy
from cttm.stream.replay import Replayer, streams_from_recording

runner = CliRunner()


def test_replay_plays_a_simulated_trial_as_streams(pylsl_loopback):
    result = runner.invoke(app, ["replay", "synthetic", "--speed", "50", "--duration", "0.6",
                                 "--lead-in", "0"])
    assert result.exit_code == 0, result.output
    for name in ("Epoc", "Kinect", "Myo", "cttm-events"):
        assert name in result.output
    assert "pushed" in result.output and "pushed 0 samples" not in result.output


def test_live_runs_a_saved_model_on_replayed_streams_and_ends_cleanly(
        pylsl_loopback, unique_name, cttm_event_model, held_out_trial, tmp_path):
    model, spec = cttm_event_model
    path = save_streaming_model(model, spec.with_policy(TriggerPolicy(threshold=0.5)),
                                tmp_path / "live.cttm.npz")
    rec, ann = held_out_trial
    player = Replayer(streams_from_recording(rec, ann), speed=4.0, stamps="recording")
    player.open()
    thread = threading.Thread(target=player.run, kwargs={"lead_in_s": 1.0})
    thread.start()
    try:
        result = runner.invoke(app, ["live", str(path), "--stream", "Epoc", "--stream",
                                     "Kinect", "--stream", "Myo", "--onset-stream",
                                     "cttm-events", "--duration", "3", "--plain",
                                     "--prefix", unique_name("cttm"), "--timeout", "5"])
    finally:
        player.stop()
        thread.join(timeout=5)
        player.close()
    assert result.exit_code == 0, result.output
    assert "event mode" in result.output and "ended:" in result.output
    rows = int(result.output.split("ended:")[1].split("rows")[0])
    assert rows > 20


def test_live_refuses_a_missing_channel_before_starting(pylsl_loopback, unique_name,
                                                         cttm_event_model, tmp_path):
    model, spec = cttm_event_model
    path = save_streaming_model(model, spec, tmp_path / "m.cttm.npz")
    from cttm.stream import lsl

    name = unique_name("Epoc")
    outlet = lsl.make_outlet(lsl.OutletSpec(name, "EEG", ("AF3",), 20.0, "double64"))
    markers = lsl.make_outlet(lsl.OutletSpec(unique_name("ev"), "Markers", ("e",), 0.0,
                                             "string"))
    result = runner.invoke(app, ["live", str(path), "--stream", name, "--onset-stream",
                                 unique_name("ev"), "--timeout", "3"])
    del outlet, markers
    assert result.exit_code == 1
    assert "channel(s) the model needs are in none of the streams" in result.output


def test_evaluate_online_writes_the_sweep_the_plot_and_a_results_section(tmp_path):
    out = tmp_path / "online"
    result = runner.invoke(app, ["evaluate-online", "synthetic", "--method", "prefix-lr",
                                 "--subjects", "2", "--out", str(out), "--taus",
                                 "0.25,0.5,0.75,1.0", "--mode", "event", "--threshold",
                                 "0.5", "--n-boot", "200"])
    assert result.exit_code == 0, result.output
    data = json.loads((out / "results.json").read_text())
    block = data["online"]["methods"]["prefix-lr"]["event"]
    d = block["at_default"]
    assert block["n_folds"] == 2 and d["threshold"] == 0.5
    assert d["thresholds_per_fold"] == [0.5, 0.5] and block["threshold_choice"] == "fixed"
    lo, hi = d["ci"]["detection_rate"]
    assert lo <= d["detection_rate"] <= hi
    assert 0.0 <= d["detection_rate"] <= 1.0 and d["n_requests"] > 20
    assert d["false_per_min"] >= 0 and d["median_lead_time_s"] > 0
    rates = [row["detection_rate"] for row in block["sweep"]]
    assert rates == sorted(rates, reverse=True)  # a higher threshold never detects more
    assert (out / "online_tradeoff.png").stat().st_size > 1000
    assert (out / "online_sweep.tsv").is_file() and (out / "online_requests.tsv").is_file()


def test_evaluate_online_chooses_each_folds_threshold_and_draws_the_floors(tmp_path):
    out = tmp_path / "online"
    result = runner.invoke(app, ["evaluate-online", "synthetic", "--methods", "prefix-lr",
                                 "--mode", "window", "--subjects", "3", "--train-hop", "20",
                                 "--n-boot", "200", "--jobs", "1", "--out", str(out)])
    assert result.exit_code == 0, result.output
    online = json.loads((out / "results.json").read_text())["online"]
    block = online["methods"]["prefix-lr"]["window"]
    assert block["threshold_choice"] == "nested" and block["goal"]["max_false_per_min"] == 1
    for fold in block["folds"]:
        assert fold["held_out"] not in fold["selection"]["inner_subjects"]
        assert fold["threshold"] == fold["selection"]["inner"]["threshold"]
    assert block["at_default"]["median_startup_s"] == pytest.approx(19 / 20)  # W − 1 samples
    floors = {row["floor"]: row for row in online["floors"]}
    assert floors["onsets"]["detection_rate"] == 1.0 and floors["never"]["n_false"] == 0
    assert "floor: every 5 s" in result.output
    assert (out / "online_summary.tsv").read_text().count("\n") == 2
    assert (out / "online_tradeoff.png").stat().st_size > 1000


@pytest.mark.parametrize("args, message", [
    (["evaluate-online", "hri:nowhere", "--method", "prefix-lr"], "continuous recordings"),
    (["evaluate-online", "synthetic", "--mode", "sliding"], "--mode must be"),
])
def test_online_commands_reject_bad_input_with_one_line(args, message):
    result = runner.invoke(app, args)
    assert result.exit_code == 1 and message in result.output


def test_evaluate_online_refuses_a_non_empty_output_folder_without_force(tmp_path):
    """Before: a second run merged its results into the first run's folder."""
    out = tmp_path / "online"
    out.mkdir()
    (out / "results.json").write_text('{"online": {"methods": {"cttm": {}}}}')
    before = (out / "results.json").read_text()
    args = ["evaluate-online", "synthetic", "--method", "prefix-lr", "--subjects", "2",
            "--out", str(out), "--taus", "0.5,1.0", "--mode", "event", "--threshold", "0.5",
            "--n-boot", "200"]
    result = runner.invoke(app, args)
    assert result.exit_code == 1
    assert "already exists and is not empty; pass --force" in result.output
    assert (out / "results.json").read_text() == before and sorted(
        p.name for p in out.iterdir()) == ["results.json"]
    result = runner.invoke(app, [*args, "--force"])
    assert result.exit_code == 0, result.output
    methods = json.loads((out / "results.json").read_text())["online"]["methods"]
    # the earlier run's section is not merged in
    assert list(methods) == ["prefix-lr"] and list(methods["prefix-lr"]) == ["event"]


class _SignalReachedTheTest(Exception):
    pass


@pytest.mark.parametrize("signum", [signal.SIGTERM, signal.SIGINT], ids=["SIGTERM", "SIGINT"])
def test_a_signal_ends_live_cleanly_with_its_summary(pylsl_loopback, unique_name,
                                                     cttm_event_model, held_out_trial,
                                                     tmp_path, signum):
    """Before: SIGTERM ended `cttm live` with status 143 and no summary. The signal is sent
    to this process once rows flow; a handler of the test's own catches it should the
    command not handle it (so the test fails instead of ending pytest)."""
    model, spec = cttm_event_model
    path = save_streaming_model(model, spec, tmp_path / "live.cttm.npz")
    rec, ann = held_out_trial
    player = Replayer(streams_from_recording(rec, ann), speed=1.0)
    player.open()
    thread = threading.Thread(target=player.run, kwargs={"lead_in_s": 0.5})
    thread.start()

    def reached(_signum, _frame):
        raise _SignalReachedTheTest(signal.Signals(_signum).name)
    previous = signal.signal(signum, reached)
    timer = threading.Timer(3.0, os.kill, args=(os.getpid(), signum))
    timer.start()
    started = time.monotonic()
    try:
        result = runner.invoke(app, ["live", str(path), "--stream", "Epoc", "--stream",
                                     "Kinect", "--stream", "Myo", "--onset-stream",
                                     "cttm-events", "--duration", "30", "--plain",
                                     "--prefix", unique_name("cttm"), "--timeout", "5"])
    finally:
        timer.cancel()
        timer.join(timeout=5)
        signal.signal(signum, previous)
        player.stop()
        thread.join(timeout=5)
        player.close()
    took_s = time.monotonic() - started
    assert result.exception is None or isinstance(result.exception, SystemExit), \
        repr(result.exception)
    assert result.exit_code == 0, result.output
    assert took_s < 20, took_s  # ended by the signal, not by --duration
    assert f"stopped by {signal.Signals(signum).name}" in result.output
    assert "ended:" in result.output
    assert int(result.output.split("ended:")[1].split("rows")[0]) > 10
    assert signal.getsignal(signum) is previous  # the command restored the handler
