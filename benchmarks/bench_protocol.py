"""Wall time of the full leave-one-subject-out protocol, per method and per CTTM stage.

    python benchmarks/bench_protocol.py                # 12 subjects, all methods, 10 τ
    python benchmarks/bench_protocol.py --quick        # 4 subjects × 2 trials
    python benchmarks/bench_protocol.py --json         # one JSON object on stdout
    python benchmarks/bench_protocol.py --scaling      # seconds vs number of events
    python benchmarks/bench_protocol.py --scaling --sizes 3,6,12,24 --methods cttm,ishii
    python benchmarks/bench_protocol.py --pieces --methods cttm,cttm-plus   # one fold in parts

Two measurements, both on the built-in simulated dataset:
1. the whole protocol per method (every outer fold, folds in parallel over all cores), as
   `cttm evaluate` runs it;
2. one CTTM fold run sequentially with a stage hook, to show where the time goes
   (features, STDP, responses, SVM search, prediction).
3. with --scaling, instead: the whole protocol per method on simulated datasets of 3, 6,
   12 and 24 subjects (5 trials each: about 530 → 4200 events, one fold per subject), and
   the exponent b of seconds ≈ a · n_events^b fitted by least squares on the log-log points.
4. with --pieces, instead: one fold (first subject held out) of each method fitted in parts
   (`start_fit`, each independent piece, `finish_fit`) on one core, each part timed: the
   fold's seconds on one core, and on a cluster with a worker per piece (`--scheduler`
   with split fits): front part + slowest piece + finish + prediction.
Numbers depend on the machine; the script prints it and its load average (a loaded
machine inflates every figure: compare ratios within one run).
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import time

import numpy as np

from cttm.data.synthetic import SimulatorConfig, simulate
from cttm.evaluation import evaluate_early
from cttm.experiment import METHODS, make_estimator


def cttm_stage_breakdown(events, seed: int) -> dict[str, float]:
    """Fit one fold (first subject held out) sequentially and time each stage."""
    held = events.subjects == np.unique(events.subjects)[0]
    X_train = [x for x, h in zip(events.X, held, strict=True) if not h]
    X_test = [x for x, h in zip(events.X, held, strict=True) if h]
    model = make_estimator("cttm", channel_names=events.channel_names, seed=seed, n_jobs=-1)
    marks: dict[str, float] = {}
    last = [time.perf_counter()]

    def hook(stage: str, done: int, total: int) -> None:
        now = time.perf_counter()
        if done > 0:
            marks[stage] = marks.get(stage, 0.0) + now - last[0]
        last[0] = now

    model.set_progress_hook(hook)
    t0 = time.perf_counter()
    model.fit(X_train, events.y[~held], groups=events.subjects[~held])
    marks["fit_total"] = time.perf_counter() - t0
    t1 = time.perf_counter()
    model.set_progress_hook(None)
    model.predict_with_proba_taus(X_test, model.taus)
    marks["predict_test_subject"] = time.perf_counter() - t1
    return marks


def protocol_seconds(events, method: str, seed: int) -> float:
    est = make_estimator(method, channel_names=events.channel_names, seed=seed, n_jobs=1)
    t0 = time.perf_counter()
    evaluate_early(est, list(events.X), events.y, events.groups, n_jobs=-1)
    return time.perf_counter() - t0


def scaling(methods: list[str], sizes: list[int], seed: int,
            trials: int = 5) -> dict[str, object]:
    """Protocol seconds per method at each dataset size, and the fitted exponent."""
    n_events: list[int] = []
    seconds: dict[str, list[float]] = {m: [] for m in methods}
    for n_subjects in sizes:
        events = simulate(SimulatorConfig(n_subjects=n_subjects, n_trials=trials),
                          seed=seed).events
        n_events.append(len(events))
        for method in methods:
            seconds[method].append(protocol_seconds(events, method, seed))
    exponent = {}
    for method in methods:
        if len(sizes) >= 2:
            b, _ = np.polyfit(np.log(n_events), np.log(seconds[method]), 1)
            exponent[method] = float(b)
    return {"n_subjects": sizes, "n_events": n_events, "seconds": seconds,
            "exponent": exponent}


def fold_in_pieces(events, method: str, seed: int,
                   svm_search: str | None = None) -> dict[str, object]:
    """One fold of `method` fitted in parts on one core, every part timed."""
    held = events.subjects == np.unique(events.subjects)[0]
    X_train = [x for x, h in zip(events.X, held, strict=True) if not h]
    X_test = [x for x, h in zip(events.X, held, strict=True) if h]
    model = make_estimator(method, channel_names=events.channel_names, seed=seed, n_jobs=1,
                           svm_search=svm_search)
    t0 = time.perf_counter()
    pieces = model.start_fit(X_train, events.y[~held], groups=events.subjects[~held])
    front = time.perf_counter() - t0
    results, piece_s = [], []
    for piece in pieces:
        t = time.perf_counter()
        results.append(piece.run())
        piece_s.append(time.perf_counter() - t)
    t = time.perf_counter()
    model.finish_fit(results)
    finish = time.perf_counter() - t
    t = time.perf_counter()
    model.predict_with_proba_taus(X_test, model.taus if "taus" in model.get_params() else
                                  (0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8, 0.9, 1.0))
    predict = time.perf_counter() - t
    one_core = front + sum(piece_s) + finish + predict
    split = front + max(piece_s, default=0.0) + finish + predict
    return {"front_s": front, "pieces_s": piece_s, "finish_s": finish, "predict_s": predict,
            "one_core_s": one_core, "worker_per_piece_s": split,
            "speedup": one_core / split if split > 0 else float("nan")}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="4 subjects × 2 trials")
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    parser.add_argument("--methods", default=",".join(METHODS))
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--scaling", action="store_true",
                        help="seconds vs number of events, with the fitted exponent")
    parser.add_argument("--sizes", default="3,6,12,24", help="subjects per --scaling run")
    parser.add_argument("--trials", type=int, default=5,
                        help="trials per simulated subject in --scaling runs (the paper's 5; "
                             "26 × 3 ≈ the 2610-event real release)")
    parser.add_argument("--pieces", action="store_true",
                        help="one fold per method fitted in parts, each part timed")
    parser.add_argument("--svm-search", default=None,
                        help="with --pieces: the SVM search (default: each method's own)")
    args = parser.parse_args()
    methods = [m for m in args.methods.split(",") if m]
    machine = {"cpus": os.cpu_count(), "platform": platform.platform(),
               "python": platform.python_version(), "load_average": os.getloadavg()}
    if args.scaling:
        result = {"machine": machine,
                  **scaling(methods, [int(v) for v in args.sizes.split(",")], args.seed,
                            args.trials)}
        if args.json:
            print(json.dumps(result, indent=2))
            return
        from rich.console import Console
        from rich.table import Table

        table = Table(title=f"Protocol seconds vs events ({machine['cpus']} cores, load "
                            f"{machine['load_average'][0]:.1f})")
        table.add_column("method")
        for n in result["n_events"]:
            table.add_column(f"{n} ev", justify="right")
        table.add_column("exponent", justify="right")
        for method in methods:
            table.add_row(method, *[f"{v:.1f}" for v in result["seconds"][method]],
                          f"{result['exponent'].get(method, float('nan')):.2f}")
        Console().print(table)
        return
    cfg = SimulatorConfig(n_subjects=4, n_trials=2) if args.quick else SimulatorConfig()
    events = simulate(cfg, seed=args.seed).events
    if args.pieces:
        parts = {"machine": machine, "n_events": len(events),
                 "svm_search": args.svm_search,
                 "methods": {m: fold_in_pieces(events, m, args.seed, args.svm_search)
                             for m in methods}}
        if args.json:
            print(json.dumps(parts, indent=2))
            return
        from rich.console import Console
        from rich.table import Table

        table = Table(title=f"One fold in parts, one core ({len(events)} events, load "
                            f"{machine['load_average'][0]:.1f})")
        for col in ("method", "front s", "pieces", "piece s (min–max)", "finish + predict s",
                    "one core s", "worker per piece s", "ratio"):
            table.add_column(col, justify="left" if col == "method" else "right")
        for m, r in parts["methods"].items():
            ps = r["pieces_s"]
            table.add_row(m, f"{r['front_s']:.1f}", str(len(ps)),
                          f"{min(ps):.1f}–{max(ps):.1f}" if ps else "–",
                          f"{r['finish_s'] + r['predict_s']:.1f}", f"{r['one_core_s']:.1f}",
                          f"{r['worker_per_piece_s']:.1f}", f"{r['speedup']:.2f}×")
        Console().print(table)
        return
    out: dict[str, object] = {
        "machine": machine,
        "dataset": {"n_events": len(events), "n_subjects": int(np.unique(events.groups).size)},
        "protocol_seconds": {},
    }
    for method in methods:
        out["protocol_seconds"][method] = protocol_seconds(  # type: ignore[index]
            events, method, args.seed)
    if "cttm" in args.methods:
        out["cttm_one_fold_stages_s"] = cttm_stage_breakdown(events, args.seed)
    if args.json:
        print(json.dumps(out, indent=2))
        return
    from rich.console import Console
    from rich.table import Table

    console = Console()
    table = Table(title=f"Full protocol, {out['dataset']} on {out['machine']['cpus']} cores")
    table.add_column("method")
    table.add_column("seconds", justify="right")
    table.add_column("minutes", justify="right")
    for method, secs in out["protocol_seconds"].items():  # type: ignore[union-attr]
        table.add_row(method, f"{secs:.1f}", f"{secs / 60:.2f}")
    console.print(table)
    if "cttm_one_fold_stages_s" in out:
        stages = Table(title="CTTM, one fold run sequentially (all cores for its threads)")
        stages.add_column("stage")
        stages.add_column("seconds", justify="right")
        for stage, secs in out["cttm_one_fold_stages_s"].items():  # type: ignore[union-attr]
            stages.add_row(stage, f"{secs:.1f}")
        console.print(stages)


if __name__ == "__main__":
    from cttm._parallel import single_thread_blas

    with single_thread_blas():  # as the `cttm` commands run (see cttm._parallel)
        main()
