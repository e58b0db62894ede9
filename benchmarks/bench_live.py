"""Latency and CPU share of live prediction, without LSL and through LSL on loopback.

Workload: a streaming model (event mode with its τ(n) schedule, or ``--mode window`` with
W = 20; CTTM with 10 encodings = 10 networks, and prefix-lr) trained on 3 simulated
subjects × 2 trials, run on a held-out simulated trial at 20 Hz.

- without LSL: the recording fed to `StreamingPredictor.step` sample by sample (onsets
  from the annotations); latency = one step (sample in → P(give) and decision ready);
  CPU share at 20 Hz = CPU time of all steps / the recording's duration;
- through LSL: the trial replayed in real time by a child process (`cttm.stream.replay`,
  loopback, its own session id), the live loop (`cttm.stream.live.LiveLoop`) in this
  process. Latency per predicted row: "processing" = row complete on the grid → P(give)
  and any decision pushed; "end to end" = the row's sample timestamp (stamped when the
  replayer pushed it) → pushed, which adds transport, polling and the event mode's marker
  wait (`marker_delay_s`, the time a marker sent with its first sample gets to arrive).
  CPU share = this process's CPU time / wall time while running (polling included).

In event mode CTTM and CTTM+ extend the previous prefix's state by each sample
(`CTTMClassifier.start_prefix`, `CTTMPlusClassifier.start_prefix`); ``--whole-prefix``
also times the same model predicting the whole prefix at every sample, as before that
path existed. The 1-minute load average is printed before and after: on a shared machine
it says how far the numbers can be trusted.

Targets: p99 ≤ 5 ms per sample, CPU ≤ 10 % of one core at 20 Hz.

``--soak`` is the endurance run instead (`live_soak`, whose docstring states every rule):
``--soak-minutes`` (60) of simulated streams with faults injected in every
``--soak-cycle-minutes`` (10), replayed ``--speed`` (10) times faster than real time
through the live loop in window mode (W = 20, hop 1; prefix-lr by default); it prints the
checks (decisions against the offline streaming evaluation, stale decisions, the grid),
the resident memory's slope, latency and CPU share, and exits with status 1 when a check
fails. ``--soak-figure FILE`` also draws resident memory against stream time.

    python benchmarks/bench_live.py [--seconds 30] [--methods cttm,prefix-lr] [--no-lsl]
                                    [--whole-prefix] [--cache DIR] [--json]
    python benchmarks/bench_live.py --soak [--soak-minutes 60] [--speed 10]
                                    [--methods prefix-lr] [--soak-figure FILE] [--json]
"""

from __future__ import annotations

import argparse
import json
import multiprocessing as mp
import os
import platform
import resource
import sys
import time
import uuid
from typing import Any

import numpy as np

from cttm.data.segment import Annotations, Recording, segment_many
from cttm.data.synthetic import SimulatorConfig, simulate
from cttm.stream.online import event_windows
from cttm.stream.predictor import StreamingPredictor, TriggerPolicy
from cttm.stream.training import fit_event_model, fit_window_model


def _cpu_s() -> float:
    r = resource.getrusage(resource.RUSAGE_SELF)
    return r.ru_utime + r.ru_stime


def _pct(values: list[float]) -> dict[str, float]:
    if not values:
        return {"p50_ms": float("nan"), "p99_ms": float("nan"), "n": 0}
    arr = np.asarray(values) * 1e3
    return {"p50_ms": float(np.percentile(arr, 50)), "p99_ms": float(np.percentile(arr, 99)),
            "max_ms": float(arr.max()), "n": int(arr.size)}


