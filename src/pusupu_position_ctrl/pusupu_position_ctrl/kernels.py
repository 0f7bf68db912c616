"""Compiled per-tick updates of the position loop (numba, no ROS, no Python objects).

These are the only implementation of the discrete filters' step (``base.DiscreteFilter``,
``base.FilteredPid``), of the 2-DOF IMC's tick (``imc.Imc2Dof``) and of the following-error
peak (``following_error.FollowingErrorMonitor``); the classes keep the state arrays and
call these in place, once per tick, so the pmac node and the in-process engine run the
same code. The numpy forms they replaced are the reference in the tests.

The matrix products are the BLAS products numpy's ``@`` calls (:func:`matrix_vector`:
a vector dot for one axis, a matrix-vector product for more; ``np.dot`` of two matrices):
the results are those of the numpy form bit for bit, not only to rounding. The element-wise parts
are written out in the numpy form's order of operations (no fast-math, so no fused
multiply-adds): exact as well.
"""

from __future__ import annotations

import numpy as np
from numba import njit

_jit = njit(cache=True)


@_jit
def matrix_vector(x, c):
    """``x @ c`` for x (n, m), c (m,) with numpy's choice of BLAS routine (a dot for n = 1,
    a matrix-vector product otherwise), so the sums are rounded as numpy rounds them."""
    if x.shape[0] == 1:
        out = np.empty(1)
        out[0] = np.dot(x[0], c)
        return out
    return np.dot(x, c)


@_jit
def discrete_filter_step(x, AdT, Cd, Dd, Bd, r, y):
    """One ZOH step of a SISO state space per axis: ``y = x Cd + Dd r`` into ``y``, then
    ``x <- x Ad^T + r Bd`` in place (x (n_axes, n_states), one row per axis)."""
    xc = matrix_vector(x, Cd)
    xa = np.dot(x, AdT)
    for a in range(x.shape[0]):
        y[a] = xc[a] + Dd * r[a]
        for j in range(x.shape[1]):
            x[a, j] = xa[a, j] + r[a] * Bd[j]


@_jit
def filtered_pid_step(x, Cd, Dd, ad, Bd, u_max, e, u):
    """One step of D + r0/s + r1/(s + p) in its diagonal discrete form per axis
    (``base.FilteredPid``): ``u = clip(x Cd + Dd e, +-u_max)`` into ``u``; the states
    advance ``x <- x ad + e Bd`` in place, the integral (column 0) frozen on an axis whose
    output is clamped while the error pushes further into the clamp."""
    xc = matrix_vector(x, Cd)
    for a in range(x.shape[0]):
        ea = e[a]
        u_unsat = xc[a] + Dd * ea
        ua = np.minimum(np.maximum(u_unsat, -u_max), u_max)
        u[a] = ua
        if not (ua != u_unsat and ea * u_unsat > 0.0):
            x[a, 0] = x[a, 0] * ad[0] + ea * Bd[0]
        x[a, 1] = x[a, 1] * ad[1] + ea * Bd[1]


@_jit
def imc2dof_step(q1_x, q1_AdT, q1_Cd, q1_Dd, q1_Bd, c_x, c_Cd, c_Dd, c_ad, c_Bd, u_max, ref, meas, u):
    """The 2-DOF IMC's tick (``imc.Imc2Dof``): the prefilter Q1 on the reference, then the
    feedback PID on ``Q1 r - y``; speed commands into ``u`` [rad/s]."""
    r_f = np.empty(ref.shape[0])
    discrete_filter_step(q1_x, q1_AdT, q1_Cd, q1_Dd, q1_Bd, ref, r_f)
    for a in range(ref.shape[0]):
        r_f[a] -= meas[a]
    filtered_pid_step(c_x, c_Cd, c_Dd, c_ad, c_Bd, u_max, r_f, u)


@_jit
def largest_abs_difference(ref, meas):
    """``(k, ref[k] - meas[k])`` with k the first index of the largest |ref - meas|;
    k = -1 when a difference is not finite (the caller then checks its inputs)."""
    k = 0
    e = ref[0] - meas[0]
    if not np.isfinite(e):
        return -1, e
    for a in range(1, ref.shape[0]):
        d = ref[a] - meas[a]
        if not np.isfinite(d):
            return -1, d
        if abs(d) > abs(e):
            k = a
            e = d
    return k, e


@_jit
def any_at_limit(v, limit):
    """True when some |v| >= ``limit`` (a command at its clamp)."""
    for a in range(v.shape[0]):
        if abs(v[a]) >= limit:
            return True
    return False


@_jit
def all_finite(a, b):
    """True when every element of the 1-D arrays ``a`` and ``b`` is finite."""
    for i in range(a.shape[0]):
        if not np.isfinite(a[i]):
            return False
    for i in range(b.shape[0]):
        if not np.isfinite(b[i]):
            return False
    return True
