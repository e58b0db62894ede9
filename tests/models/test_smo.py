"""The compiled libsvm solver (cttm.models._smo) against scikit-learn's SVC, bit for bit."""

import platform

import numpy as np
import pytest
from sklearn.metrics.pairwise import euclidean_distances
from sklearn.svm import SVC

from cttm.models._smo import LIBSVM_TOL, fit_svc, fold_decisions, q_matrix
from cttm.models.svm import _libsvm_class_weight

# Bit for bit where scikit-learn's wheels compile libsvm without fused multiply-add (x86-64);
# where the C compiler fuses (e.g. aarch64) libsvm's own rounding differs and the solutions
# agree only to the solver's tolerance.
X86 = platform.machine().lower() in ("x86_64", "amd64")
pytestmark = pytest.mark.skipif(not X86, reason="bit-exactness with libsvm is claimed on "
                                "x86-64 only (no fused multiply-add in its build)")


def _problem(seed, n, d, give_share=0.4, duplicates=0):
    rng = np.random.default_rng(seed)
    y = (rng.random(n) < give_share).astype(np.int64)
    y[:2] = [0, 1]
    X = rng.normal(size=(n, d)) + 0.7 * y[:, None]
    if duplicates:  # identical rows: zero-curvature pairs (quad_coef ≤ 0 → τ)
        X[-duplicates:] = X[:duplicates]
    return y, euclidean_distances(X, squared=True)


def _compare(K, y, train, test, C, class_weight):
    weights = _libsvm_class_weight(y[train], class_weight)
    svc = SVC(kernel="precomputed", C=C, class_weight=weights).fit(
        K[np.ix_(train, train)], y[train])
    expected = svc.decision_function(K[np.ix_(test, train)])
    Q, QD, order = q_matrix(K, train, y[train])
    w = weights or {0: 1.0, 1: 1.0}
    got, n_iter = fold_decisions(K, Q, QD, order, train, test, y[train], C, w[0], w[1],
                                 LIBSVM_TOL)
    np.testing.assert_array_equal(got, expected)
    assert n_iter == svc.n_iter_[0]
    return n_iter


@pytest.mark.parametrize("seed", range(12))
@pytest.mark.parametrize("class_weight", ["balanced", None])
def test_decisions_and_iterations_equal_sklearn(seed, class_weight):
    rng = np.random.default_rng(100 + seed)
    n, d = int(rng.integers(20, 300)), int(rng.integers(2, 40))
    y, D = _problem(seed, n, d, give_share=float(rng.uniform(0.1, 0.6)),
                       duplicates=int(rng.integers(0, 6)))
    K = np.exp(-(2.0 ** rng.integers(-7, 3) / d) * D)
    rows = np.concatenate([[0, 1], 2 + rng.permutation(n - 2)])  # rows 0, 1: both classes
    train, test = np.sort(rows[: int(0.75 * n)]), rows[int(0.75 * n):]  # test unsorted
    for C in (2.0 ** -5, 2.0 ** -1, 2.0, 2.0 ** 7):
        _compare(K, y, train, test, C, class_weight)


def test_long_solve_with_shrinking_and_gradient_reconstruction():
    # 1000 training rows: thousands of iterations, so the solver shrinks (every 1000
    # iterations) and reconstructs the gradient before it stops, as libsvm does.
    y, D = _problem(7, 1200, 6, give_share=0.35)
    K = np.exp(-0.5 * D)
    train, test = np.arange(0, 1200, 1)[:1000], np.arange(1000, 1200)
    iterations = [_compare(K, y, train, test, C, "balanced") for C in (2.0 ** -3, 2.0 ** 9)]
    assert max(iterations) > 2000


def test_q_matrix_groups_rows_by_class_with_libsvm_signs():
    K = np.arange(36, dtype=np.float64).reshape(6, 6) / 36
    K = (K + K.T) / 2
    rows = np.array([4, 0, 5, 2])
    labels = np.array([1, 0, 1, 0])
    Q, QD, order = q_matrix(K, rows, labels)
    np.testing.assert_array_equal(order, [1, 3, 0, 2])  # class 0 first, each in order
    src = rows[order]
    sign = np.where(labels[order] == 0, 1.0, -1.0)
    np.testing.assert_array_equal(
        Q, (sign[:, None] * sign[None, :] * K[np.ix_(src, src)]).astype(np.float32))
    np.testing.assert_array_equal(QD, K[src, src])
    assert Q.dtype == np.float32


def test_one_row_of_a_class():
    y, D = _problem(3, 40, 3, give_share=0.0)
    y[:] = 0
    y[5] = 1
    K = np.exp(-0.3 * D)
    _compare(K, y, np.arange(30), np.arange(30, 40), 1.0, "balanced")


@pytest.mark.parametrize("seed", range(6))
@pytest.mark.parametrize("class_weight", ["balanced", None])
def test_fit_on_all_rows_equals_sklearn_svc_attributes(seed, class_weight):
    rng = np.random.default_rng(200 + seed)
    n, d = int(rng.integers(30, 400)), int(rng.integers(2, 30))
    y, D = _problem(seed, n, d, give_share=float(rng.uniform(0.15, 0.6)))
    K = np.exp(-(2.0 ** rng.integers(-6, 2) / d) * D)
    for C in (2.0 ** -5, 2.0 ** -1, 2.0 ** 5):
        weights = _libsvm_class_weight(y, class_weight)
        svc = SVC(kernel="precomputed", C=C, class_weight=weights).fit(K, y)
        w = weights or {0: 1.0, 1: 1.0}
        support, dual_coef, intercept, n_iter = fit_svc(K, y, C, w[0], w[1])
        np.testing.assert_array_equal(support, svc.support_)
        np.testing.assert_array_equal(dual_coef, svc.dual_coef_[0])
        assert intercept == svc.intercept_[0] and n_iter == svc.n_iter_[0]