def _data(seconds: float) -> tuple[list, tuple[Recording, Annotations]]:
    ds = simulate(SimulatorConfig(n_subjects=4, n_trials=2), seed=0)
    train = [(r, a) for r, a in zip(ds.recordings, ds.annotations, strict=True)
             if r.subject != "P04"]
    rec, ann = next((r, a) for r, a in zip(ds.recordings, ds.annotations, strict=True)
                    if r.subject == "P04")
    n = min(rec.n_samples, round(seconds * rec.sample_rate_hz))
    short = Recording(signals=rec.signals[:n], channel_names=rec.channel_names,
                      sample_rate_hz=rec.sample_rate_hz, subject=rec.subject, trial=rec.trial)
    keep = ann.onset_s + ann.duration_s <= n / rec.sample_rate_hz
    ann = Annotations(onset_s=ann.onset_s[keep], duration_s=ann.duration_s[keep],
                      label=ann.label[keep], source=ann.source)
    return train, (short, ann)


def _n_encodings(model: Any) -> int:
    """Encodings the model reads (CTTM+: those of its first front end)."""
    extractor = getattr(model, "feature_extractor_", None)
    if extractor is None and getattr(model, "fronts_", None):
        extractor = model.fronts_[0].extractor
    return len(getattr(extractor, "selected_names_", []) or [])


def _model(method: str, train: list, mode: str) -> tuple[Any, Any]:
    from cttm.experiment import make_estimator

    events, _ = segment_many(train, max_samples=39)
    est = make_estimator(method, channel_names=events.channel_names, seed=0, n_jobs=1)
    if mode == "window":
        model, spec, _ = fit_window_model(est, [r for r, _ in train], [a for _, a in train],
                                          window_samples=20, hop_samples=1,
                                          train_hop_samples=10, method=method)
        return model, spec
    return fit_event_model(est, list(events.X), events.y, events.groups,
                           channel_names=events.channel_names, sample_rate_hz=20.0,
                           policy=TriggerPolicy(), method=method)


def _cached_model(method: str, train: list, mode: str, cache: str | None) -> tuple[Any, Any]:
    """`_model`, or the model a previous run saved in `cache` (the same data and seed)."""
    if cache is None:
        return _model(method, train, mode)
    from pathlib import Path

    from cttm.stream.modelfile import load_streaming_model, save_streaming_model

    path = Path(cache) / f"{method}-{mode}.cttm.npz"
    if path.exists():
        model, spec, _ = load_streaming_model(path)
        return model, spec
    model, spec = _model(method, train, mode)
    path.parent.mkdir(parents=True, exist_ok=True)
    save_streaming_model(model, spec, path)
    return model, spec


def bench_without_lsl(model: Any, spec: Any, rec: Recording, ann: Annotations, *,
                      incremental: bool = True) -> dict:
    pred = StreamingPredictor(model, spec, incremental=incremental)
    windows = event_windows(rec, ann) if spec.mode == "event" else []
    starts = {ev.start: ev.onset_s for ev in windows}
    ends = {ev.stop: ev.end_s for ev in windows}
    times = rec.times_s
    lat, predicted = [], []
    cpu0 = _cpu_s()
    for i in range(rec.n_samples):
        if i in ends:
            pred.end(ends[i])
        if i in starts:
            pred.onset(starts[i])
        t0 = time.perf_counter()
        p, _ = pred.step(rec.signals[i], float(times[i]))
        lat.append(time.perf_counter() - t0)
        predicted.append(np.isfinite(p))
    cpu = _cpu_s() - cpu0
    lat_arr = np.asarray(lat)
    return {"all_samples": _pct(lat), "predicted_samples": _pct(list(lat_arr[predicted])),
            "cpu_share_at_20hz": cpu / rec.duration_s, "n_samples": rec.n_samples}


def _replay_child(session: str, seconds: float, ready: Any) -> None:
    from cttm.stream.lsl import configure_lsl
    from cttm.stream.replay import Replayer, streams_from_recording

    configure_lsl(loopback=True, session_id=session)
    _, (rec, ann) = _data(seconds)
    player = Replayer(streams_from_recording(rec, ann), speed=1.0)
    player.open()
    ready.set()
    player.run(lead_in_s=1.5)
    time.sleep(0.5)
    player.close()


