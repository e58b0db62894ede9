"""libsvm's C-SVC solver on a precomputed kernel, compiled, bit for bit.

The SVM grid searches (CTTM, Ishii, CTTM+) fit hundreds of RBF SVMs on blocks of one
precomputed kernel matrix. Through scikit-learn each fit hands libsvm a fresh kernel block,
and libsvm fills its float32 Q-matrix cache one kernel value at a time through a function
pointer; at the grid's small C nearly every training row becomes a support vector, so
nearly every iteration misses the cache for two columns (scikit-learn's fits take ≈ 19 µs an
iteration on CTTM's descriptors, per-fit overhead included; this solver ≈ 7 µs:
`benchmarks/bench_svm.py`). No library exposes libsvm's solver with a dense Q matrix that
several fits share, so this module reimplements the one path the searches use:

- `SVC(kernel="precomputed", C=C, class_weight={0: w0, 1: w1}, tol=1e-3, shrinking=True)`
  with two classes labelled 0 and 1 (scikit-learn 1.x's bundled libsvm: labels sorted, class
  0 the solver's +1, per-row bounds C·w_class, the SMO of Fan, Chen & Lin 2005 with
  second-order working-set selection, shrinking every min(n, 1000) iterations and gradient
  reconstruction, float32 Q values, the bias from the free variables);
- Q = y yᵀ ∘ K of an inner fold is built once in float32 and shared by every C (`q_matrix`);
- the decision values on the fold's test rows are summed in libsvm's order and sign
  (scikit-learn negates them for two classes), so that a test row's decision, hence the
  F1 score, the chosen grid point and the calibration, are identical to scikit-learn's.

`tests/models/test_smo.py` checks the decisions and iteration counts against scikit-learn on
random problems and `benchmarks/bench_svm.py` on CTTM's descriptors, bit for bit. Every step
keeps libsvm's operation order and types (float32 Q values, float64 sums, no fused
multiply-add: numba compiles without fastmath). That is exact where scikit-learn's wheels
build libsvm without fused multiply-add, as on x86-64; where the C compiler fuses (e.g.
aarch64) libsvm's own roundings differ and the two agree to the solver's tolerance only.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from cttm.exceptions import DataError

__all__ = ["LIBSVM_TOL", "fit_svc", "fold_decisions", "q_matrix", "solve_c_svc"]

LIBSVM_TOL = 1e-3  # SVC's default tol (libsvm's eps)
_TAU = 1e-12
_LOWER, _UPPER, _FREE = 0, 1, 2


@njit(cache=True, nogil=True)
def q_matrix(K, rows, labels):  # pragma: no cover - compiled
    """(Q, QD, order): libsvm's float32 Q of the training `rows` of K, in its row order.

    libsvm groups the rows by class (class 0 first, each in the given order) and gives
    class 0 the sign +1: ``order`` is that grouping (positions into `rows`), Q[a, b] =
    float32(s_a s_b K[rows[order[a]], rows[order[b]]]) and QD[a] the diagonal in float64.
    """
    n = rows.size
    order = np.empty(n, dtype=np.int64)
    k = 0
    for c in range(2):
        for i in range(n):
            if labels[i] == c:
                order[k] = i
                k += 1
    sign = np.empty(n)
    src = np.empty(n, dtype=np.int64)
    for a in range(n):
        src[a] = rows[order[a]]
        sign[a] = 1.0 if labels[order[a]] == 0 else -1.0
    Q = np.empty((n, n), dtype=np.float32)
    QD = np.empty(n)
    for a in range(n):
        row = K[src[a]]
        for b in range(n):
            Q[a, b] = np.float32(sign[a] * sign[b] * row[src[b]])
        QD[a] = row[src[a]]
    return Q, QD, order


@njit(cache=True, nogil=True, inline="always")
def _status(alpha, C):  # pragma: no cover - compiled
    if alpha >= C:
        return _UPPER
    if alpha <= 0:
        return _LOWER
    return _FREE


@njit(cache=True, nogil=True, inline="always")
def _obj_diff(grad_diff, quad_coef):  # pragma: no cover - compiled
    """The objective's decrease for a pair (τ where the curvature is not positive)."""
    if quad_coef > 0:
        return -(grad_diff * grad_diff) / quad_coef
    return -(grad_diff * grad_diff) / _TAU


