"""The live commands: `cttm train-live`, `cttm replay`, `cttm live`, `cttm evaluate-online`.

Argument parsing over `cttm.stream` (docs/architecture.md, "Streaming"); registered on
the shared app of `cttm.cli._common` when `cttm.cli` imports this module. The live view
is drawn here; everything it shows comes from `cttm.stream.live.LiveLoop`.
"""

from __future__ import annotations

import math
import signal
import threading
from pathlib import Path
from typing import Annotated, Any

import typer
from rich.console import Group
from rich.table import Table
from rich.text import Text

from cttm.cli._common import (
    app,
    clean_errors,
    console,
    err_console,
    output_path,
    parse_taus,
    progress_bar,
    renamed_option,
)
from cttm.config import MAX_EVENT_SAMPLES
from cttm.exceptions import ModelFileError, ModelOutputError
from cttm.models.registry import method_names, methods_help

__all__ = ["evaluate_online_command", "live_command", "replay_command", "train_live_command"]

_MODES = ("event", "window")
_SPARK = " ▁▂▃▄▅▆▇█"


SAVEABLE_HELP = methods_help(method_names(saveable=True)) + "."
SUBJECTS_HELP = "Old spelling: give the dataset as synthetic:N (N simulated subjects)."

# Options train-live and evaluate-online share, spelled and explained once.
EventTausOption = Annotated[str | None, typer.Option(
    "--taus", help="Event mode: τ with a readout each (default 0.1..1.0).")]
WindowOption = Annotated[int, typer.Option("--window", help="Window mode: W samples.")]
TrainHopOption = Annotated[int, typer.Option(
    "--train-hop", help="Window mode: samples between training windows.")]
MinSamplesOption = Annotated[int | None, typer.Option(
    "--min-samples", help="Event mode: no decision before n samples (default 2).")]
HoldoffOption = Annotated[float | None, typer.Option(
    "--holdoff-s", help="Window mode: refractory seconds after a decision (default 3).")]
RearmOption = Annotated[float | None, typer.Option(
    "--rearm-fraction", help="Window mode: re-arm when P(give) < this × threshold (default "
                             "0.5; < 0: no hysteresis).")]


def _first_subjects(subjects: int | None) -> int | None:
    """`--subjects N`, the old spelling of ``synthetic:N``, with a note saying so."""
    if subjects is not None:
        err_console.print(f"note: --subjects is now part of the dataset spec (synthetic:"
                          f"{subjects}); --subjects will be removed in the next release.",
                          highlight=False, soft_wrap=True)
    return subjects


def _estimator_factory(method: str, channel_names: Any, seed: int, taus: Any,
                       n_jobs: int = 1) -> Any:
    from cttm.experiment import make_estimator

    def make() -> Any:
        est = make_estimator(method, channel_names=channel_names, seed=seed, n_jobs=n_jobs)
        if taus is not None and "taus" in est.get_params(deep=False):
            est.set_params(taus=taus)
        return est

    return make


def _check_mode(mode: str) -> str:
    from cttm.exceptions import ConfigError

    if mode not in _MODES:
        raise ConfigError(f"--mode must be 'event' or 'window'. Got {mode!r}.")
    return mode