def bench_with_lsl(model: Any, spec: Any, seconds: float, session: str) -> dict:
    from cttm.stream.live import LiveLoop

    ctx = mp.get_context("spawn")
    ready = ctx.Event()
    child = ctx.Process(target=_replay_child, args=(session, seconds, ready))
    child.start()
    try:
        if not ready.wait(120):
            raise RuntimeError("the replay process did not start")
        loop = LiveLoop(model, spec, "bench", ["Epoc", "Kinect", "Myo"],
                        onset_stream="cttm-events" if spec.mode == "event" else None,
                        timeout_s=10.0,
                        prefix=f"bench-{uuid.uuid4().hex[:6]}")
        try:
            cpu0, wall0 = _cpu_s(), time.monotonic()
            loop.run(duration_s=seconds + 2.0)
            cpu, wall = _cpu_s() - cpu0, time.monotonic() - wall0
        finally:
            loop.close()
    finally:
        child.join(timeout=30)
        if child.is_alive():
            child.terminate()
    return {"processing": _pct(loop.latencies_s), "end_to_end": _pct(loop.end_to_end_s),
            "cpu_share": cpu / wall, "rows": loop.n_rows, "invalid_rows": loop.n_invalid_rows,
            "decisions": loop.n_decisions, "marker_delay_ms": loop.marker_delay_s * 1e3}


def _soak_table(result: dict) -> None:
    """The soak's figures and checks as a table."""
    from rich.console import Console
    from rich.table import Table

    r, d, rss, lat = (result["rows"], result["decisions"], result["rss_mib"],
                      result["latency_row_to_push"])
    e = result["decisions_on_received_rows"]
    table = Table(title=f"soak: {result['method']} window {result['window_samples']}, "
                        f"{result['duration_s'] / 60:g} min of streams at "
                        f"{result['speed']:g}× ({result['wall_s']:.0f} s wall)")
    table.add_column("what")
    table.add_column("figure", justify="right")
    rows = [
        ("grid rows seen / expected", f"{r['seen']} / {r['expected']}"),
        ("rows missing, unexpected, repeated", f"{r['missing']}, {r['unexpected']}, "
                                               f"{r['repeated']}"),
        ("rows with other values", str(r["values_differ"])),
        ("rows flagged otherwise than the rule", str(r["validity_differs"])),
        ("rows invalid (of them in rate margins)", f"{r['invalid']} "
                                                   f"({r['invalid_in_rate_margins']})"),
        ("predictor resets misplaced", str(r["resets_misplaced"])),
        ("decisions live / offline (the recording)", f"{d['live']} / {d['offline']}"),
        ("  only live, only offline, differing",
         f"{d['only_live']}, {d['only_offline']}, {d['differ']}"),
        ("  max |ΔP(give)| of matched decisions", f"{d['max_abs_dp']:.3g}"),
        ("decisions offline on the rows as received", str(e["offline"])),
        ("  only live, only offline, differing",
         f"{e['only_live']}, {e['only_offline']}, {e['differ']}"),
        ("decision markers read back (differing)", f"{d['received_on_lsl']} "
                                                   f"({d['lsl_markers_differ']})"),
        ("decisions from stale data", str(result["stale_decisions"])),
        ("decisions overlapping a rate change", str(
            result["decisions_overlapping_rate_change"])),
        ("RSS start / end / max (MiB)", f"{rss['start']:.1f} / {rss['end']:.1f} / "
                                        f"{rss['max']:.1f}"),
        (f"RSS slope, MiB per stream hour (from {rss['slope_from_stream_s'] / 60:.1f} min)",
         f"{rss['slope_per_stream_hour']:+.3f} (bound {rss['bound_per_stream_hour']:g})"),
        ("RSS slope, MiB per stream hour (whole run)",
         f"{rss['slope_per_stream_hour_whole_run']:+.3f}"),
        ("row-to-push latency p50 / p99 / max (ms)",
         f"{lat['p50_ms']:.2f} / {lat['p99_ms']:.2f} / {lat['max_ms']:.1f}"),
        ("longest pause of the loop / inlet buffer (ms of wall time)",
         f"{result['longest_stall_ms']:.0f} / {result['inlet_buffer_wall_ms']:.0f}"),
        ("CPU share: loop / replay (of one core)",
         f"{100 * result['cpu_share_loop']:.1f} % / {100 * result['cpu_share_replay']:.1f} %"),
        ("speed asked / achieved", f"{result['speed']:g}× / {result['achieved_speed']:.1f}×"),
        ("load average (1 min) before / after",
         f"{result['load_average_1min']['before']:.2f} / "
         f"{result['load_average_1min']['after']:.2f}"),
    ]
    rep, want = result["notes"]["reported"], result["notes"]["expected_at_least"]
    rows += [(f"notes: {kind}", f"{rep[kind]} (≥ {want[kind]})" if kind != "clock back"
              else f"{rep[kind]} (0)") for kind in want]
    for what, figure in rows:
        table.add_row(what, figure)
    console = Console()
    console.print(table)
    console.print(f"{len(result['faults'])} faults injected:")
    for line in result["faults"]:
        console.print("  " + line)
    console.print("PASS" if not result["failures"] else
                  "FAIL: " + "; ".join(result["failures"]))