@njit(cache=True, nogil=True)
def _select(Q, QD, perm, y, G, status, active_size, eps, identity):  # pragma: no cover - compiled
    """Second-order working-set selection; (-1, -1) when the solution is optimal."""
    gmax = -np.inf
    gmax2 = -np.inf
    gmax_idx = -1
    gmin_idx = -1
    obj_diff_min = np.inf
    for t in range(active_size):
        if y[t] == 1:
            if status[t] != _UPPER and -G[t] >= gmax:
                gmax = -G[t]
                gmax_idx = t
        else:
            if status[t] != _LOWER and G[t] >= gmax:
                gmax = G[t]
                gmax_idx = t
    i = gmax_idx
    if i != -1:
        qi = Q[perm[i]]
        qd_i = QD[i]
        two_yi = 2.0 * y[i]
        for j in range(active_size):
            if y[j] == 1:
                if status[j] != _LOWER:
                    grad_diff = gmax + G[j]
                    if G[j] >= gmax2:
                        gmax2 = G[j]
                    if grad_diff > 0:
                        q = np.float64(qi[j if identity else perm[j]])
                        obj_diff = _obj_diff(grad_diff, qd_i + QD[j] - two_yi * q)
                        if obj_diff <= obj_diff_min:
                            gmin_idx = j
                            obj_diff_min = obj_diff
            else:
                if status[j] != _UPPER:
                    grad_diff = gmax - G[j]
                    if -G[j] >= gmax2:
                        gmax2 = -G[j]
                    if grad_diff > 0:
                        q = np.float64(qi[j if identity else perm[j]])
                        obj_diff = _obj_diff(grad_diff, qd_i + QD[j] + two_yi * q)
                        if obj_diff <= obj_diff_min:
                            gmin_idx = j
                            obj_diff_min = obj_diff
    # (No i: no j either, so the solution is optimal whatever gmax2 would be.)
    if gmax + gmax2 < eps or gmin_idx == -1:
        return -1, -1
    return gmax_idx, gmin_idx


@njit(cache=True, nogil=True, inline="always")
def _be_shrunk(i, y, G, status, gmax1, gmax2):  # pragma: no cover - compiled
    if status[i] == _UPPER:
        if y[i] == 1:
            return -G[i] > gmax1
        return -G[i] > gmax2
    if status[i] == _LOWER:
        if y[i] == 1:
            return G[i] > gmax2
        return G[i] > gmax1
    return False


@njit(cache=True, nogil=True, inline="always")
def _add_column(G_bar, q, perm, scale, identity):  # pragma: no cover - compiled
    if identity:  # no row swapped yet: a contiguous loop the compiler vectorises
        for k in range(G_bar.size):
            G_bar[k] += scale * np.float64(q[k])
    else:
        for k in range(G_bar.size):
            G_bar[k] += scale * np.float64(q[perm[k]])


@njit(cache=True, nogil=True)
def _reconstruct(Q, perm, alpha, G, G_bar, p, status, active_size, n):  # pragma: no cover
    """Inactive entries of G from G_bar and the free variables (libsvm's two orders)."""
    if active_size == n:
        return
    for j in range(active_size, n):
        G[j] = G_bar[j] + p[j]
    nr_free = 0
    for j in range(active_size):
        if status[j] == _FREE:
            nr_free += 1
    if nr_free * n > 2 * active_size * (n - active_size):
        for i in range(active_size, n):
            qi = Q[perm[i]]
            for j in range(active_size):
                if status[j] == _FREE:
                    G[i] += alpha[j] * np.float64(qi[perm[j]])
    else:
        for i in range(active_size):
            if status[i] == _FREE:
                qi = Q[perm[i]]
                alpha_i = alpha[i]
                for j in range(active_size, n):
                    G[j] += alpha_i * np.float64(qi[perm[j]])