@app.command("train-live", rich_help_panel="Live")
@clean_errors
def train_live_command(
    dataset: Annotated[str, typer.Argument(help="'synthetic' or a dataset folder.")],
    out: Annotated[Path, typer.Option("--out", help="Streaming model file (*.cttm.npz).")],
    method: Annotated[str, typer.Option(help=SAVEABLE_HELP)] = "cttm",
    mode: Annotated[str, typer.Option(help="'event' (onsets given) or 'window'.")] = "event",
    subjects: Annotated[int | None, typer.Option(hidden=True, help=SUBJECTS_HELP)]
    = None,
    taus: EventTausOption = None,
    window: WindowOption = 20,
    hop: Annotated[int, typer.Option(help="Window mode: samples between windows live.")] = 1,
    train_hop: TrainHopOption = 5,
    threshold: Annotated[float | None, typer.Option(
        help="Give when P(give) >= this (default: chosen on held-out training subjects "
             "for --max-false-per-min).")] = None,
    max_false_per_min: Annotated[float, typer.Option(
        help="Operating goal of the chosen threshold: at most this many false gives per "
             "minute.")] = 1.0,
    min_samples: MinSamplesOption = None,
    holdoff_s: HoldoffOption = None,
    rearm_fraction: RearmOption = None,
    seed: Annotated[int, typer.Option(help="Random seed.")] = 0,
) -> None:
    """Fit a streaming model on every subject of a dataset and save it with its settings
    and its model card (also written as Markdown beside it; `cttm inspect` shows both).
    Unless --threshold is given, the threshold is chosen on out-of-sample runs of the
    training subjects (grouped inner folds) for --max-false-per-min and stored."""
    import numpy as np

    from cttm.deploy import fitted_card, write_card
    from cttm.stream.evaluate import fold_fitter, load_recordings, select_policy
    from cttm.stream.modelfile import save_streaming_model
    from cttm.stream.training import fit_event_model, fit_window_model
    from cttm.stream.trigger import OperatingGoal, mode_policy

    _check_mode(mode)
    name, recs, anns = load_recordings(dataset, seed=seed,
                                       n_subjects=_first_subjects(subjects))
    policy = mode_policy(mode, threshold=threshold, min_samples=min_samples,
                         holdoff_s=holdoff_s, rearm_fraction=rearm_fraction)
    make = _estimator_factory(method, recs[0].channel_names, seed, parse_taus(taus, None),
                              n_jobs=-1)
    if threshold is None:
        fit = fold_fitter(make, mode=mode, method=method, policy=policy,
                          window_samples=window, hop_samples=hop, train_hop_samples=train_hop)
        with err_console.status(f"choosing the threshold of {method} ({mode} mode) on "
                                "held-out training subjects"):
            policy, _ = select_policy(recs, anns, fit, policy,
                                      OperatingGoal(max_false_per_min=max_false_per_min))
    with err_console.status(f"fitting {method} ({mode} mode) on {name}"):
        if mode == "event":
            from cttm.data.segment import segment_many

            events, _ = segment_many(list(zip(recs, anns, strict=True)),
                                     max_samples=MAX_EVENT_SAMPLES)
            model, spec = fit_event_model(make(), list(events.X), events.y, events.groups,
                                          channel_names=events.channel_names,
                                          sample_rate_hz=events.sample_rate_hz,
                                          policy=policy, method=method)
            what = f"{len(events)} events"
            labels, longest = np.asarray(events.y), max(x.shape[0] for x in events.X)
        else:
            model, spec, windows = fit_window_model(
                make(), recs, anns, window_samples=window, hop_samples=hop,
                train_hop_samples=train_hop, policy=policy, method=method)
            what = f"{len(windows.X)} windows of {window} samples"
            labels, longest = windows.y, window
    subject_names = sorted({str(r.subject) for r in recs})
    card = fitted_card(model, method=method, seed=seed, channel_names=spec.channel_names,
                       sample_rate_hz=spec.sample_rate_hz, training_data={
                           "name": name, "source": "", "licence": "", "notes":
                           f"streaming model, {mode} mode: {what}",
                           "n_events": int(labels.size),
                           "counts": {"give": int(np.sum(labels == 1)),
                                      "keep": int(np.sum(labels == 0))},
                           "n_subjects": len(subject_names), "subjects": subject_names,
                           "longest_event_samples": int(longest)})
    path = save_streaming_model(model, spec, out, card=card)
    card_path = write_card(path)
    console.print(f"trained {method} ({mode} mode) on {what} of {name}; policy "
                  f"{spec.policy.describe()}; wrote {path} and {card_path}")