def _soak_figure(results: dict, path: str) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(7, 3.5))
    for method, result in results.items():
        trace = np.asarray(result["rss_trace"])
        if trace.size:
            ax.plot(trace[:, 0] * 60.0, trace[:, 1],
                    label=f"{method}: slope {result['rss_mib']['slope_per_stream_hour']:+.2f}"
                          " MiB/h")
    ax.set_xlabel("stream time (min)")
    ax.set_ylabel("resident memory (MiB)")
    ax.legend()
    fig.tight_layout()
    fig.savefig(path, dpi=120)


def soak_main(args: argparse.Namespace) -> int:
    """The endurance run (`live_soak`); 1 when a check failed."""
    import live_soak
    from rich.progress import Progress

    live_soak.session_id()  # loopback liblsl, before any LSL call
    train, _ = _data(args.seconds)
    results = {}
    speeds = [float(v) for v in str(args.speed).split(",") if v.strip()]
    for method in [m.strip() for m in args.methods.split(",") if m.strip()]:
        model, spec = _cached_model(method, train, "window", args.cache)
        for speed in speeds:
            with Progress(transient=True, disable=args.json) as bar:
                task = bar.add_task(f"soak {method} at {speed:g}×",
                                    total=args.soak_minutes * 60.0)
                result = live_soak.run_soak(
                    model, spec, duration_s=args.soak_minutes * 60.0,
                    cycle_s=args.soak_cycle_minutes * 60.0, speed=speed,
                    progress=lambda done, total, t=task: bar.update(t, completed=done))
            results[method if len(speeds) == 1 else f"{method}@{speed:g}"] = result
            if not args.json:
                _soak_table(result)
    if args.soak_figure:
        _soak_figure(results, args.soak_figure)
    if args.json:
        print(json.dumps({"machine": f"{platform.machine()}, {os.cpu_count()} cores",
                          "soak": results}, indent=2))
    return 1 if any(r["failures"] for r in results.values()) else 0


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=30.0)
    parser.add_argument("--methods", default=None,
                        help="default: cttm,prefix-lr (prefix-lr with --soak)")
    parser.add_argument("--soak", action="store_true",
                        help="the endurance run instead of the latency benchmark")
    parser.add_argument("--soak-minutes", type=float, default=60.0)
    parser.add_argument("--soak-cycle-minutes", type=float, default=10.0,
                        help="every fault is injected once per cycle (at least 3 min)")
    parser.add_argument("--speed", default="10",
                        help="replay speed of the soak (× real time); several, comma-separated, "
                             "run one soak each")
    parser.add_argument("--soak-figure", default=None,
                        help="draw resident memory against stream time into this file")
    parser.add_argument("--mode", choices=("event", "window"), default="event")
    parser.add_argument("--no-lsl", action="store_true")
    parser.add_argument("--cache", default=None,
                        help="folder of fitted streaming models: each is fitted once, "
                             "saved there and loaded on later runs")
    parser.add_argument("--whole-prefix", action="store_true",
                        help="also time predicting the whole prefix at every sample")
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args()
    if args.soak:
        args.methods = args.methods or "prefix-lr"
        sys.exit(soak_main(args))
    args.methods = args.methods or "cttm,prefix-lr"
    session = f"bench-{uuid.uuid4().hex[:8]}"
    from cttm.stream.lsl import configure_lsl

    configure_lsl(loopback=True, session_id=session)
    train, (rec, ann) = _data(args.seconds)
    out: dict[str, Any] = {"machine": f"{platform.machine()}, {os.cpu_count()} cores",
                           "load_average_1min": os.getloadavg()[0], "mode": args.mode,
                           "seconds": args.seconds, "sample_rate_hz": 20.0, "methods": {}}
    for method in [m.strip() for m in args.methods.split(",") if m.strip()]:
        t0 = time.perf_counter()
        model, spec = _cached_model(method, train, args.mode, args.cache)
        fit_s = time.perf_counter() - t0
        bench_without_lsl(model, spec, rec, ann)  # warm-up (numba compilation, caches)
        block = {"fit_s": fit_s,
                 "mode": spec.mode,
                 "n_encodings": _n_encodings(model),
                 "without_lsl": bench_without_lsl(model, spec, rec, ann)}
        if args.whole_prefix and hasattr(model, "start_prefix") and spec.mode == "event":
            block["without_lsl_whole_prefix"] = bench_without_lsl(model, spec, rec, ann,
                                                                  incremental=False)
        if not args.no_lsl:
            block["with_lsl"] = bench_with_lsl(model, spec, args.seconds, session)
        out["methods"][method] = block
        if not args.json:
            for key, what in (("without_lsl", ""),
                              ("without_lsl_whole_prefix", " (whole prefix)")):
                if key not in block:
                    continue
                w = block[key]
                print(f"{method}{what}, {block['n_encodings']} encodings: without LSL p50 "
                      f"{w['predicted_samples']['p50_ms']:.2f} ms, p99 "
                      f"{w['predicted_samples']['p99_ms']:.2f} ms per predicted sample "
                      f"({w['predicted_samples']['n']}), CPU "
                      f"{100 * w['cpu_share_at_20hz']:.1f} % of a core at 20 Hz; load "
                      f"average {os.getloadavg()[0]:.2f}")
            if "with_lsl" in block:
                v = block["with_lsl"]
                print(f"{method}: through LSL processing p50 {v['processing']['p50_ms']:.2f} "
                      f"/ p99 {v['processing']['p99_ms']:.2f} ms, end to end p50 "
                      f"{v['end_to_end']['p50_ms']:.1f} / p99 {v['end_to_end']['p99_ms']:.1f}"
                      f" ms (marker wait {v['marker_delay_ms']:.0f} ms), CPU "
                      f"{100 * v['cpu_share']:.1f} % of a core; {v['rows']} rows, "
                      f"{v['invalid_rows']} invalid")
    out["load_average_1min_after"] = os.getloadavg()[0]
    if args.json:
        print(json.dumps(out, indent=2))
    else:
        print(f"{out['machine']}; load average (1 min) {out['load_average_1min']:.2f} before, "
              f"{out['load_average_1min_after']:.2f} after")


if __name__ == "__main__":
    from cttm._parallel import single_thread_blas

    with single_thread_blas():  # as the `cttm` commands run (see cttm._parallel)
        main()
