"""The SVM search's fits: scikit-learn's SVC against the compiled libsvm solver, one core.

    python benchmarks/bench_svm.py [--taus 0.1,0.5,1] [--json]

On one CTTM fold of the built-in simulated dataset (first subject held out, 1944 training
events × 500-d NHNF descriptors), every point of the default 4 × 4 grid is fitted on every
inner fold (GroupKFold(5)) at each τ given, twice: as the search ran before
(`SVC(kernel="precomputed")` on each inner fold's kernel blocks, class weights resolved,
scikit-learn's checks skipped) and as it runs now (`cttm.models._smo`: one float32 Q matrix
per inner fold and γ, shared by the four C; each side cuts or builds its matrices once per
inner fold and γ). Prints both CPU times, the ratio, the fits per second and the solver
iterations, and checks that every fit's decision values on the inner fold's test rows and
its iteration count are identical (the script fails if not). Then the RBF decision of a
fitted readout: the previous loop order (support vectors outermost) against the current
one (support vectors innermost, `cttm.models.svm._rbf_decision`), identical values.
"""

from __future__ import annotations

import argparse
import json
import os
import time

import numpy as np
from numba import njit
from sklearn import config_context
from sklearn.metrics.pairwise import euclidean_distances
from sklearn.svm import SVC

from cttm.data.synthetic import SimulatorConfig, simulate
from cttm.experiment import make_estimator
from cttm.models._smo import LIBSVM_TOL, fold_decisions, q_matrix
from cttm.models.svm import _libsvm_class_weight, _rbf_decision, grid_values, inner_splits


def fold_descriptors(taus: list[float]) -> tuple[dict[float, np.ndarray], np.ndarray, np.ndarray]:
    """CTTM's training descriptors of one fold at `taus`, with labels and subjects."""
    events = simulate(SimulatorConfig(), seed=0).events
    held = events.subjects == np.unique(events.subjects)[0]
    X_train = [x for x, h in zip(events.X, held, strict=True) if not h]
    y, groups = events.y[~held], events.subjects[~held]
    model = make_estimator("cttm", channel_names=events.channel_names, seed=0, n_jobs=1)
    descriptors = {}
    for piece in model.start_fit(X_train, y, groups=groups):
        (blocks, piece_taus) = piece.args
        for H, tau in zip(blocks, piece_taus, strict=True):
            if any(abs(tau - t) < 1e-9 for t in taus):
                descriptors[tau] = H
    return descriptors, y, groups


def compare(H: np.ndarray, y: np.ndarray, groups: np.ndarray) -> dict[str, float]:
    """Both ways of fitting every (γ, C, inner fold) of the default grid on H, timed."""
    scale = H.std(axis=0)
    scale[scale == 0] = 1.0
    Z = (H - H.mean(axis=0)) / scale
    D = euclidean_distances(Z, squared=True)
    splits, _ = inner_splits(y, groups, 5, 0)
    c_values, gamma_values = grid_values("small", H.shape[1])
    before = after = 0.0
    fits = iterations = 0
    for gamma in gamma_values:
        K = np.exp(-gamma * D)
        for train, test in splits:
            weights = _libsvm_class_weight(y[train], "balanced")
            t0 = time.process_time()
            Q, QD, order = q_matrix(K, train, y[train])
            after += time.process_time() - t0
            t0 = time.process_time()  # the blocks once per fold and γ, as the search cut them
            k_train, k_test = K[np.ix_(train, train)], K[np.ix_(test, train)]
            before += time.process_time() - t0
            for C in c_values:
                t0 = time.process_time()
                with config_context(assume_finite=True, skip_parameter_validation=True):
                    svc = SVC(kernel="precomputed", C=C, class_weight=weights).fit(
                        k_train, y[train])
                    expected = svc.decision_function(k_test)
                before += time.process_time() - t0
                t0 = time.process_time()
                got, n_iter = fold_decisions(K, Q, QD, order, train, test, y[train], C,
                                             weights[0], weights[1], LIBSVM_TOL)
                after += time.process_time() - t0
                if not (np.array_equal(got, expected) and n_iter == svc.n_iter_[0]):
                    raise SystemExit(f"MISMATCH at γ={gamma:g}, C={C:g}: the compiled solver "
                                     f"differs from scikit-learn's SVC")
                fits += 1
                iterations += n_iter
    return {"fits": fits, "sklearn_s": before, "compiled_s": after,
            "ratio": before / after, "fits_per_s": fits / after,
            "mean_iterations": iterations / fits,
            "us_per_iteration": 1e6 * after / iterations}