@app.command("replay", rich_help_panel="Live")
@clean_errors
def replay_command(
    source: Annotated[str, typer.Argument(help="An XDF file, 'synthetic' or a dataset "
                                               "folder.")],
    subject: Annotated[str | None, typer.Option(help="Dataset trial: subject (default: "
                                                     "the first).")] = None,
    trial: Annotated[str | None, typer.Option(help="Dataset trial: trial (default: the "
                                                   "first).")] = None,
    speed: Annotated[float, typer.Option(help="Playback rate (1 = real time).")] = 1.0,
    loop: Annotated[bool, typer.Option("--loop", help="Start again at the end.")] = False,
    duration: Annotated[float | None, typer.Option(help="Stop after this many seconds.")]
    = None,
    lead_in: Annotated[float, typer.Option(help="Seconds between opening the streams and "
                                                "the first sample.")] = 1.0,
    seed: Annotated[int, typer.Option(help="Seed when SOURCE is 'synthetic'.")] = 0,
    lan: Annotated[bool, typer.Option("--lan", help="Visible to other machines (default: "
                                                    "this machine only).")] = False,
    recording_time: Annotated[bool, typer.Option(
        "--recording-time", help="Stamp samples with the recording's timing at any --speed "
                                 "(future times when faster than real time) instead of the "
                                 "time they are pushed.")] = False,
) -> None:
    """Play a recording (XDF file or dataset trial) as live LSL streams with its timing.

    Samples are stamped with the LSL time they are pushed: at --speed 4 a 20 Hz stream is
    announced and stamped as 80 Hz. Gaps in a stream (no samples for more than two periods)
    are announced before playing."""
    from cttm.stream.lsl import configure_lsl
    from cttm.stream.replay import (
        Replayer,
        gaps,
        load_trial,
        streams_from_recording,
        streams_from_xdf,
    )

    configure_lsl(loopback=not lan)
    if source.lower().endswith(".xdf"):
        streams = streams_from_xdf(source)
        what = source
    else:
        rec, ann = load_trial(source, subject=subject, trial=trial, seed=seed)
        streams = streams_from_recording(rec, ann)
        what = f"{source} subject {rec.subject} trial {rec.trial} ({rec.duration_s:.1f} s)"
    stamps = "recording" if recording_time else "replay"
    factor = speed if stamps == "replay" else 1.0
    table = Table(title=f"replaying {what} at {speed:g}×" + (", looping" if loop else "")
                  + ("" if speed == 1 else f", stamped at {stamps} time"))
    for col in ("stream", "type", "channels", "rate", "samples", "gaps"):
        table.add_column(col)
    found = {s.name: gaps(s) for s in streams}
    for s in streams:
        rate = (f"{s.nominal_srate_hz * factor:g} Hz" if s.nominal_srate_hz else "irregular")
        table.add_row(s.name, s.type, str(len(s.channel_labels)), rate, str(s.times_s.size),
                      str(len(found[s.name])) if not s.is_marker else "—")
    console.print(table)
    first = min(float(s.times_s[0]) for s in streams)
    for name, where in found.items():
        for start_s, length_s in where:
            console.print(f"gap: '{name}' has no samples for {length_s:.3f} s after "
                          f"{start_s - first:.3f} s (recording time from the start)")
    player = Replayer(streams, speed=speed, loop=loop, stamps=stamps)
    try:
        player.open()
        n = player.run(duration_s=duration, lead_in_s=lead_in)
    except KeyboardInterrupt:
        n = player.n_pushed
    finally:
        player.close()
    console.print(f"pushed {n} samples")


def _sparkline(values: list[float]) -> str:
    out = []
    for p in values:
        out.append("·" if not math.isfinite(p) else _SPARK[min(8, max(0, round(p * 8)))])
    return "".join(out)


