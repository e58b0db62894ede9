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

    python benchmarks/bench_live.py [--seconds 30] [--methods cttm,prefix-lr] [--no-lsl]
                                    [--whole-prefix] [--cache DIR] [--json]
"""

from __future__ import annotations

import argparse
import json
import multiprocessing as mp
import os
import platform
import resource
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


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=30.0)
    parser.add_argument("--methods", default="cttm,prefix-lr")
    parser.add_argument("--mode", choices=("event", "window"), default="event")
    parser.add_argument("--no-lsl", action="store_true")
    parser.add_argument("--cache", default=None,
                        help="folder of fitted streaming models: each is fitted once, "
                             "saved there and loaded on later runs")
    parser.add_argument("--whole-prefix", action="store_true",
                        help="also time predicting the whole prefix at every sample")
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args()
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