@njit(cache=True, nogil=True)
def solve_c_svc(Q, QD, y, C, eps, shrinking):  # pragma: no cover - compiled
    """libsvm's Solver::Solve for C-SVC (p = −1, α = 0 at the start).

    Parameters: Q (n, n) float32 with the signs folded in (`q_matrix`), QD (n,) its
    diagonal in float64, y (n,) ±1 int8, C (n,) per-row upper bounds (> 0), eps the stopping
    tolerance, shrinking a bool. Returns (α·y in the given row order, ρ, iterations,
    [rows swapped by shrinking, gradient reconstructions, 1 if it unshrank]).
    """
    n = y.size
    y = y.copy()
    C = C.copy()
    QD = QD.copy()
    alpha = np.zeros(n)
    G = np.full(n, -1.0)
    G_bar = np.zeros(n)
    p = np.full(n, -1.0)
    perm = np.arange(n)
    # α = 0 with positive bounds: every row at its lower bound, so libsvm's initial
    # gradient is p and G_bar is 0.
    status = np.full(n, _LOWER, dtype=np.int8)
    active_size = n
    unshrink = False
    identity = True  # perm is the identity until shrinking swaps two rows
    stats = np.zeros(3, dtype=np.int64)
    counter = min(n, 1000) + 1
    n_iter = 0
    while True:
        counter -= 1
        if counter == 0:
            counter = min(n, 1000)
            if shrinking:
                gmax1 = -np.inf
                gmax2 = -np.inf
                for i in range(active_size):
                    if y[i] == 1:
                        if status[i] != _UPPER and -G[i] >= gmax1:
                            gmax1 = -G[i]
                        if status[i] != _LOWER and G[i] >= gmax2:
                            gmax2 = G[i]
                    else:
                        if status[i] != _UPPER and -G[i] >= gmax2:
                            gmax2 = -G[i]
                        if status[i] != _LOWER and G[i] >= gmax1:
                            gmax1 = G[i]
                if not unshrink and gmax1 + gmax2 <= eps * 10:
                    unshrink = True
                    stats[2] = 1
                    stats[1] += active_size < n
                    _reconstruct(Q, perm, alpha, G, G_bar, p, status, active_size, n)
                    active_size = n
                i = 0
                while i < active_size:
                    if _be_shrunk(i, y, G, status, gmax1, gmax2):
                        active_size -= 1
                        while active_size > i:
                            if not _be_shrunk(active_size, y, G, status, gmax1, gmax2):
                                a = active_size
                                identity = False
                                stats[0] += 1
                                perm[i], perm[a] = perm[a], perm[i]
                                y[i], y[a] = y[a], y[i]
                                G[i], G[a] = G[a], G[i]
                                status[i], status[a] = status[a], status[i]
                                alpha[i], alpha[a] = alpha[a], alpha[i]
                                p[i], p[a] = p[a], p[i]
                                G_bar[i], G_bar[a] = G_bar[a], G_bar[i]
                                C[i], C[a] = C[a], C[i]
                                QD[i], QD[a] = QD[a], QD[i]
                                break
                            active_size -= 1
                    i += 1
        i, j = _select(Q, QD, perm, y, G, status, active_size, eps, identity)
        if i == -1:
            stats[1] += active_size < n
            _reconstruct(Q, perm, alpha, G, G_bar, p, status, active_size, n)
            active_size = n
            i, j = _select(Q, QD, perm, y, G, status, active_size, eps, identity)
            if i == -1:
                break
            counter = 1  # shrink at the next iteration
        n_iter += 1
        qi = Q[perm[i]]
        qj = Q[perm[j]]
        c_i = C[i]
        c_j = C[j]
        old_alpha_i = alpha[i]
        old_alpha_j = alpha[j]
        q_ij = np.float64(qi[perm[j]])
        if y[i] != y[j]:
            quad_coef = QD[i] + QD[j] + 2.0 * q_ij
            if quad_coef <= 0:
                quad_coef = _TAU
            delta = (-G[i] - G[j]) / quad_coef
            diff = alpha[i] - alpha[j]
            alpha[i] += delta
            alpha[j] += delta
            if diff > 0:
                if alpha[j] < 0:
                    alpha[j] = 0.0
                    alpha[i] = diff
            else:
                if alpha[i] < 0:
                    alpha[i] = 0.0
                    alpha[j] = -diff
            if diff > c_i - c_j:
                if alpha[i] > c_i:
                    alpha[i] = c_i
                    alpha[j] = c_i - diff
            else:
                if alpha[j] > c_j:
                    alpha[j] = c_j
                    alpha[i] = c_j + diff
        else:
            quad_coef = QD[i] + QD[j] - 2.0 * q_ij
            if quad_coef <= 0:
                quad_coef = _TAU
            delta = (G[i] - G[j]) / quad_coef
            total = alpha[i] + alpha[j]
            alpha[i] -= delta
            alpha[j] += delta
            if total > c_i:
                if alpha[i] > c_i:
                    alpha[i] = c_i
                    alpha[j] = total - c_i
            else:
                if alpha[j] < 0:
                    alpha[j] = 0.0
                    alpha[i] = total
            if total > c_j:
                if alpha[j] > c_j:
                    alpha[j] = c_j
                    alpha[i] = total - c_j
            else:
                if alpha[i] < 0:
                    alpha[i] = 0.0
                    alpha[j] = total
        delta_alpha_i = alpha[i] - old_alpha_i
        delta_alpha_j = alpha[j] - old_alpha_j
        if identity:
            for k in range(active_size):
                G[k] += np.float64(qi[k]) * delta_alpha_i + np.float64(qj[k]) * delta_alpha_j
        else:
            for k in range(active_size):
                pk = perm[k]
                G[k] += np.float64(qi[pk]) * delta_alpha_i + np.float64(qj[pk]) * delta_alpha_j
        ui = status[i] == _UPPER
        uj = status[j] == _UPPER
        status[i] = _status(alpha[i], c_i)
        status[j] = _status(alpha[j], c_j)
        # G_bar gains (loses) C·Q column of a variable that reached (left) its upper bound;
        # g − c·q equals g + (−c)·q in IEEE arithmetic, so one signed update serves both.
        if ui != (status[i] == _UPPER):
            _add_column(G_bar, qi, perm, -c_i if ui else c_i, identity)
        if uj != (status[j] == _UPPER):
            _add_column(G_bar, qj, perm, -c_j if uj else c_j, identity)
    # ρ from the free variables, else the middle of the bounds (calculate_rho).
    nr_free = 0
    ub = np.inf
    lb = -np.inf
    sum_free = 0.0
    for i in range(active_size):
        yg = y[i] * G[i]
        if status[i] == _UPPER:
            if y[i] == -1:
                ub = ub if ub < yg else yg
            else:
                lb = lb if lb > yg else yg
        elif status[i] == _LOWER:
            if y[i] == 1:
                ub = ub if ub < yg else yg
            else:
                lb = lb if lb > yg else yg
        else:
            nr_free += 1
            sum_free += yg
    rho = sum_free / nr_free if nr_free > 0 else (ub + lb) / 2
    coef = np.empty(n)
    for i in range(n):
        coef[perm[i]] = alpha[i] * y[i]
    return coef, rho, n_iter, stats