def _live_view(loop: Any) -> Group:
    spec = loop.spec
    t0 = loop.first_row_time if math.isfinite(loop.first_row_time) else 0.0

    def rel(t: float) -> str:
        return f"{t - t0:.2f}" if math.isfinite(t) else "—"

    streams = Table(title="streams", expand=False)
    for col in ("stream", "status", "samples", "NaN/inf", "clock jumps", "last t (s)"):
        streams.add_column(col)
    for inlet in loop.inlets:
        h = inlet.health
        style = "green" if h.status == "ok" else "yellow"
        streams.add_row(h.name, f"[{style}]{h.status}[/]", str(h.n_samples),
                        str(h.n_nonfinite), str(h.n_clock_jumps), rel(h.last_timestamp))
    if loop.markers is not None:
        h = loop.markers.health
        streams.add_row(h.name, h.status, str(h.n_samples), "—", "—", rel(h.last_timestamp))
    recent = [p for _, p in list(loop.recent_p)[-60:]]
    last = next((p for p in reversed(recent) if math.isfinite(p)), math.nan)
    p_line = Text(f"P(give) {last:5.2f}  " if math.isfinite(last) else "P(give)   —   ")
    p_line.append(_sparkline(recent), style="cyan")
    p_line.append(f"   threshold {spec.policy.threshold:g}  (last 3 s, · = no prediction)")
    decisions = Table(title="decisions (latest first)")
    for col in ("t (s)", "decision", "P(give)", "samples since onset"):
        decisions.add_column(col)
    for d in list(loop.decisions)[-6:][::-1]:
        decisions.add_row(rel(d.time_s), d.marker().split()[0], f"{d.p_give:.2f}",
                          str(d.n_samples))
    status = Text(f"{spec.method or 'model'} · {spec.mode} mode · t {rel(loop.last_row_time)} s"
                  f" · rows {loop.n_rows} "
                  f"(invalid {loop.n_invalid_rows}) · decisions {loop.n_decisions} · "
                  f"{loop.predictor.status}")
    notes = Text("\n".join(list(loop.notes)[-4:]), style="dim")
    return Group(status, p_line, streams, decisions, notes)


_LIVE_DEFAULTS: dict[str, Any] = {
    "onset_stream": None, "duration": None, "timeout": 10.0, "prefix": "cttm",
    "marker_wait_ms": 10.0, "plain": False, "lan": False, "threshold": None,
    "min_samples": None, "holdoff_s": None, "log": None, "status": True, "warm_up": True,
}


def _live_settings(config: Path | None, flags: dict[str, Any]) -> dict[str, Any]:
    """The command's settings: the defaults, then the --config file, then the flags given."""
    from cttm.stream.live import read_live_config

    settings = dict(_LIVE_DEFAULTS, model=None, stream=None)
    if config is not None:
        settings.update(read_live_config(config))
    settings.update({k: v for k, v in flags.items() if v is not None})
    return settings


def _live_policy(spec: Any, settings: dict[str, Any]) -> Any:
    """The model's trigger policy with any threshold, min_samples, holdoff_s given."""
    from cttm.stream.predictor import TriggerPolicy

    given = {k: settings[k] for k in ("threshold", "min_samples", "holdoff_s")
             if settings[k] is not None}
    if not given:
        return spec
    if "threshold" in given:  # the stored choice no longer describes the threshold
        given["selection"] = None
    return spec.with_policy(TriggerPolicy(**{**spec.policy.to_dict(), **given}))


