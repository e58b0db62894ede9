"""Does CTTM's default SVM search lose anything against the paper's full grid?

    python benchmarks/bench_grid.py [--folds 4] [--json]
    python benchmarks/bench_grid.py --searches small:halving,small:exhaustive,paper:exhaustive
    python benchmarks/bench_grid.py --searches small:path,small:exhaustive,paper:exhaustive
    python benchmarks/bench_grid.py --method ishii --searches small:path,paper:exhaustive
    python benchmarks/bench_grid.py --neighbourhoods 8,4,c,stay --searches small:path
    python benchmarks/bench_grid.py --method ishii --neighbourhoods 8,4 \
        --searches small:path,small:path:4,small:exhaustive

On the built-in simulated dataset, for the first `--folds` leave-one-subject-out folds:
fit CTTM once (its descriptors do not depend on the SVM search), then fit each τ's SVM
with every search given as GRID:SEARCH (grid 'small' = 4 × 4 or 'paper' = 11 × 10, §V-C;
search 'exhaustive', 'halving' or 'path', see `cttm.models.svm.fit_rbf_svm`; 'path' walks τ
from 1 down, each τ starting at the previous one's choice; GRID:path:4 climbs with the 4
neighbours along the axes instead of 8) on the same training
descriptors, and score each on the held-out subjects. Prints pooled F1(give) per τ, the
SVM search CPU seconds of each, and, against the reference (the last search given,
`paper:exhaustive` by default), the difference of the mean over τ and the worst τ. The
project's acceptance rule for a default search: mean within 0.01 of the paper grid's and
no τ worse by more than 0.03, on at least 4 folds.

With --neighbourhoods, also: could the path climb score fewer points? Every 'small' grid
point is scored once per (fold, τ) by the exhaustive search's inner CV and refitted on all
training rows to predict the held-out subject; climbs with smaller neighbourhoods are then
replayed on those scores with the library's ranking rule ('8': the 8 neighbours, which is
`search="path"` and is checked to choose exactly what it chose; '4': the 4 along the axes,
`neighbourhood=4`, checked likewise against small:path:4 when that search is given; 'c':
the 2 neighbours in C; 'stay': the previous τ's point, rescored). Each variant's F1 is
compared with the reference search (the last of --searches) by the same rule.
"""

from __future__ import annotations

import argparse
import json
import time

import numpy as np

from cttm._prefix import truncate_events
from cttm.data.synthetic import simulate
from cttm.evaluation.metrics import classification_metrics
from cttm.models import svm
from cttm.models.cttm import CTTMClassifier
from cttm.models.ishii import IshiiClassifier
from cttm.models.svm import climb_offsets, fit_rbf_svm, search_order

# Offsets (Δγ index, Δ C index) a replayed climb scores around its current point: '8' and
# '4' are the library's own (`neighbourhood=8` / `4` of the path search).
NEIGHBOURHOODS = {
    "8": climb_offsets(8),
    "4": climb_offsets(4),
    "c": [(0, 0), (0, -1), (0, 1)],
    "stay": [(0, 0)],
}


def _rank(points: list[tuple[int, int]], scores: np.ndarray, c_values: np.ndarray,
          gamma_values: np.ndarray) -> list[tuple[int, int]]:
    """fit_rbf_svm's order: best mean score, ties to the smaller C, then the smaller γ."""
    return sorted(points, key=lambda p: (-scores[p], c_values[p[1]], gamma_values[p[0]]))


def replay_climb(scores: np.ndarray, start: tuple[int, int], offsets: list[tuple[int, int]],
                 c_values: np.ndarray, gamma_values: np.ndarray) -> tuple[tuple[int, int], int]:
    """(chosen point, points scored) of a hill-climb on known scores from `start`."""
    seen: set[tuple[int, int]] = set()
    current = start
    while True:
        hood = [(current[0] + dg, current[1] + dc) for dg, dc in offsets]
        hood = [p for p in hood if 0 <= p[0] < gamma_values.size and 0 <= p[1] < c_values.size]
        seen.update(hood)
        best = _rank(hood, scores, c_values, gamma_values)[0]
        if best == current:
            return current, len(seen)
        current = best


