"""Does CTTM's default SVM search lose anything against the paper's full grid?

    python benchmarks/bench_grid.py [--folds 4] [--json]
    python benchmarks/bench_grid.py --searches small:halving,small:exhaustive,paper:exhaustive
    python benchmarks/bench_grid.py --searches small:path,small:exhaustive,paper:exhaustive
    python benchmarks/bench_grid.py --method ishii --searches small:path,paper:exhaustive

On the built-in simulated dataset, for the first `--folds` leave-one-subject-out folds:
fit CTTM once (its descriptors do not depend on the SVM search), then fit each τ's SVM
with every search given as GRID:SEARCH (grid 'small' = 4 × 4 or 'paper' = 11 × 10, §V-C;
search 'exhaustive', 'halving' or 'path', see `cttm.models.svm.fit_rbf_svm`; 'path' walks τ
from 1 down, each τ starting at the previous one's choice) on the same training
descriptors, and score each on the held-out subjects. Prints pooled F1(give) per τ, the
SVM search CPU seconds of each, and, against the reference (the last search given,
`paper:exhaustive` by default), the difference of the mean over τ and the worst τ. The
project's acceptance rule for a default search: mean within 0.01 of the paper grid's and
no τ worse by more than 0.03, on at least 4 folds.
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
from cttm.models.svm import fit_rbf_svm, search_order


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--folds", type=int, default=4)
    parser.add_argument("--json", action="store_true")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--searches", default="small:halving,small:exhaustive,paper:exhaustive",
                        help="GRID:SEARCH, comma-separated; the last is the reference (the "
                             "paper grid takes several CPU minutes a fold)")
    parser.add_argument("--n-jobs", type=int, default=1, help="threads for the SVM fits")
    parser.add_argument("--method", choices=("cttm", "ishii"), default="cttm",
                        help="whose descriptors the searches are run on")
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
        for spec in specs:
            grid, search = spec.split(":")
            fold_preds: list = [None] * taus.size
            start = None  # the 'path' search starts each τ at the previous τ's choice
            for t in search_order(taus, search):
                t0 = time.process_time()
                state, record = fit_rbf_svm(H_train[t], ev.y[~test], ev.subjects[~test],
                                            grid=grid, search=search, start=start,
                                            random_state=args.seed, n_jobs=args.n_jobs)
                seconds[spec] += time.process_time() - t0
                start = (record["C"], record["gamma"])
                points[spec] += record["points_scored"]
                chosen[spec].append((str(held), float(taus[t]), record["C"], record["gamma"]))
                fold_preds[t] = state.predict(H_test[t])
            preds[spec].append(fold_preds)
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
                      f"{seconds[spec]:.0f}", str(points[spec]))
    Console().print(table)
    for spec, v in out["vs_reference"].items():
        Console().print(f"{spec} vs {v['reference']}: mean {v['mean_diff']:+.3f}, worst τ "
                        f"{v['worst_tau_diff']:+.3f} -> {'passes' if v['passes'] else 'FAILS'}")


if __name__ == "__main__":
    main()
