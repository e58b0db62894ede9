"""Speed of the SNN engine: training, batched inference and prefix reuse.

Measures, side by side in one run on the identical workload:

- training: seconds per network for 250 s simulated (1000 presentations × 250 ms, STDP),
  on one thread (the figure the targets are about) and two threads (networks in parallel);
- inference: seconds per 1000 event-networks (events of 10–39 samples, fixed T = 250 ms),
  one thread and two;
- prefix reuse: 10 τ-prefixes per event in one pass vs each prefix simulated separately;
- the reference step loop (measured on a shorter run and scaled linearly: it is a plain
  per-ms loop, so its cost is proportional to simulated time);
- Brian2 (``cpp_standalone`` and ``cython``) when it can be imported, and cttm's
  single-thread speed-up over each (``make bench-brian2`` builds an environment with it).

Targets (single thread): training ≤ 0.10 s per network, inference ≤ 0.06 s per 1000, and
≥ 8× Brian2 cpp_standalone on both. Set ``OMP_NUM_THREADS=1 NUMBA_NUM_THREADS=1`` for the
single-thread figures (``make bench-brian2`` does).

``python benchmarks/bench_snn.py --json`` prints one JSON object; ``--quick`` runs a
shorter workload (same figures, noisier). Timings exclude numba compilation (reported
separately as ``compile_s``) and Brian2's code generation and compilation. Single-thread
figures are CPU seconds (``time.process_time``), two-thread figures wall seconds.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import sys
import time
from typing import Any

import numpy as np

from cttm._prefix import prefix_length
from cttm.config import NetworkConfig, STDPConfig, TrainingConfig
from cttm.snn import (
    build_network,
    simulate_prefix_responses,
    simulate_responses,
    train_networks,
)
from cttm.snn.reference import reference_responses, reference_run

PRESENTATION_MS = 250
TAUS = np.arange(1, 11) / 10


def _cpu_model() -> str:
    try:
        with open("/proc/cpuinfo") as fh:
            for line in fh:
                if line.startswith("model name"):
                    return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or "unknown"


def _events(rng: np.random.Generator, count: int) -> list[np.ndarray]:
    """Quantised events of 10–39 samples: slow random walks over the 40 levels."""
    out = []
    for _ in range(count):
        n = int(rng.integers(10, 40))
        walk = np.cumsum(rng.integers(-2, 3, size=n)) + rng.integers(0, 40)
        out.append(np.clip(walk, 0, 39).astype(np.int64))
    return out


def _schedule(levels: np.ndarray, level_neurons: np.ndarray, length_ms: int) -> np.ndarray:
    ext = np.full(length_ms, -1, dtype=np.int64)
    for j, q in enumerate(levels):
        ext[5 * j : 5 * j + 5] = level_neurons[q]
    return ext


def _prefixes(events: list[np.ndarray], rng: np.random.Generator) -> list[list[np.ndarray]]:
    """10 τ-prefixes per event; as with centred filters, a cut prefix's last 2 samples differ."""
    out = []
    for ev in events:
        ps = []
        for tau in TAUS:
            n = prefix_length(len(ev), tau)
            p = ev[:n].copy()
            if n < len(ev):
                p[-2:] = (p[-2:] + rng.integers(1, 39, size=p[-2:].shape)) % 40
            ps.append(p)
        out.append(ps)
    return out


def _best(fn: Any, repeats: int, clock: Any = time.perf_counter) -> float:
    """Best time of `repeats` calls (the least disturbed by other load).

    Single-thread figures use CPU seconds (``time.process_time``: time this process was
    scheduled, so other load on the machine does not inflate it); the two-thread figures
    use wall time, which is what parallelism shortens.
    """
    best = np.inf
    for _ in range(repeats):
        t0 = clock()
        fn()
        best = min(best, clock() - t0)
    return float(best)


