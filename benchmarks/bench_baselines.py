"""Speed of the DTW-kNN baseline's predict: 200 test events × 40 templates × 10 τ, m = 10.

Prints the wall time and throughput (DTW pairs per second) of `DTWClassifier.predict`
over the paper's ten τ — feature extraction of queries and template prefixes included —
and of the pruned nearest-template kernel alone; ``--json`` prints one JSON object.

    python benchmarks/bench_baselines.py [--json] [--n-test 200] [--repeat 3]
"""

from __future__ import annotations

import argparse
import json
import platform
import time

import numpy as np

from cttm._prefix import prefix_length
from cttm.config import PAPER_TAUS
from cttm.models.dtw import DTWClassifier, _class_knn, _pack


def _events(rng: np.random.Generator, n: int, n_channels: int) -> tuple[list, np.ndarray]:
    """Events of 20–39 samples (L_k < 40, §IV-C.1); give events carry a bump in channel 0."""
    y = rng.integers(0, 2, size=n)
    X = []
    for label in y:
        length = int(rng.integers(20, 40))
        x = rng.normal(size=(length, n_channels))
        x[:, 0] += 2.0 * label * np.sin(np.linspace(0, np.pi, length))
        X.append(x)
    return X, y


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    parser.add_argument("--n-test", type=int, default=200)
    parser.add_argument("--n-templates", type=int, default=20, help="per class")
    parser.add_argument("--n-features", type=int, default=10)
    parser.add_argument("--repeat", type=int, default=3, help="best of this many runs")
    args = parser.parse_args()

    rng = np.random.default_rng(0)
    X_train, y_train = _events(rng, 4 * args.n_templates, 12)
    X_test, _ = _events(rng, args.n_test, 12)
    clf = DTWClassifier(n_templates=args.n_templates, n_features=args.n_features,
                        random_state=0).fit(X_train, y_train)
    n_templates = len(clf.templates_)
    prefixes = {t: [x[: prefix_length(len(x), t)] for x in X_test] for t in PAPER_TAUS}

    clf.predict(prefixes[0.5][:2], tau=0.5)  # compile (or load the numba cache) first
    pairs = args.n_test * n_templates * len(PAPER_TAUS)

    def run_predict() -> None:
        for t in PAPER_TAUS:
            clf.predict(prefixes[t], tau=t)

    encoded = {}
    for t in PAPER_TAUS:
        q = _pack(clf.feature_extractor_.transform(prefixes[t]))
        tpl = _pack(clf.feature_extractor_.transform(
            [x[: prefix_length(len(x), t)] for x in clf.templates_]))
        encoded[t] = (q, tpl)
    labels = clf.template_labels_.astype(np.int64)

    def run_kernel() -> None:
        for (q_data, q_off), (t_data, t_off) in encoded.values():
            _class_knn(q_data, q_off, t_data, t_off, labels, 2, 1, -1.0, -1, 0)

    def best_of(fn) -> float:
        times = []
        for _ in range(args.repeat):
            start = time.perf_counter()
            fn()
            times.append(time.perf_counter() - start)
        return min(times)

    predict_s = best_of(run_predict)
    kernel_s = best_of(run_kernel)
    result = {
        "benchmark": "dtw_predict",
        "n_test": args.n_test,
        "n_templates": n_templates,
        "n_taus": len(PAPER_TAUS),
        "n_features": args.n_features,
        "pairs": pairs,
        "predict_s": predict_s,
        "predict_pairs_per_s": pairs / predict_s,
        "kernel_s": kernel_s,
        "kernel_pairs_per_s": pairs / kernel_s,
        "python": platform.python_version(),
        "machine": platform.machine(),
    }
    if args.json:
        print(json.dumps(result))
    else:
        print(f"DTW predict: {args.n_test} test × {n_templates} templates × "
              f"{len(PAPER_TAUS)} τ, m = {args.n_features} ({pairs} pairs)")
        print(f"  predict (with feature extraction): {predict_s:.3f} s, "
              f"{pairs / predict_s:,.0f} pairs/s")
        print(f"  nearest-template kernel only:      {kernel_s:.3f} s, "
              f"{pairs / kernel_s:,.0f} pairs/s")


if __name__ == "__main__":
    from cttm._parallel import single_thread_blas

    with single_thread_blas():  # as the `cttm` commands run (see cttm._parallel)
        main()
