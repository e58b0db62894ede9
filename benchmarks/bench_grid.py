"""Does CTTM's small default SVM grid lose anything against the paper's full grid?

    python benchmarks/bench_grid.py [--folds 3] [--json]

On the built-in simulated dataset, for the first `--folds` leave-one-subject-out folds:
fit CTTM once (its descriptors do not depend on the grid), then fit each τ's SVM with the
'small' grid (3 × 3) and with the 'paper' grid (11 × 10, §V-C) on the same training
descriptors, and score both on the held-out subject. Prints pooled F1(give) per τ for
each grid and the SVM search time of each.
"""

from __future__ import annotations

import argparse
import json
import time

import numpy as np

from cttm.data.synthetic import simulate
from cttm.evaluation.metrics import classification_metrics
from cttm.models.cttm import CTTMClassifier
from cttm.models.svm import fit_rbf_svm


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--folds", type=int, default=3)
    parser.add_argument("--json", action="store_true")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--grids", default="small,paper",
                        help="which grids to run (the paper grid takes ~6 min a fold)")
    args = parser.parse_args()
    ev = simulate(seed=args.seed).events
    subjects = np.unique(ev.subjects)[: args.folds]
    taus = np.array([0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8, 0.9, 1.0])
    y_true: list[np.ndarray] = []
    grids = [g for g in args.grids.split(",") if g]
    preds: dict[str, list[list[np.ndarray]]] = {g: [] for g in grids}
    seconds = dict.fromkeys(grids, 0.0)
    chosen: dict[str, list] = {g: [] for g in grids}
    for held in subjects:
        test = ev.subjects == held
        X_train = [x for x, t in zip(ev.X, test, strict=True) if not t]
        X_test = [x for x, t in zip(ev.X, test, strict=True) if t]
        model = CTTMClassifier(channel_names=ev.channel_names, random_state=args.seed,
                               n_jobs=-1, per_tau=True, taus=(1.0,))
        model.fit(X_train, ev.y[~test], groups=ev.subjects[~test])
        H_train = model._descriptors(X_train, taus)
        H_test = model._descriptors(X_test, taus)
        y_true.append(ev.y[test])
        for grid in grids:
            fold_preds = []
            for t in range(taus.size):
                t0 = time.perf_counter()
                state, search = fit_rbf_svm(H_train[t], ev.y[~test], ev.subjects[~test],
                                            grid=grid, random_state=args.seed)
                seconds[grid] += time.perf_counter() - t0
                chosen[grid].append((float(taus[t]), search["C"], search["gamma"]))
                fold_preds.append(state.predict(H_test[t]))
            preds[grid].append(fold_preds)
    y = np.concatenate(y_true)
    out = {"folds": [str(s) for s in subjects], "taus": taus.tolist(), "seconds": seconds,
           "f1_give": {}, "chosen": chosen}
    for grid in grids:
        out["f1_give"][grid] = [
            classification_metrics(y, np.concatenate([f[t] for f in preds[grid]]))["f1_give"]
            for t in range(taus.size)]
    if args.json:
        print(json.dumps(out, indent=2))
        return
    from rich.console import Console
    from rich.table import Table

    table = Table(title=f"CTTM F1(give), folds held out: {', '.join(out['folds'])}")
    table.add_column("grid")
    for t in taus:
        table.add_column(f"{t:g}", justify="right")
    table.add_column("search s", justify="right")
    for grid in grids:
        table.add_row(grid, *[f"{v:.3f}" for v in out["f1_give"][grid]],
                      f"{seconds[grid]:.0f}")
    Console().print(table)


if __name__ == "__main__":
    main()
