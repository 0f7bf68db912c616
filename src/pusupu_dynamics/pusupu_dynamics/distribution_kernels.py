"""The force distributions of one sample, compiled: the small dense algebra they need
(Gram matrix, Cholesky, LU, the extreme eigenvalues of a symmetric matrix), the condition
number of G and the three distributions of F' over the seven branches (non-redundant,
weighted least squares with W = I, exact minimax; Dou et al. 2014 eq. 49, docs/design.md
§5.4). The numpy module ``distribution`` is the labelled reference they are tested
against; :func:`pusupu_dynamics.fast.solve` calls them per sample.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from . import checks

# the settings of mechanism_kernels: a division by zero gives inf/NaN, no Python-style checks
_jit = njit(cache=True, error_model="numpy")

# the branch numbering as numba constants (the contract's, through checks): branch 6 and M_c
_REDUNDANT = checks.REDUNDANT_BRANCH
_M_C = checks.CONSTRAINT_TORQUE


# ------------------------------------------------------ small dense algebra
@_jit
def _gram(G):
    """A = G G^T (6, 6)."""
    n, m = G.shape
    A = np.empty((n, n))
    for a in range(n):
        for b in range(a, n):
            acc = 0.0
            for c in range(m):
                acc += G[a, c] * G[b, c]
            A[a, b] = acc
            A[b, a] = acc
    return A


@_jit
def _cholesky(A):
    """Lower Cholesky factor of a symmetric positive definite A (NaN if it is not)."""
    n = A.shape[0]
    C = np.zeros((n, n))
    for j in range(n):
        acc = A[j, j]
        for k in range(j):
            acc -= C[j, k] * C[j, k]
        piv = math.sqrt(acc) if acc > 0.0 else np.nan
        C[j, j] = piv
        for i in range(j + 1, n):
            acc = A[i, j]
            for k in range(j):
                acc -= C[i, k] * C[j, k]
            C[i, j] = acc / piv
    return C


@_jit
def _chol_solve(C, b):
    n = C.shape[0]
    y = np.empty(n)
    for i in range(n):
        acc = b[i]
        for k in range(i):
            acc -= C[i, k] * y[k]
        y[i] = acc / C[i, i]
    x = np.empty(n)
    for i in range(n - 1, -1, -1):
        acc = y[i]
        for k in range(i + 1, n):
            acc -= C[k, i] * x[k]
        x[i] = acc / C[i, i]
    return x


@_jit
def _lu_solve(A, b):
    """x with A x = b by Gaussian elimination with partial pivoting (A is copied)."""
    n = A.shape[0]
    U = A.copy()
    x = b.copy()
    for j in range(n):
        piv = j
        for i in range(j + 1, n):
            if abs(U[i, j]) > abs(U[piv, j]):
                piv = i
        if piv != j:
            for k in range(n):
                U[j, k], U[piv, k] = U[piv, k], U[j, k]
            x[j], x[piv] = x[piv], x[j]
        for i in range(j + 1, n):
            f = U[i, j] / U[j, j]
            for k in range(j, n):
                U[i, k] -= f * U[j, k]
            x[i] -= f * x[j]
    for i in range(n - 1, -1, -1):
        acc = x[i]
        for k in range(i + 1, n):
            acc -= U[i, k] * x[k]
        x[i] = acc / U[i, i]
    return x


@_jit
def _sym_eig_extremes(A):
    """(smallest, largest) eigenvalue of a small symmetric A by cyclic Jacobi rotations.

    Jacobi converges quadratically and is accurate to rounding relative to ||A||;
    the sweep limit is a guard only (6 x 6 converges in < 10 sweeps).
    """
    n = A.shape[0]
    a = A.copy()
    for sweep in range(50):
        off = 0.0
        diag = 0.0
        for i in range(n):
            diag += a[i, i] * a[i, i]
            for j in range(i + 1, n):
                off += a[i, j] * a[i, j]
        if not off > 1e-36 * diag:   # also stops on NaN
            break
        for i in range(n - 1):
            for j in range(i + 1, n):
                aij = a[i, j]
                if aij == 0.0:
                    continue
                theta = (a[j, j] - a[i, i]) / (2.0 * aij)
                t = 1.0 / (abs(theta) + math.sqrt(theta * theta + 1.0))
                if theta < 0.0:
                    t = -t
                c = 1.0 / math.sqrt(t * t + 1.0)
                sn = t * c
                for k in range(n):           # A <- A J (columns i, j)
                    aki, akj = a[k, i], a[k, j]
                    a[k, i] = c * aki - sn * akj
                    a[k, j] = sn * aki + c * akj
                for k in range(n):           # A <- J^T A (rows i, j)
                    aik, ajk = a[i, k], a[j, k]
                    a[i, k] = c * aik - sn * ajk
                    a[j, k] = sn * aik + c * ajk
                a[i, j] = 0.0
                a[j, i] = 0.0
    lo = a[0, 0]
    hi = a[0, 0]
    for i in range(1, n):
        lo = min(lo, a[i, i])
        hi = max(hi, a[i, i])
    return lo, hi


@_jit
def condition_number_kernel(G):
    """2-norm condition number sigma_max / sigma_min of G (6, n), from the eigenvalues of G G^T
    (as distribution.condition_numbers; inf when G G^T is singular)."""
    lo, hi = _sym_eig_extremes(_gram(G))
    if lo > 0.0:
        return math.sqrt(hi / lo)
    if lo != lo or hi != hi:
        return np.nan
    return np.inf


# ------------------------------------------------------------ distributions
@_jit
def wls_tau_kernel(G, F):
    """tau = G^T (G G^T)^-1 F' (Dou eq. 49, W = I)."""
    lam = _chol_solve(_cholesky(_gram(G)), F)
    tau = np.empty(7)
    for c in range(7):
        acc = 0.0
        for r in range(6):
            acc += G[r, c] * lam[r]
        tau[c] = acc
    return tau