@njit(cache=True)
def _rbf_decision_before(Z, sv, coef, gamma):  # pragma: no cover - compiled
    """The RBF decision as computed before this benchmark's round (same sums, same order)."""
    out = np.zeros(Z.shape[0])
    for i in range(Z.shape[0]):
        total = 0.0
        for s in range(sv.shape[0]):
            d2 = 0.0
            for j in range(Z.shape[1]):
                diff = Z[i, j] - sv[s, j]
                d2 += diff * diff
            total += coef[s] * np.exp(-gamma * d2)
        out[i] = total
    return out


def decision_speed(n_rows: int = 400, n_sv: int = 1500, dim: int = 500) -> dict[str, float]:
    """CPU s of both RBF decision loops on random rows; fails unless the values are equal."""
    rng = np.random.default_rng(0)
    Z, sv, coef = rng.normal(size=(n_rows, dim)), rng.normal(size=(n_sv, dim)), \
        rng.normal(size=n_sv)
    columns = np.ascontiguousarray(sv.T)
    _rbf_decision_before(Z[:1], sv, coef, 0.002)  # compile both first
    _rbf_decision(Z[:1], columns, coef, 0.002)
    t0 = time.process_time()
    before = _rbf_decision_before(Z, sv, coef, 0.002)
    t1 = time.process_time()
    after = _rbf_decision(Z, columns, coef, 0.002)
    t2 = time.process_time()
    if not np.array_equal(before, after):
        raise SystemExit("MISMATCH: the RBF decision loops differ")
    return {"rows": n_rows, "support_vectors": n_sv, "dim": dim, "before_s": t1 - t0,
            "now_s": t2 - t1, "ratio": (t1 - t0) / (t2 - t1)}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--taus", default="0.1,0.5,1")
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    args = parser.parse_args()
    taus = [float(t) for t in args.taus.split(",")]
    descriptors, y, groups = fold_descriptors(taus)
    warm = np.arange(8)  # compile the solver before timing it
    labels = warm % 2
    K = np.exp(-np.subtract.outer(warm, warm) ** 2 / 8.0)
    fold_decisions(K, *q_matrix(K, warm, labels), warm, warm, labels, 1.0, 1.0, 1.0,
                   LIBSVM_TOL)
    rows = {f"{tau:g}": compare(H, y, groups) for tau, H in sorted(descriptors.items())}
    out = {"load_average": os.getloadavg(), "events": int(y.size), "taus": rows,
           "decision": decision_speed()}
    if args.json:
        print(json.dumps(out, indent=1))
        return
    from rich.console import Console
    from rich.table import Table

    table = Table(title=f"SVM search fits, one CTTM fold ({y.size} training events), one "
                        f"core, load {out['load_average'][0]:.1f}; all decisions identical")
    for col in ("τ", "fits", "scikit-learn SVC s", "compiled s", "ratio", "fits/s",
                "iterations/fit", "µs/iteration"):
        table.add_column(col, justify="right")
    for tau, r in rows.items():
        table.add_row(tau, str(r["fits"]), f"{r['sklearn_s']:.2f}", f"{r['compiled_s']:.2f}",
                      f"{r['ratio']:.2f}×", f"{r['fits_per_s']:.0f}",
                      f"{r['mean_iterations']:.0f}", f"{r['us_per_iteration']:.1f}")
    Console().print(table)
    d = out["decision"]
    Console().print(f"RBF decision, {d['rows']} rows × {d['support_vectors']} support vectors "
                    f"× {d['dim']}-d: {d['before_s']:.3f} s before, {d['now_s']:.3f} s now, "
                    f"{d['ratio']:.2f}×, identical values")


if __name__ == "__main__":
    from cttm._parallel import single_thread_blas

    with single_thread_blas():
        main()
