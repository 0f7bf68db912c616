"""The production mechanism model: inverse kinematics, J_A, M, h, F', G and the force
distributions, compiled with numba, for the planner and the plant alike.

Each quantity is computed once, for one sample at a time with scalar loops (no
numpy per-call overhead), and called by:

* the plant every control period: :func:`plant_terms` (s, J_A, M, h, G at (q, q'));
  ``pusupu_plant_sim.kernels.freeze`` calls the same :func:`pose_mass_force` and
  :func:`force_matrix_of_jacobian` in place;
* the planner, ``pusupu dou``, the calibration and the trajectory and geometry checks,
  through :func:`solve` (a checked batch: F', G and the requested distributions).

The kernels live by what they compute: ``mechanism_kernels`` (one pose: inverse
kinematics, J_A, partial velocities, M, F', G, the plant's terms) and
``distribution_kernels`` (one sample's distributions and the dense algebra under them);
this module holds the checked batch :func:`solve` over both and names their public
kernels again, so ``fast.<kernel>`` keeps working.

The vectorised numpy modules ``kinematics``, ``kane`` and ``distribution`` are the
labelled *reference*: the same equations (Dou et al. 2014; symbols and equation numbers
as there), written with whole-array operations, which the tests compare these kernels
against and which production code does not call.

The geometry reaches the kernels as a named record (``Geometry.record``, a one-element
structured array; fields named as the Geometry's attributes); inside, the pose terms and
the partial velocities travel as named tuples (``Pose``, ``Partials``). The kernels do
no checks (a link that cannot reach its rail gives inf/NaN rows); :func:`solve` refuses
bad input with the messages of ``checks`` (the same as the reference's). The compiled
code is cached next to each source file (numba ``cache=True``): the first call in a fresh
checkout compiles (seconds), later processes load the cache. Numba does not see a change
in a kernel of another file, so ``tools/warm_kernels.py`` clears the cache of every kernel
source before it compiles them again.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from numba import njit

from pusupu_common.validation import one_of

from . import checks
from .distribution_kernels import (condition_number_kernel, minimax_parameter_kernel, minimax_tau_kernel,
                                   non_redundant_tau_kernel, wls_tau_kernel)
from .mechanism_kernels import (Partials, PlantTerms, Pose, force_matrix_of_jacobian, generalized_force,
                                partial_velocities, plant_terms, plant_terms_kernel, pose_mass_force, pose_terms)

# the settings of mechanism_kernels: a division by zero gives inf/NaN, no Python-style checks
_jit = njit(cache=True, error_model="numpy")


# ---------------------------------------------------------- the batch solve
METHOD_NON_REDUNDANT = 0
METHOD_WLS = 1
METHOD_MINIMAX = 2
METHOD_CODES = {"non_redundant": METHOD_NON_REDUNDANT, "wls": METHOD_WLS, "minimax": METHOD_MINIMAX}


class RawSolution(NamedTuple):
    """solve_kernel's result for n samples and m methods (NaN where a sample is refused)."""

    slider_m: np.ndarray             # (n, 6)
    reach_m2: np.ndarray             # (n, 6) L^2 - h_i^2
    slider_velocity_m_s: np.ndarray  # (n, 6) J_A q_dot
    F_prime: np.ndarray              # (n, 6)
    G: np.ndarray                    # (n, 6, 7)
    tau: np.ndarray                  # (m, n, 7)
    condition_number: np.ndarray     # (m, n) of the G each method uses
    residual: np.ndarray             # (m, n) max |G tau - F'|
    feasible: np.ndarray             # (m, n) minimax limits admit a distribution
    best_N: np.ndarray               # (m, n) minimax: the smallest possible largest |F_qi| without limits


@_jit
def solve_kernel(geo, q, qd, qdd, wrench, methods, limits):
    """F', G and the distributions ``methods`` (METHOD_* codes) for n samples (n, 6);
    ``wrench`` (n, 6), ``limits`` (6,) minimax branch force limits (inf: none). A sample
    whose link cannot reach its rail or whose slider leaves the stroke is left NaN."""
    g = geo[0]
    n = q.shape[0]
    m = methods.shape[0]
    slider = np.empty((n, 6))
    reach = np.empty((n, 6))
    ld = np.full((n, 6), np.nan)
    F = np.full((n, 6), np.nan)
    G = np.full((n, 6, 7), np.nan)
    tau = np.full((m, n, 7), np.nan)
    cond = np.full((m, n), np.nan)
    resid = np.full((m, n), np.nan)
    feasible = np.ones((m, n), dtype=np.bool_)
    best = np.full((m, n), np.nan)
    for k in range(n):
        t = pose_terms(g, q[k])
        slider[k] = t.slider_m
        reach[k] = t.reach_m2
        ok = True
        for i in range(6):
            ok = ok and t.reach_m2[i] > 0.0 and g.slider_min_m <= t.slider_m[i] <= g.slider_max_m
        if not ok:
            continue
        pv = partial_velocities(g, t)
        Fk = generalized_force(g, t, pv, q[k], qd[k], qdd[k], wrench[k])
        Gk = force_matrix_of_jacobian(pv.J_A)
        F[k] = Fk
        G[k] = Gk
        for i in range(6):
            acc = 0.0
            for c in range(6):
                acc += pv.J_A[i, c] * qd[k, c]
            ld[k, i] = acc
        cond_full = -1.0
        for j in range(m):
            if methods[j] == METHOD_NON_REDUNDANT:
                tj, cj = non_redundant_tau_kernel(Gk, Fk)
            else:
                if cond_full < 0.0:
                    cond_full = condition_number_kernel(Gk)
                cj = cond_full
                if methods[j] == METHOD_WLS:
                    tj = wls_tau_kernel(Gk, Fk)
                else:
                    tj, feas, bj = minimax_tau_kernel(Gk, Fk, limits)
                    feasible[j, k] = feas
                    best[j, k] = bj
            tau[j, k] = tj
            cond[j, k] = cj
            r = 0.0
            for a in range(6):
                acc = -Fk[a]
                for c in range(7):
                    acc += Gk[a, c] * tj[c]
                r = max(r, abs(acc))
            resid[j, k] = r
    return RawSolution(slider, reach, ld, F, G, tau, cond, resid, feasible, best)