def bench_cttm(quick: bool) -> tuple[dict[str, Any], dict[str, Any]]:
    rng = np.random.default_rng(2024)
    cfg = NetworkConfig()
    n_networks = 2 if quick else 4
    n_present = 200 if quick else 1000
    n_events = 300 if quick else 1000
    n_prefix_events = 100 if quick else 300
    repeats = 2 if quick else 3
    networks = [build_network(cfg, np.random.default_rng(s)) for s in range(n_networks)]
    level_neurons = [rng.permutation(200).reshape(40, 5) for _ in range(n_networks)]
    pools = [_events(rng, 40) for _ in range(n_networks)]
    orders = [rng.integers(0, 40, size=n_present) for _ in range(n_networks)]
    tcfg = TrainingConfig(n_presentations=n_present)
    scale_train = 1000 / n_present  # per 250 s network

    # compile (and load numba's cache) outside the timings
    t0 = time.perf_counter()
    small = TrainingConfig(n_presentations=1)
    train_networks(networks[:1], pools[:1], level_neurons[:1], [orders[0][:1]],
                   training_config=small)
    simulate_responses(networks[0], pools[0][:2], level_neurons[0], duration_ms=250)
    simulate_prefix_responses(networks[0], _prefixes(pools[0][:2], rng), level_neurons[0])
    compile_s = time.perf_counter() - t0

    def train(n_jobs: int, count: int) -> list:
        return train_networks(networks[:count], pools[:count], level_neurons[:count],
                              orders[:count], training_config=tcfg, n_jobs=n_jobs)

    train_2 = _best(lambda: train(2, n_networks), repeats) / n_networks * scale_train
    cpu = time.process_time
    train_1 = _best(lambda: train(1, 1), repeats, cpu) * scale_train
    trained = train(2, 1)[0]
    lv = level_neurons[0]
    events = _events(rng, n_events)
    scale_inf = 1000 / n_events
    infer_2 = _best(lambda: simulate_responses(trained, events, lv, duration_ms=250, n_jobs=2),
                    repeats) * scale_inf
    infer_1 = _best(lambda: simulate_responses(trained, events, lv, duration_ms=250, n_jobs=1),
                    repeats, cpu) * scale_inf
    # profile: the same loop on a silent network (no spikes) is the per-ms neuron cost;
    # the rest is spike detection, delivery and recording
    silent = trained.with_weights(np.zeros_like(trained.weights))
    empty = [np.zeros(0, dtype=np.int64)] * n_events
    silent_s = _best(lambda: simulate_responses(silent, empty, lv, duration_ms=250), repeats,
                     cpu)
    n_spikes = simulate_responses(trained, events, lv, duration_ms=250).spikes.shape[0]

    prefix_events = _events(rng, n_prefix_events)
    prefixes = _prefixes(prefix_events, rng)
    flat = [p for ps in prefixes for p in ps]
    separate = _best(lambda: simulate_responses(trained, flat, lv), repeats, cpu)
    reused = _best(lambda: simulate_prefix_responses(trained, prefixes, lv), repeats, cpu)
    same = np.array_equal(simulate_responses(trained, flat, lv).spikes,
                          simulate_prefix_responses(trained, prefixes, lv).spikes)

    # reference loop on a shorter run of the same workload, scaled linearly
    ref_present = 8 if quick else 40
    sched = np.concatenate([_schedule(pools[0][k], level_neurons[0], PRESENTATION_MS)
                            for k in orders[0][:ref_present]])
    t0 = cpu()
    reference_run(networks[0], sched, stdp=STDPConfig())
    ref_train = (cpu() - t0) * 1000 / ref_present
    ref_events = 10 if quick else 40
    scheds = [_schedule(ev, lv, 250) for ev in events[:ref_events]]
    t0 = cpu()
    reference_responses(trained, scheds)
    ref_infer = (cpu() - t0) * 1000 / ref_events

    context = {
        "network": networks[0],
        "trained": trained,
        "train_schedule": np.concatenate(
            [_schedule(pools[0][k], level_neurons[0], PRESENTATION_MS) for k in orders[0]]
        ),
        "level_neurons": lv,
        "events": events,
        "train_1": train_1,
        "infer_1": infer_1,
    }
    return context, {
        "train_s_per_network": train_2,
        "train_s_per_network_1_thread": train_1,
        "infer_s_per_1000": infer_2,
        "infer_s_per_1000_1_thread": infer_1,
        "prefix_reuse_speedup": separate / reused,
        "prefix_reuse_identical": bool(same),
        "prefix_separate_s_per_1000_events": separate * 1000 / n_prefix_events,
        "prefix_reuse_s_per_1000_events": reused * 1000 / n_prefix_events,
        "reference_train_s_per_network": ref_train,
        "reference_infer_s_per_1000": ref_infer,
        "reference_ratio_train": ref_train / train_1,
        "reference_ratio_infer": ref_infer / infer_1,
        "profile": {
            "silent_network_infer_s_per_1000": silent_s * scale_inf,
            "spikes_per_event": n_spikes / n_events,
            "share_of_inference_in_neuron_loop": silent_s * scale_inf / infer_1,
        },
        "compile_s": compile_s,
        "workload": {
            "networks_trained": n_networks,
            "presentations": n_present,
            "inference_events": n_events,
            "prefix_events": n_prefix_events,
            "reference_train_presentations": ref_present,
            "reference_infer_events": ref_events,
        },
    }