@app.command("live", rich_help_panel="Live")
@clean_errors
def live_command(
    model_path: Annotated[Path | None, typer.Argument(
        help="Streaming model file (cttm train-live); or 'model' in --config.")] = None,
    stream: Annotated[list[str] | None, typer.Option(
        "--stream", help="Sensor stream name or type (repeat for each).")] = None,
    config: Annotated[Path | None, typer.Option(
        "--config", help="A TOML file of these settings (keys as the flags: stream, "
                         "onset_stream, threshold, log, ...); flags override it.")] = None,
    onset_stream: Annotated[str | None, typer.Option(
        "--onset-stream", help="Markers stream with event onsets (event mode).")] = None,
    duration: Annotated[float | None, typer.Option(help="Stop after this many seconds.")]
    = None,
    timeout: Annotated[float | None, typer.Option(help="Seconds to wait for each stream "
                                                       "(default: 10).")] = None,
    prefix: Annotated[str | None, typer.Option(help="Outlet name prefix (default: cttm).")]
    = None,
    marker_wait_ms: Annotated[float | None, typer.Option(
        help="Event mode: how long a sample waits for a marker sent with it (default: "
             "10).")] = None,
    threshold: Annotated[float | None, typer.Option(
        help="Give when P(give) >= this (default: the model's).")] = None,
    min_samples: Annotated[int | None, typer.Option(
        help="Event mode: no decision before n samples (default: the model's).")] = None,
    holdoff_s: Annotated[float | None, typer.Option(
        help="Window mode: seconds between decisions (default: the model's).")] = None,
    log: Annotated[Path | None, typer.Option(
        "--log", help="Append every decision to this TSV file (time_s, label, p_give, "
                      "n_samples, onset_s).")] = None,
    status: Annotated[bool | None, typer.Option(
        "--status/--no-status", help="Publish '<prefix>-status' (JSON, 1 Hz) (default: "
                                     "on).")] = None,
    warm: Annotated[bool | None, typer.Option(
        "--warm-up/--no-warm-up", help="Run the model once before opening the streams "
                                       "(default: on).")] = None,
    plain: Annotated[bool | None, typer.Option(
        "--plain/--view", help="One line per decision and per stream event instead of the "
                               "live view.")] = None,
    lan: Annotated[bool | None, typer.Option(
        "--lan/--loopback", help="Use streams of other machines (default: this machine "
                                 "only).")] = None,
) -> None:
    """Predict live from LSL streams: P(give), decisions and stream health; Ctrl-C or SIGTERM
    ends it (streams closed, summary printed, exit status 0)."""
    from rich.live import Live

    from cttm.exceptions import ConfigError
    from cttm.stream.live import LiveLoop
    from cttm.stream.modelfile import load_streaming_model

    settings = _live_settings(config, {
        "model": None if model_path is None else str(model_path), "stream": stream,
        "onset_stream": onset_stream, "duration": duration, "timeout": timeout,
        "prefix": prefix, "marker_wait_ms": marker_wait_ms, "threshold": threshold,
        "min_samples": min_samples, "holdoff_s": holdoff_s,
        "log": None if log is None else str(log), "status": status, "warm_up": warm,
        "plain": plain, "lan": lan})
    if settings["model"] is None:
        raise ConfigError("Name the streaming model file (MODEL_PATH, or 'model' in "
                          "--config).")
    if not settings["stream"]:
        raise ConfigError("Name at least one sensor stream (--stream, or 'stream' in "
                          "--config).")
    model_file = Path(settings["model"])
    model, spec, sha = load_streaming_model(model_file)
    spec = _live_policy(spec, settings)
    prefix = settings["prefix"]
    with err_console.status("warming up the model, resolving streams"):
        loop = LiveLoop(model, spec, sha, settings["stream"],
                        onset_stream=settings["onset_stream"],
                        timeout_s=float(settings["timeout"]), loopback=not settings["lan"],
                        prefix=prefix, marker_delay_s=float(settings["marker_wait_ms"]) / 1e3,
                        decision_log=settings["log"], status=settings["status"],
                        warm=settings["warm_up"])
    outlets = f"'{prefix}-decisions', '{prefix}-probability'" + (
        f" and '{prefix}-status'" if settings["status"] else "")
    warm_text = (f"; warm-up {loop.warm_up_s * 1e3:.0f} ms"
                 if math.isfinite(loop.warm_up_s) else "")
    console.print(f"model {model_file.name} (sha256 {sha[:12]}…), {spec.method} "
                  f"{spec.mode} mode, policy {spec.policy.describe()}{warm_text}; "
                  f"publishing {outlets}"
                  + (f"; logging decisions to {settings['log']}" if settings["log"] else ""))
    stopped_by: list[str] = []
    previous = _stop_on_signals(loop, stopped_by)
    try:
        if settings["plain"]:
            seen = 0
            ended = 0
            noted = 0

            def tick(lp: Any) -> None:
                nonlocal seen, ended, noted
                new = min(lp.n_decisions - seen, len(lp.decisions))
                fresh = list(lp.decisions)[len(lp.decisions) - new:]
                new = min(lp.n_event_ends - ended, len(lp.event_ends))
                fresh += list(lp.event_ends)[len(lp.event_ends) - new:]
                for d in sorted(fresh, key=lambda d: d.time_s):
                    console.print(f"{d.time_s:.3f} {d.marker()}", highlight=False)
                seen, ended = lp.n_decisions, lp.n_event_ends
                for number, note in list(lp.note_log):
                    if number > noted:
                        console.print(f"[dim]{note}[/]")
                noted = lp.n_notes

            loop.run(duration_s=settings["duration"], on_tick=tick)
            tick(loop)
        else:
            with Live(_live_view(loop), console=console, refresh_per_second=4,
                      transient=False) as view:
                loop.run(duration_s=settings["duration"],
                         on_tick=lambda lp: view.update(_live_view(lp)))
                view.update(_live_view(loop))
    except KeyboardInterrupt:
        pass
    except ModelOutputError as exc:
        raise ModelFileError(f"{model_file}: {exc}") from None
    finally:
        for signum, handler in previous.items():
            signal.signal(signum, handler)
        loop.close()
    if stopped_by:
        console.print(f"stopped by {stopped_by[0]}")
    lat = sorted(loop.latencies_s)  # the last LATENCY_HISTORY predicted rows
    p99 = lat[min(len(lat) - 1, int(0.99 * len(lat)))] * 1e3 if lat else math.nan
    first = (f"; first prediction {loop.first_latency_s * 1e3:.1f} ms" if lat else "")
    console.print(f"ended: {loop.n_rows} rows, {loop.n_invalid_rows} invalid, "
                  f"{loop.n_decisions} decisions; p99 row-to-push {p99:.1f} ms{first}")