@_jit
def non_redundant_tau_kernel(G, F):
    """Branch 6 removed: solve the 6 x 6 system in the columns (F_q1..F_q5, M_c); F_q6 = 0.

    Returns (tau (7,), condition number of the reduced G)."""
    Gr = np.empty((6, 6))
    for r in range(6):
        for c in range(_REDUNDANT):
            Gr[r, c] = G[r, c]
        Gr[r, _REDUNDANT] = G[r, _M_C]
    x = _lu_solve(Gr, F)
    tau = np.zeros(7)
    for c in range(_REDUNDANT):
        tau[c] = x[c]
    tau[_M_C] = x[_REDUNDANT]
    return tau, condition_number_kernel(Gr)


@_jit
def _null_vector(G, C):
    """Unit null vector of G (6, 7) from the projector I - G^T (G G^T)^-1 G, taking its
    column with the largest diagonal entry (as distribution.null_vector; C = chol(G G^T))."""
    P = np.empty((7, 7))
    col = np.empty(6)
    for j in range(7):
        for r in range(6):
            col[r] = G[r, j]
        x = _chol_solve(C, col)              # (G G^T)^-1 G e_j
        for i in range(7):
            acc = 0.0
            for r in range(6):
                acc += G[r, i] * x[r]
            P[i, j] = (1.0 if i == j else 0.0) - acc
    k = 0
    for j in range(1, 7):
        if P[j, j] > P[k, k]:
            k = j
    nrm = 0.0
    for i in range(7):
        nrm += P[i, k] * P[i, k]
    nrm = math.sqrt(nrm)
    n = np.empty(7)
    for i in range(7):
        n[i] = P[i, k] / nrm
    return n


@_jit
def minimax_parameter_kernel(a, b):
    """(t, f(t)): t minimising f(t) = max_i |a_i + t b_i| exactly (reference: distribution.minimax_parameter).

    The convex piecewise-linear minimum lies at a breakpoint; candidates in the reference's
    order (pair crossings a_i + t b_i = a_k + t b_k, then = -(a_k + t b_k), then zeros, then 0),
    the first best wins, non-finite candidates count as 0.
    """
    m = a.shape[0]
    npair = m * (m - 1) // 2
    cand = np.empty(2 * npair + m + 1)
    j = 0
    for i in range(m):
        for k in range(i + 1, m):
            cand[j] = (a[k] - a[i]) / (b[i] - b[k]) if b[i] != b[k] else np.nan
            cand[npair + j] = -(a[k] + a[i]) / (b[i] + b[k]) if b[i] != -b[k] else np.nan
            j += 1
    for i in range(m):
        cand[2 * npair + i] = -a[i] / b[i] if b[i] != 0.0 else np.nan
    cand[2 * npair + m] = 0.0
    best_t = 0.0
    best_f = np.inf
    for c in range(cand.shape[0]):
        t = cand[c]
        if not math.isfinite(t):
            t = 0.0
        f = 0.0
        for i in range(m):
            f = max(f, abs(a[i] + t * b[i]))
        if f < best_f:
            best_f = f
            best_t = t
    return best_t, best_f


@_jit
def minimax_tau_kernel(G, F, limits):
    """Exact minimax tau = tau_0 + t n (docs/design.md §5.4) with |F_qi| <= limits_i (inf: no limit).

    Returns (tau (7,), feasible, the smallest possible largest |F_qi| without limits). As the
    reference distribution.Minimax: t minimises the largest |F_qi| and is then clipped to the
    interval the limits allow (empty interval: feasible False).
    """
    C = _cholesky(_gram(G))
    lam = _chol_solve(C, F)
    tau0 = np.empty(7)
    for c in range(7):
        acc = 0.0
        for r in range(6):
            acc += G[r, c] * lam[r]
        tau0[c] = acc
    n = _null_vector(G, C)
    a = tau0[:6]
    b = n[:6]
    t, best_f = minimax_parameter_kernel(a, b)
    lo = -np.inf
    hi = np.inf
    feasible = True
    for i in range(6):
        if abs(b[i]) < 1e-12:
            if abs(a[i]) > limits[i]:
                feasible = False
            continue
        t1 = (-limits[i] - a[i]) / b[i]
        t2 = (limits[i] - a[i]) / b[i]
        lo = max(lo, min(t1, t2))
        hi = min(hi, max(t1, t2))
    if lo > hi:
        feasible = False
    t = min(max(t, lo), hi)
    tau = np.empty(7)
    for i in range(7):
        tau[i] = tau0[i] + t * n[i]
    return tau, feasible, best_f


__all__ = ["condition_number_kernel", "wls_tau_kernel", "non_redundant_tau_kernel", "minimax_parameter_kernel",
           "minimax_tau_kernel"]