def bench_brian2(quick: bool, context: dict[str, Any]) -> dict[str, Any] | None:
    """Brian2 on the same network and workload, per code-generation target.

    Inference: the same trained network and events (a subset, scaled to 1000; the
    reset gaps between events are not counted). Training: Brian2 has no spnet STDP
    (a pre trace read D ms in the past, weights changed once a second), so its figure is
    the same 250 s schedule simulated with frozen weights — a lower bound of what
    training would cost in Brian2 (``train_s_per_network_lower_bound``).

    ``cpp_standalone`` times its own simulation loop (code generation and the C++ build
    are not counted); ``cython`` is timed on a second identical run, after Brian2 has
    compiled and cached that exact model (its runtime mode still runs Python between
    steps). Ratios are Brian2's time over cttm's single-thread time.
    """
    try:
        import brian2
    except Exception:  # absent, or unusable with this NumPy
        return None
    from cttm.snn.brian2_bridge import brian2_responses

    trained = context["trained"]
    lv = context["level_neurons"]
    n_events = 20 if quick else 100
    train_ms = 5_000 if quick else 25_000
    events = context["events"][:n_events]
    scheds = [_schedule(ev, lv, 250) for ev in events]
    train_sched = [context["train_schedule"][:train_ms]]
    out: dict[str, Any] = {"version": brian2.__version__}
    for target in ("cpp_standalone", "cython"):
        try:
            runs = 2 if target == "cython" else 1  # cython: compile, then time the rerun
            for _ in range(runs):
                batch, timing = brian2_responses(trained, scheds, [250] * n_events,
                                                 target=target)
            gap_ms = trained.max_delay_ms + 1
            infer = timing["sim_s"] * 250 / (250 + gap_ms) * 1000 / n_events
            for _ in range(runs):
                _, ttiming = brian2_responses(context["network"], train_sched, [train_ms],
                                              target=target)
            train = ttiming["sim_s"] * 250_000 / train_ms
            ours = simulate_responses(trained, events, lv, duration_ms=250)
            out[target] = {
                "infer_s_per_1000": infer,
                "train_s_per_network_lower_bound": train,
                "cttm_speedup_infer": infer / context["infer_1"],
                "cttm_speedup_train": train / context["train_1"],
                "identical_spikes": bool(np.array_equal(batch.spikes, ours.spikes)),
                "run_s_with_codegen": timing["run_s"] + ttiming["run_s"],
            }
        except Exception as exc:  # report, do not hide, a target that fails here
            out[target] = {"error": f"{type(exc).__name__}: {exc}"}
    return out