def _stop_on_signals(loop: Any, stopped_by: list[str]) -> dict[int, Any]:
    """Make SIGTERM (a service manager's stop) and SIGINT (Ctrl-C) end the loop after its
    current poll, so the command closes its streams and prints its summary (exit 0).

    Returns the handlers replaced, to restore. Signals reach only the main thread; where
    the command runs in another one, nothing is installed.
    """
    if threading.current_thread() is not threading.main_thread():
        return {}

    def stop(signum: int, _frame: Any) -> None:
        stopped_by.append(signal.Signals(signum).name)
        loop.stop()
    return {signum: signal.signal(signum, stop) for signum in (signal.SIGTERM, signal.SIGINT)}


@app.command("evaluate-online", rich_help_panel="Evaluate")
@clean_errors
def evaluate_online_command(
    dataset: Annotated[str, typer.Argument(help="'synthetic' or a dataset folder.")],
    methods: Annotated[str | None, typer.Option(
        "--methods", help="Comma-separated methods (default: cttm).")] = None,
    method: Annotated[str | None, typer.Option("--method", hidden=True)] = None,
    mode: Annotated[str, typer.Option(help="Comma-separated modes: 'window' (continuous, no "
                                           "onsets) and/or 'event' (annotated onsets).")]
    = "window,event",
    out: Annotated[Path, typer.Option("--out", help="Output folder.")]
    = Path("runs/online"),
    subjects: Annotated[int | None, typer.Option(hidden=True, help=SUBJECTS_HELP)]
    = None,
    taus: EventTausOption = None,
    window: WindowOption = 20,
    hop: Annotated[int, typer.Option(help="Window mode: samples between windows.")] = 1,
    train_hop: TrainHopOption = 5,
    threshold: Annotated[float | None, typer.Option(
        help="A fixed threshold for every fold (default: each fold's is chosen on its "
             "training subjects for --max-false-per-min).")] = None,
    max_false_per_min: Annotated[float, typer.Option(
        help="Operating goal of the chosen threshold: at most this many false gives per "
             "minute on held-out training subjects.")] = 1.0,
    min_samples: MinSamplesOption = None,
    holdoff_s: HoldoffOption = None,
    rearm_fraction: RearmOption = None,
    n_boot: Annotated[int, typer.Option(help="Subject-bootstrap replicates.")] = 2000,
    n_jobs: Annotated[int, typer.Option("--n-jobs", help="Threads of each fit and trace (-1: "
                                                         "all cores).")] = -1,
    fold_jobs: Annotated[int, typer.Option(
        "--fold-jobs", help="Outer folds in parallel (worker processes, each holding its "
                            "fold's data and model: mind the memory); 1: one after another.")]
    = 1,
    jobs: Annotated[int | None, typer.Option("--jobs", hidden=True,
                                             help="Old spelling of --n-jobs.")] = None,
    seed: Annotated[int, typer.Option(help="Random seed.")] = 0,
    force: Annotated[bool, typer.Option("--force", help="Write even if the output exists "
                                                        "(files of the same name are "
                                                        "replaced).")] = False,
    resume: Annotated[bool, typer.Option(
        "--resume", help="Go on with a stopped run of the same --out: folds already in "
                         "its folds/ folder (same data and settings) are reused, the rest "
                         "are run.")] = False,
) -> None:
    """Leave-one-subject-out streaming evaluation: detection, lead time, false decisions,
    start-up, with subject-bootstrap intervals, beside the floors that need no model.

    Each outer fold's result is kept in OUT/folds/ as it ends, so a long run that is
    stopped goes on with --resume."""
    from cttm.stream.evaluate import evaluate_online, load_recordings, write_online
    from cttm.stream.trigger import OperatingGoal, floor_points, mode_policy

    modes = [_check_mode(m.strip()) for m in mode.split(",") if m.strip()]
    jobs = renamed_option(n_jobs, jobs, new="--n-jobs", old="--jobs", default=-1)
    tau_values = parse_taus(taus, None)
    output_path(out, force=force or resume)
    name, recs, anns = load_recordings(dataset, seed=seed,
                                       n_subjects=_first_subjects(subjects))
    goal = None if threshold is not None else OperatingGoal(
        max_false_per_min=max_false_per_min)
    results: dict[str, dict[str, Any]] = {}
    names = [m.strip() for m in (methods or method or "cttm").split(",") if m.strip()]
    with progress_bar() as bar:
        for m in names:
            for md in modes:
                policy = mode_policy(md, threshold=threshold, min_samples=min_samples,
                                     holdoff_s=holdoff_s, rearm_fraction=rearm_fraction)
                task = bar.add_task(f"{m} ({md}): folds", total=len({r.subject for r in recs}))
                results.setdefault(m, {})[md] = evaluate_online(
                    recs, anns, _estimator_factory(m, recs[0].channel_names, seed,
                                                   tau_values, n_jobs=jobs),
                    mode=md, method=m, policy=policy, goal=goal, window_samples=window,
                    hop_samples=hop, train_hop_samples=train_hop, n_boot=n_boot, seed=seed,
                    n_jobs=fold_jobs, fold_dir=out / "folds", resume=resume,
                    progress=lambda d, t, task=task: bar.update(task, completed=d, total=t))
    floors = floor_points(recs, anns)
    paths = write_online(results, out, dataset=name, seed=seed, floors=floors)
    how = (f"threshold {threshold:g}" if threshold is not None else
           f"threshold chosen per fold for ≤ {max_false_per_min:g} false / min")
    table = Table(title=f"online, leave one subject out ({how}) — {name}")
    for col in ("method", "mode", "requests", "detected [95 % CI]", "median lead s [CI]",
                "false / min [CI]", "start-up s", "seconds"):
        table.add_column(col, justify="right")
    for m, by_mode in results.items():
        for md, block in by_mode.items():
            d, ci = block["at_default"], block["at_default"]["ci"]
            table.add_row(m, md, str(d["n_requests"]),
                          _with_ci(d["detection_rate"], ci["detection_rate"]),
                          _with_ci(d["median_lead_time_s"], ci["median_lead_time_s"]),
                          _with_ci(d["false_per_min"], ci["false_per_min"]),
                          f"{d['median_startup_s']:.2f}", f"{block['seconds']:.0f}")
    for row in floors:
        table.add_row(f"floor: {row['floor']}", "—", str(row["n_requests"]),
                      f"{row['detection_rate']:.3f}", f"{row['median_lead_time_s']:.2f}",
                      f"{row['false_per_min']:.2f}", "—", "—")
    console.print(table)
    for m, by_mode in results.items():
        for md, block in by_mode.items():
            if block["folds_reused"]:
                console.print(f"{m} ({md}): {block['folds_reused']} of {block['n_folds']} "
                              f"folds read back from {out / 'folds'}; the folds' compute "
                              f"{block['fold_seconds']:.0f} s", highlight=False,
                              soft_wrap=True)
    console.print("wrote " + ", ".join(str(p) for p in paths.values()))


def _with_ci(value: float, ci: Any) -> str:
    lo, hi = ci
    if not math.isfinite(value):
        return "—"
    if not (math.isfinite(lo) and math.isfinite(hi)):
        return f"{value:.3g}"
    return f"{value:.3g} [{lo:.3g}, {hi:.3g}]"
