"""The compiled libsvm solver (cttm.models._smo) against scikit-learn's SVC, bit for bit."""

import platform

import numpy as np
import pytest
from sklearn.metrics.pairwise import euclidean_distances
from sklearn.svm import SVC

from cttm.exceptions import DataError
from cttm.models._smo import LIBSVM_TOL, fit_svc, fold_decisions, q_matrix, solve_c_svc
from cttm.models.svm import _libsvm_class_weight

# Bit for bit where scikit-learn's wheels compile libsvm without fused multiply-add (x86-64);
# where the C compiler fuses (e.g. aarch64) libsvm's own rounding differs and the solutions
# agree only to the solver's tolerance.
X86 = platform.machine().lower() in ("x86_64", "amd64")
exact = pytest.mark.skipif(not X86, reason="bit-exactness with libsvm is claimed on x86-64 "
                           "only (no fused multiply-add in its build); "
                           "test_agrees_with_sklearn_to_the_tolerance runs everywhere")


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


@exact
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


@exact
def test_long_solve_with_shrinking_and_gradient_reconstruction():
    # 1000 training rows, large C: thousands of iterations, rows swapped out by shrinking,
    # the unshrink step and gradient reconstructions, all as libsvm does them.
    y, D = _problem(7, 1200, 6, give_share=0.35)
    K = np.exp(-0.5 * D)
    train, test = np.arange(1000), np.arange(1000, 1200)
    for C in (2.0 ** -3, 2.0 ** 9):
        _compare(K, y, train, test, C, "balanced")
    Q, QD, order = q_matrix(K, train, y[train])
    sign = np.where(y[train][order] == 0, 1, -1).astype(np.int8)
    w = _libsvm_class_weight(y[train], "balanced")
    bounds = np.where(sign == 1, 2.0 ** 9 * w[0], 2.0 ** 9 * w[1])
    _, _, n_iter, (swaps, reconstructions, unshrank) = solve_c_svc(Q, QD, sign, bounds,
                                                                   LIBSVM_TOL, True)
    assert n_iter > 2000 and swaps > 0 and reconstructions > 0 and unshrank == 1


@pytest.mark.parametrize("seed", range(4))
def test_agrees_with_sklearn_to_the_tolerance(seed):
    # On every platform (bit for bit on x86-64): the same labels on almost every test row
    # and decisions within the solver's tolerance of libsvm's.
    y, D = _problem(300 + seed, 200, 8)
    K = np.exp(-(0.5 / 8) * D)
    train, test = np.arange(150), np.arange(150, 200)
    weights = _libsvm_class_weight(y[train], "balanced")
    for C in (2.0 ** -3, 2.0 ** 3):
        svc = SVC(kernel="precomputed", C=C, class_weight=weights).fit(
            K[np.ix_(train, train)], y[train])
        expected = svc.decision_function(K[np.ix_(test, train)])
        Q, QD, order = q_matrix(K, train, y[train])
        got, _ = fold_decisions(K, Q, QD, order, train, test, y[train], C, weights[0],
                                weights[1], LIBSVM_TOL)
        np.testing.assert_allclose(got, expected, rtol=0, atol=2e-2)
        assert np.mean((got > 0) == (expected > 0)) >= 0.96


def test_fit_svc_refuses_bad_labels_and_shapes():
    K = np.eye(4)
    with pytest.raises(DataError, match="0 \\(keep\\) and 1 \\(give\\)"):
        fit_svc(K, np.array([0, 1, 2, 1]), 1.0, 1.0, 1.0)
    with pytest.raises(DataError, match="square"):
        fit_svc(K[:3], np.array([0, 1, 0, 1]), 1.0, 1.0, 1.0)
    with pytest.raises(DataError, match="positive"):
        fit_svc(K, np.array([0, 1, 0, 1]), 0.0, 1.0, 1.0)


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


@exact
def test_one_row_of_a_class():
    y, D = _problem(3, 40, 3, give_share=0.0)
    y[:] = 0
    y[5] = 1
    K = np.exp(-0.3 * D)
    _compare(K, y, np.arange(30), np.arange(30, 40), 1.0, "balanced")


@exact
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