def machine() -> dict[str, Any]:
    import numba

    return {
        "cpu": _cpu_model(),
        "cores": os.cpu_count(),
        "python": platform.python_version(),
        "numba": numba.__version__,
        "numpy": np.__version__,
        "platform": platform.platform(),
    }


def print_table(result: dict[str, Any]) -> None:
    from rich.console import Console
    from rich.table import Table

    table = Table(title="cttm.snn benchmark (lower is better; ratios: higher is better)")
    table.add_column("figure")
    table.add_column("value", justify="right")
    table.add_column("target", justify="right")
    rows = [
        ("training CPU s / network (250 s, 1 thread)", result["train_s_per_network_1_thread"],
         "≤ 0.10"),
        ("inference CPU s / 1000 events (250 ms, 1 thread)",
         result["infer_s_per_1000_1_thread"], "≤ 0.06"),
        ("training wall s / network (2 threads)", result["train_s_per_network"], ""),
        ("inference wall s / 1000 events (2 threads)", result["infer_s_per_1000"], ""),
        ("prefix reuse speedup (10 τ)", result["prefix_reuse_speedup"], "> 1"),
        ("reference training s / network", result["reference_train_s_per_network"], ""),
        ("reference inference s / 1000", result["reference_infer_s_per_1000"], ""),
        ("reference / fast, training (1 thread)", result["reference_ratio_train"], "≥ 50"),
        ("reference / fast, inference (1 thread)", result["reference_ratio_infer"], "≥ 50"),
        ("numba compile / cache load s", result["compile_s"], ""),
    ]
    brian = result.get("brian2")
    for target in ("cpp_standalone", "cython"):
        figures = (brian or {}).get(target)
        if not isinstance(figures, dict) or "error" in figures:
            continue
        goal = "≥ 8" if target == "cpp_standalone" else ""
        rows += [
            (f"Brian2 {target}: training s / network (frozen weights, lower bound)",
             figures["train_s_per_network_lower_bound"], ""),
            (f"Brian2 {target}: inference s / 1000", figures["infer_s_per_1000"], ""),
            (f"cttm speed-up over Brian2 {target}, training (1 thread)",
             figures["cttm_speedup_train"], goal),
            (f"cttm speed-up over Brian2 {target}, inference (1 thread)",
             figures["cttm_speedup_infer"], goal),
        ]
    for name, value, target in rows:
        table.add_row(name, f"{value:.4g}", target)
    console = Console()
    console.print(table)
    if brian is None:
        console.print("Brian2 is not importable here (it needs NumPy < 2): "
                      "`make bench-brian2` runs this benchmark beside it.")
    else:
        for target in ("cpp_standalone", "cython"):
            figures = brian.get(target, {})
            if "error" in figures:
                console.print(f"Brian2 {brian['version']} {target} failed: {figures['error']}")
            else:
                same = "identical to" if figures["identical_spikes"] else "DIFFERENT from"
                console.print(f"Brian2 {brian['version']} {target}: spikes {same} cttm's")
    if brian and result["load_average_1min"] > 1.5:
        console.print("The machine was busy: Brian2 times its own loop by the clock, cttm's "
                      "single-thread figures are CPU seconds, so the ratios favour cttm.")
    console.print(f"threads: OMP_NUM_THREADS={os.environ.get('OMP_NUM_THREADS')}, "
                  f"NUMBA_NUM_THREADS={os.environ.get('NUMBA_NUM_THREADS')}; "
                  f"load average {result['load_average_1min']:.2f}")
    console.print(f"machine: {result['machine']}")


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    parser.add_argument("--quick", action="store_true", help="a shorter workload")
    args = parser.parse_args(argv)
    context, result = bench_cttm(args.quick)
    result["brian2"] = bench_brian2(args.quick, context)
    result["machine"] = machine()
    result["load_average_1min"] = os.getloadavg()[0]
    result["quick"] = bool(args.quick)
    if args.json:
        print(json.dumps(result, indent=2))
    else:
        print_table(result)
    return 0


if __name__ == "__main__":
    sys.exit(main())