@njit(cache=True, nogil=True)
def _decisions(K, test_rows, sv_rows, sv_coef, rho):  # pragma: no cover - compiled
    """scikit-learn's decision values: −(Σ_s coef_s K[row, sv_s] − ρ), libsvm's order."""
    out = np.empty(test_rows.size)
    for r in range(test_rows.size):
        krow = K[test_rows[r]]
        total = 0.0
        for s in range(sv_rows.size):
            total += sv_coef[s] * krow[sv_rows[s]]
        out[r] = -(total - rho)
    return out


@njit(cache=True, nogil=True)
def _solve_grouped(Q, QD, order, labels, C, w0, w1, eps):  # pragma: no cover - compiled
    """`solve_c_svc` on `q_matrix`'s grouping: class 0 is +1 with bound W·(C·w0), W = 1."""
    y = np.empty(order.size, dtype=np.int8)
    bounds = np.empty(order.size)
    for a in range(order.size):
        if labels[order[a]] == 0:
            y[a] = 1
            bounds[a] = 1.0 * (C * w0)
        else:
            y[a] = -1
            bounds[a] = 1.0 * (C * w1)
    coef, rho, n_iter, _ = solve_c_svc(Q, QD, y, bounds, eps, True)
    return coef, rho, n_iter


@njit(cache=True, nogil=True)
def fold_decisions(K, Q, QD, order, train, test, labels, C, w0, w1,
                   eps):  # pragma: no cover - compiled
    """Decision values on `test` of the C-SVC fitted on `train` (rows of K), as scikit-learn's.

    ``(Q, QD, order) = q_matrix(K, train, labels)``; `labels` (0/1) of the training rows in
    `train`'s order; the bounds are C·w0 for class 0 and C·w1 for class 1 (libsvm's
    weighted C). Returns (decisions, iterations).
    """
    n = train.size
    coef, rho, n_iter = _solve_grouped(Q, QD, order, labels, C, w0, w1, eps)
    n_sv = 0
    for a in range(n):
        if coef[a] != 0.0:
            n_sv += 1
    sv_rows = np.empty(n_sv, dtype=np.int64)
    sv_coef = np.empty(n_sv)
    k = 0
    for a in range(n):
        if coef[a] != 0.0:
            sv_rows[k] = train[order[a]]
            sv_coef[k] = coef[a]
            k += 1
    return _decisions(K, test, sv_rows, sv_coef, rho), n_iter