class Solution(NamedTuple):
    """:func:`solve`'s result; sample dimensions ``...`` as q's.

    slider_m, slider_velocity_m_s, F_prime (..., 6); G (..., 6, 7); tau, condition_number,
    residual: method name -> (..., 7), (...), (...).
    """

    slider_m: np.ndarray
    slider_velocity_m_s: np.ndarray
    F_prime: np.ndarray
    G: np.ndarray
    tau: dict
    condition_number: dict
    residual: dict


def solve(geometry, q, qd, qdd, methods=("non_redundant", "wls", "minimax"), external_wrench=None,
          force_limits_N=None, condition_number_max: float | None = None,
          check_conditioning: bool = True) -> Solution:
    """Checked batch inverse dynamics: inverse kinematics, J_A q_dot, F', G and the
    distributions ``methods`` ("non_redundant", "wls" with W = I, "minimax" with optional
    ``force_limits_N``) for samples (..., 6).

    Refused with the reference's InputError: non-finite or mis-shaped input, a link that
    cannot reach its rail, a slider outside the stroke, a G above condition_number_max
    (default from distribution_default.yaml; skipped with ``check_conditioning=False``),
    minimax limits that admit no distribution.
    """
    q, qd, qdd = checks.check_state(q, qd, qdd)
    codes = []
    for name in methods:
        if name not in METHOD_CODES:
            one_of("distribution method", name, tuple(METHOD_CODES))
        codes.append(METHOD_CODES[name])
    shape = q.shape[:-1]
    flat = [np.ascontiguousarray(x.reshape(-1, 6)) for x in (q, qd, qdd)]
    if external_wrench is None:
        wrench = np.zeros_like(flat[0])
    else:
        wrench = np.ascontiguousarray(np.broadcast_to(checks.check_wrench(external_wrench), q.shape).reshape(-1, 6))
    lim = checks.check_force_limits(force_limits_N)
    raw = solve_kernel(geometry.record, *flat, wrench, np.array(codes, dtype=np.int64),
                       np.full(6, np.inf) if lim is None else lim)
    checks.refuse_pose(geometry, q, raw.slider_m.reshape(q.shape), raw.reach_m2.reshape(q.shape))
    limit = checks.defaults()["condition_number_max"] if condition_number_max is None else condition_number_max
    for j, name in enumerate(methods):
        if check_conditioning:
            checks.refuse_near_singular(raw.condition_number[j].reshape(shape), limit,
                                        checks.G_WHAT[name != "non_redundant"])
        if lim is not None and codes[j] == METHOD_MINIMAX:
            checks.refuse_infeasible_limits(lim, ~raw.feasible[j].reshape(shape), raw.best_N[j].reshape(shape))
    return Solution(slider_m=raw.slider_m.reshape(q.shape), slider_velocity_m_s=raw.slider_velocity_m_s.reshape(q.shape),
                    F_prime=raw.F_prime.reshape(q.shape), G=raw.G.reshape(shape + (6, 7)),
                    tau={name: raw.tau[j].reshape(shape + (7,)) for j, name in enumerate(methods)},
                    condition_number={name: raw.condition_number[j].reshape(shape) for j, name in enumerate(methods)},
                    residual={name: raw.residual[j].reshape(shape) for j, name in enumerate(methods)})


def warm(geometry, q) -> None:
    """Call every kernel once at the pose q (6,): compiles it, or loads it from numba's cache."""
    z = np.zeros(6)
    plant_terms(geometry, q, z)
    solve(geometry, q, z, z)
    solve(geometry, q, z, z, methods=("minimax",), force_limits_N=np.full(6, 1e4))


__all__ = ["Pose", "Partials", "PlantTerms", "plant_terms", "plant_terms_kernel", "pose_mass_force",
           "force_matrix_of_jacobian", "solve", "solve_kernel",
           "Solution", "RawSolution", "METHOD_CODES", "wls_tau_kernel", "non_redundant_tau_kernel",
           "minimax_tau_kernel", "minimax_parameter_kernel", "condition_number_kernel", "warm"]