def replay_fold(H_train, H_test, y, groups, taus, hoods, seed, held, preds, points,
                chosen, records=None) -> None:
    """Score every 'small' grid point of one fold, predict with each, replay the climbs.

    `records` are this fold's 'small:exhaustive' search records per τ when that search
    already ran (their scores are reused); otherwise each τ is searched here.
    """
    from sklearn.metrics.pairwise import euclidean_distances
    from sklearn.svm import SVC

    n_tau = taus.size
    point_preds, point_scores = [], []
    for t in range(n_tau):
        record = records[t] if records is not None else fit_rbf_svm(
            H_train[t], y, groups, grid="small", search="exhaustive", random_state=seed)[1]
        point_scores.append(np.array(record["grid_f1"], dtype=float))
        c_values, gamma_values = (np.array(record["c_values"]),
                                  np.array(record["gamma_values"]))
        X = H_train[t]
        mean, scale = X.mean(axis=0), X.std(axis=0)
        scale[scale == 0] = 1.0
        Z, Zt = (X - mean) / scale, (H_test[t] - mean) / scale
        D, Dt = euclidean_distances(Z, squared=True), euclidean_distances(Zt, Z, squared=True)
        by_point = {}
        for gi, gamma in enumerate(gamma_values):
            K, Kt = np.exp(-gamma * D), np.exp(-gamma * Dt)
            for ci, C in enumerate(c_values):
                svc = SVC(kernel="precomputed", C=C, class_weight="balanced").fit(K, y)
                by_point[gi, ci] = (svc.decision_function(Kt) > 0).astype(np.int64)
        point_preds.append(by_point)
    for h in hoods:
        fold_preds: list = [None] * n_tau
        current = None
        for t in search_order(taus, "path"):
            S = point_scores[t]
            if current is None:  # the longest τ: the whole grid, as the path search
                grid = [(g, c) for g in range(S.shape[0]) for c in range(S.shape[1])]
                current, n = _rank(grid, S, c_values, gamma_values)[0], len(grid)
            else:
                current, n = replay_climb(S, current, NEIGHBOURHOODS[h], c_values,
                                          gamma_values)
            points[f"climb-{h}"] += n
            chosen[f"climb-{h}"].append((held, float(taus[t]), float(c_values[current[1]]),
                                         float(gamma_values[current[0]])))
            fold_preds[t] = point_preds[t][current]
        preds[f"climb-{h}"].append(fold_preds)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--folds", type=int, default=4)
    parser.add_argument("--json", action="store_true")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--searches", default="small:halving,small:exhaustive,paper:exhaustive",
                        help="GRID:SEARCH or GRID:path:4, comma-separated; the last is the "
                             "reference (the paper grid takes several CPU minutes a fold)")
    parser.add_argument("--n-jobs", type=int, default=1, help="threads for the SVM fits")
    parser.add_argument("--method", choices=("cttm", "ishii"), default="cttm",
                        help="whose descriptors the searches are run on")
    parser.add_argument("--neighbourhoods", default="",
                        help="climb neighbourhoods to replay on the 'small' grid's scores, "
                             "e.g. 8,4,c,stay (see above)")
    parser.add_argument("--halving-min-train", type=int, default=None,
                        help="rows below which a halving round is skipped (default "
                             "cttm.models.svm.HALVING_MIN_TRAIN; 400 starts at a third of "
                             "the rows on this dataset)")
    args = parser.parse_args()
    if args.halving_min_train is not None:
        svm.HALVING_MIN_TRAIN = args.halving_min_train
    ev = simulate(seed=args.seed).events
    subjects = np.unique(ev.subjects)[: args.folds]
    taus = np.array([0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8, 0.9, 1.0])
    y_true: list[np.ndarray] = []
    specs = [s for s in args.searches.split(",") if s]
    preds: dict[str, list[list[np.ndarray]]] = {s: [] for s in specs}
    seconds = dict.fromkeys(specs, 0.0)
    chosen: dict[str, list] = {s: [] for s in specs}
    points = dict.fromkeys(specs, 0)
    hoods = [h for h in args.neighbourhoods.split(",") if h]
    unknown = [h for h in hoods if h not in NEIGHBOURHOODS]
    if unknown:
        parser.error(f"unknown neighbourhood(s) {unknown}; known: {', '.join(NEIGHBOURHOODS)}")
    replay_preds: dict[str, list[list[np.ndarray]]] = {f"climb-{h}": [] for h in hoods}
    replay_points = dict.fromkeys(replay_preds, 0)
    replay_chosen: dict[str, list] = {k: [] for k in replay_preds}
    for held in subjects:
        test = ev.subjects == held
        X_train = [x for x, t in zip(ev.X, test, strict=True) if not t]
        X_test = [x for x, t in zip(ev.X, test, strict=True) if t]
        if args.method == "cttm":
            model = CTTMClassifier(channel_names=ev.channel_names, random_state=args.seed,
                                   n_jobs=-1, per_tau=True, taus=(1.0,))
            model.fit(X_train, ev.y[~test], groups=ev.subjects[~test])
            H_train = model._descriptors(X_train, taus)
            H_test = model._descriptors(X_test, taus)
        else:
            model = IshiiClassifier(channel_names=ev.channel_names, random_state=args.seed,
                                    taus=(1.0,))
            model.fit(X_train, ev.y[~test], groups=ev.subjects[~test])
            H_train = [model.transform_descriptors(truncate_events(X_train, t)) for t in taus]
            H_test = [model.transform_descriptors(truncate_events(X_test, t)) for t in taus]
        y_true.append(ev.y[test])
        exhaustive_records: list = [None] * taus.size
        for spec in specs:
            grid, search, *hood = spec.split(":")
            fold_preds: list = [None] * taus.size
            start = None  # the 'path' search starts each τ at the previous τ's choice
            for t in search_order(taus, search):
                t0 = time.process_time()
                state, record = fit_rbf_svm(H_train[t], ev.y[~test], ev.subjects[~test],
                                            grid=grid, search=search, start=start,
                                            random_state=args.seed, n_jobs=args.n_jobs,
                                            neighbourhood=int(hood[0]) if hood else 8)
                seconds[spec] += time.process_time() - t0
                start = (record["C"], record["gamma"])
                points[spec] += record["points_scored"]
                chosen[spec].append((str(held), float(taus[t]), record["C"], record["gamma"]))
                fold_preds[t] = state.predict(H_test[t])
                if spec == "small:exhaustive":
                    exhaustive_records[t] = record
            preds[spec].append(fold_preds)
        if hoods:
            replay_fold(H_train, H_test, ev.y[~test], ev.subjects[~test], taus, hoods,
                        args.seed, str(held), replay_preds, replay_points, replay_chosen,
                        records=exhaustive_records if "small:exhaustive" in specs else None)
    # The replayed 8- and 4-neighbour climbs are the library's path searches: same choices.
    for h, spec in (("8", "small:path"), ("4", "small:path:4")):
        if spec in chosen and f"climb-{h}" in replay_chosen:
            assert replay_chosen[f"climb-{h}"] == chosen[spec], f"replay != {spec} search"
            assert replay_points[f"climb-{h}"] == points[spec], f"replay != {spec} points"
    for name in replay_preds:
        preds[name], points[name], chosen[name] = (replay_preds[name], replay_points[name],
                                                   replay_chosen[name])
        seconds[name] = float("nan")
        specs.insert(len(specs) - 1, name)
    y = np.concatenate(y_true)
    out: dict = {"folds": [str(s) for s in subjects], "taus": taus.tolist(),
                 "halving_min_train": svm.HALVING_MIN_TRAIN,
                 "method": args.method, "cpu_seconds": seconds, "points_scored": points,
                 "f1_give": {}, "chosen": chosen, "vs_reference": {}}
    for spec in specs:
        out["f1_give"][spec] = [
            classification_metrics(y, np.concatenate([f[t] for f in preds[spec]]))["f1_give"]
            for t in range(taus.size)]
    ref = np.array(out["f1_give"][specs[-1]])
    for spec in specs[:-1]:
        diff = np.array(out["f1_give"][spec]) - ref
        out["vs_reference"][spec] = {
            "reference": specs[-1], "mean_diff": float(diff.mean()),
            "worst_tau_diff": float(diff.min()),
            "passes": bool(diff.mean() >= -0.01 and diff.min() >= -0.03)}
    if args.json:
        print(json.dumps(out, indent=2))
        return
    from rich.console import Console
    from rich.table import Table

    table = Table(title=f"{args.method} F1(give), folds held out: {', '.join(out['folds'])}")
    table.add_column("search")
    for t in taus:
        table.add_column(f"{t:g}", justify="right")
    table.add_column("mean", justify="right")
    table.add_column("CPU s", justify="right")
    table.add_column("points", justify="right")
    for spec in specs:
        f1 = out["f1_give"][spec]
        table.add_row(spec, *[f"{v:.3f}" for v in f1], f"{np.mean(f1):.3f}",
                      "—" if np.isnan(seconds[spec]) else f"{seconds[spec]:.0f}",
                      str(points[spec]))
    Console().print(table)
    for spec, v in out["vs_reference"].items():
        Console().print(f"{spec} vs {v['reference']}: mean {v['mean_diff']:+.3f}, worst τ "
                        f"{v['worst_tau_diff']:+.3f} -> {'passes' if v['passes'] else 'FAILS'}")


if __name__ == "__main__":
    from cttm._parallel import single_thread_blas

    with single_thread_blas():  # as the `cttm` commands run (see cttm._parallel)
        main()