@njit(cache=True, nogil=True)
def _fit_all(K, labels, C, w0, w1, eps):  # pragma: no cover - compiled
    Q, QD, order = q_matrix(K, np.arange(labels.size), labels)
    coef, rho, n_iter = _solve_grouped(Q, QD, order, labels, C, w0, w1, eps)
    keep = coef != 0.0
    return order[keep], coef[keep], rho, n_iter


def fit_svc(K: np.ndarray, labels: np.ndarray, C: float, w0: float, w1: float,
            eps: float = LIBSVM_TOL) -> tuple[np.ndarray, np.ndarray, float, int]:
    """scikit-learn's ``SVC(kernel="precomputed")`` fitted on all rows of K, as arrays.

    Returns (``support_``, ``dual_coef_[0]``, ``intercept_[0]``, ``n_iter_[0]``) as
    scikit-learn gives them for two classes labelled 0/1 with class weights w0, w1: the
    support vectors in libsvm's order (class 0 first), their coefficients negated and ρ as
    the intercept (scikit-learn flips both signs for two classes).
    """
    K = np.ascontiguousarray(K, dtype=np.float64)
    labels = np.asarray(labels, dtype=np.int64)
    if K.ndim != 2 or K.shape != (labels.size, labels.size):
        raise DataError(f"The kernel must be square with one row per label: got {K.shape} "
                        f"for {labels.size} labels.")
    if not np.all((labels == 0) | (labels == 1)):
        raise DataError("The labels must be 0 (keep) and 1 (give).")
    if not (C > 0 and w0 > 0 and w1 > 0):
        raise DataError(f"C and the class weights must be positive: got C={C}, "
                        f"weights {w0}, {w1}.")
    support, coef, rho, n_iter = _fit_all(K, labels, float(C), float(w0), float(w1),
                                          float(eps))
    return support, -coef, float(rho), int(n_iter)

