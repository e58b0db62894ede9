"""SNN-PNG's costs and its networks' groups: search per network, activation per response,
group counts against the strong-weight threshold and the training length.

    python benchmarks/bench_png.py [--subjects 4] [--trials 5] [--seed 1] [--json]
    python benchmarks/bench_png.py --presentations 250,500,1000 --fractions 0.8,0.9,0.95

Trains CTTM's front end (the paper's 10 networks, 1000 × 250 ms presentations by default)
on simulated subjects and prints, one row per network:

- the anchor sets the search simulates (Σ over mothers of C(k, 3)), the groups found and
  their path-length histogram, and the search's seconds (one thread, numba compiled
  beforehand);
- the seconds to find the activated groups of every training event's full response and
  the responses per second;
- the same for every τ-prefix response of every event (the paper's 10 τ, as SNN-PNG
  describes them), with an event's prefixes screened together (the default) and with
  each response screened alone, their ratio, and a check that both give the same groups.

Then the number of groups against the strong-weight fraction f (s > f·s_max) and against
the number of training presentations (`TrainingConfig.n_presentations`), each with the
other settings at their defaults, mean over the networks. docs/methods.md §8 quotes the
path-length histogram; the cost of SNN-PNG's fold is in docs/performance.md.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import time

import numpy as np

from cttm.config import PAPER_TAUS, CTTMConfig, PolychronyConfig, TrainingConfig
from cttm.data.synthetic import SimulatorConfig, simulate
from cttm.descriptors.group_sequences import activated_groups
from cttm.models.snn_bank import fit_snn_front_end, prefix_levels
from cttm.snn.polychrony import anchor_set_count, find_groups
from cttm.snn.raster import RasterBatch


def _bank(events, labels, presentations: int, seed: int):
    cfg = CTTMConfig(training=TrainingConfig(n_presentations=presentations))
    return fit_snn_front_end(events, labels, cfg, random_state=seed, n_jobs=2)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--subjects", type=int, default=4)
    parser.add_argument("--trials", type=int, default=5)
    parser.add_argument("--seed", type=int, default=1)
    parser.add_argument("--presentations", default="250,500,1000")
    parser.add_argument("--fractions", default="0.8,0.85,0.9,0.95")
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args()

    ev = simulate(SimulatorConfig(n_subjects=args.subjects, n_trials=args.trials),
                  seed=args.seed).events
    events, labels = list(ev.X), np.asarray(ev.y)
    default = PolychronyConfig()
    ex, qu, bank = _bank(events, labels, 1000, args.seed)
    find_groups(bank.networks[0], default)  # compile
    levels = qu.transform(ex.transform(events))
    tau_levels = prefix_levels(ex, qu, events, np.asarray(PAPER_TAUS))
    rows = []
    for i, net in enumerate(bank.networks):
        t0 = time.perf_counter()
        groups = find_groups(net, default, n_jobs=1)
        search_s = time.perf_counter() - t0
        batch = bank.responses([[lv] for lv in levels], i)
        activated_groups(batch, groups)  # compile (first network only costs)
        t0 = time.perf_counter()
        seqs = activated_groups(batch, groups, jitter_ms=default.jitter_ms,
                                min_activation=default.min_activation, n_jobs=1)
        act_s = time.perf_counter() - t0
        prefixes = bank.responses(tau_levels, i)
        alone = RasterBatch(spikes=prefixes.spikes, durations_ms=prefixes.durations_ms,
                            n_neurons=prefixes.n_neurons)  # no event index: one by one
        timed = {}
        for name, b in (("screened", prefixes), ("alone", alone)):
            t0 = time.perf_counter()
            timed[name] = (activated_groups(b, groups, jitter_ms=default.jitter_ms,
                                            min_activation=default.min_activation, n_jobs=1),
                           time.perf_counter() - t0)
        same = all(np.array_equal(getattr(timed["screened"][0], f),
                                  getattr(timed["alone"][0], f))
                   for f in ("ptr", "group", "time_ms"))
        if not same:
            raise SystemExit(f"network {i}: the event screen changed the activated groups")
        all_paths = find_groups(net, dataclasses.replace(default, min_path_length=1))
        rows.append({
            "network": i, "anchor_sets": anchor_set_count(net, default), "groups": len(groups),
            "path_histogram": np.bincount(all_paths.longest_path, minlength=8)[1:].tolist(),
            "search_s": search_s, "responses": len(batch), "activation_s": act_s,
            "responses_per_s": len(batch) / act_s if act_s else float("inf"),
            "mean_activations": float(seqs.lengths.mean()),
            "prefix_responses": len(prefixes),
            "prefix_screened_s": timed["screened"][1], "prefix_alone_s": timed["alone"][1],
            "prefix_speedup": timed["alone"][1] / timed["screened"][1]})

    fractions = [float(f) for f in args.fractions.split(",")]
    by_fraction = {f: float(np.mean([len(find_groups(net, dataclasses.replace(
        default, weight_fraction=f), n_jobs=2)) for net in bank.networks])) for f in fractions}
    by_length = {}
    for p in (int(x) for x in args.presentations.split(",")):
        _, _, b = (ex, qu, bank) if p == 1000 else _bank(events, labels, p, args.seed)
        by_length[p] = float(np.mean([len(find_groups(net, default, n_jobs=2))
                                      for net in b.networks]))

    out = {"events": len(events), "networks": rows, "groups_by_weight_fraction": by_fraction,
           "groups_by_presentations": by_length}
    if args.json:
        print(json.dumps(out, indent=2))
        return
    print(f"{len(events)} events, {args.subjects} simulated subjects, seed {args.seed}")
    print(f"{'net':>3} {'anchor sets':>11} {'groups':>6} {'paths 1..7':<44} {'search s':>8} "
          f"{'act. resp/s':>11} {'act./resp':>9} {'τ-prefix resp/s':>15} {'alone':>7} "
          f"{'×':>5}")
    for r in rows:
        print(f"{r['network']:>3} {r['anchor_sets']:>11} {r['groups']:>6} "
              f"{r['path_histogram']!s:<44} {r['search_s']:>8.2f} "
              f"{r['responses_per_s']:>11.0f} {r['mean_activations']:>9.1f} "
              f"{r['prefix_responses'] / r['prefix_screened_s']:>15.0f} "
              f"{r['prefix_responses'] / r['prefix_alone_s']:>7.0f} "
              f"{r['prefix_speedup']:>5.2f}")
    total = sum(r["search_s"] for r in rows)
    print(f"search, all {len(rows)} networks: {total:.2f} s "
          f"({total / len(rows):.2f} s a network)")
    scr = sum(r["prefix_screened_s"] for r in rows)
    alo = sum(r["prefix_alone_s"] for r in rows)
    print(f"activation of all τ-prefix responses, {len(rows)} networks: {scr:.2f} s with the "
          f"event screen, {alo:.2f} s one by one ({alo / scr:.2f}×, identical groups)")
    print("groups per network against the strong-weight fraction f (s > f·10): " + ", ".join(
        f"{f:g}: {n:.0f}" for f, n in by_fraction.items()))
    print("groups per network against the training presentations (× 250 ms): " + ", ".join(
        f"{p}: {n:.0f}" for p, n in by_length.items()))


if __name__ == "__main__":
    main()
