"""Compiled per-sub-step kernels of the plant (numba, no ROS, no Python objects).

These are the only implementation of the drive sub-step and of the coupled
drive/compliance/mechanism sub-step loop: :class:`~pusupu_plant_sim.drive.DriveBank`
and :class:`~pusupu_plant_sim.plant.Plant` both call them. Arrays are
modified in place. The equations are documented where they are set up:
``drive.py`` (drive loops, ZOH blocks) and ``mechanism.py`` (compliance,
frozen mechanism matrices, semi-implicit Euler).

Drive state layout per axis a: x[a, :] = (z_I, v, i, omega, theta).
"""

from __future__ import annotations

import numpy as np
from numba import njit

IX_W = 3
IX_TH = 4


@njit(cache=True)
def drive_substep(x, w, Ad, Bd, z_speed, cmd, load, speed_mode, kv, kv_int, inv_ke, i_max, w_max):
    """One ZOH sub-step of every drive with ``cmd`` and ``load`` held.

    Speed PI (speed-mode axes): T_ref = kv (clip(cmd) - omega) + z_speed,
    i_ref = clip(T_ref / K_e, +-i_max); torque mode: i_ref = clip(cmd / K_e).
    Conditional integration: the speed integral is frozen while i_ref is
    clamped and the error pushes further into the clamp. Then
    x <- Ad x + Bd (i_ref, T_load) per axis (block diagonal).
    """
    n = x.shape[0]
    for a in range(n):
        c = cmd[a]
        if speed_mode[a]:
            wc = min(max(c, -w_max[a]), w_max[a])
            err = wc - x[a, IX_W]
            i_unsat = (kv[a] * err + z_speed[a]) * inv_ke[a]
        else:
            err = 0.0
            i_unsat = c * inv_ke[a]
        i_ref = min(max(i_unsat, -i_max[a]), i_max[a])
        if speed_mode[a] and (i_ref == i_unsat or err * i_unsat <= 0.0):
            z_speed[a] += kv_int[a] * err
        w[a] = i_ref
        w[n + a] = load[a]
        x0 = x[a, 0]
        x1 = x[a, 1]
        x2 = x[a, 2]
        x3 = x[a, 3]
        x4 = x[a, 4]
        for r in range(5):
            x[a, r] = (Ad[a, r, 0] * x0 + Ad[a, r, 1] * x1 + Ad[a, r, 2] * x2 + Ad[a, r, 3] * x3
                       + Ad[a, r, 4] * x4 + Bd[a, r, 0] * i_ref + Bd[a, r, 1] * load[a])


@njit(cache=True)
def branch_forces(out, x, lead_over_2pi, stiffness, damping, J, s_k, q_k, q, qd):
    """F_i = k (p_i - s_i) + c (p_i' - s_i'), s = s_k + J (q - q_k), s' = J q' [N]."""
    n = out.shape[0]
    for i in range(n):
        s = s_k[i]
        sd = 0.0
        for j in range(6):
            s += J[i, j] * (q[j] - q_k[j])
            sd += J[i, j] * qd[j]
        nut = lead_over_2pi[i] * x[i, IX_TH]
        nut_v = lead_over_2pi[i] * x[i, IX_W]
        out[i] = stiffness[i] * (nut - s) + damping[i] * (nut_v - sd)


@njit(cache=True)
def plant_period(n_sub, dt_sub, x, w, Ad, Bd, z_speed, cmd, disturbance, speed_mode, kv, kv_int, inv_ke,
                 i_max, w_max, lead_over_2pi, stiffness, damping, A_f, b_f, J, s_k, q_k, q, qd, forces):
    """``n_sub`` coupled sub-steps: forces, drives (ZOH), mechanism (semi-implicit Euler).

    The free coordinates are q[0:5] (x, y, z, alpha, beta); gamma (q[5]) is
    held by the UPU. q_f'' = A_f F - b_f with the matrices frozen for the period.
    ``forces`` holds the branch forces used in the last sub-step on return.
    """
    n = x.shape[0]
    load = np.empty(n)
    for _ in range(n_sub):
        branch_forces(forces, x, lead_over_2pi, stiffness, damping, J, s_k, q_k, q, qd)
        for a in range(n):
            load[a] = forces[a] * lead_over_2pi[a] + disturbance[a]
        drive_substep(x, w, Ad, Bd, z_speed, cmd, load, speed_mode, kv, kv_int, inv_ke, i_max, w_max)
        for r in range(5):
            acc = -b_f[r]
            for i in range(n):
                acc += A_f[r, i] * forces[i]
            qd[r] += dt_sub * acc
            q[r] += dt_sub * qd[r]


@njit(cache=True)
def free_dynamics(M, h, G):
    """A_f = M_ff^-1 G_f(:, :6) and b_f = M_ff^-1 h_f over the free coordinates
    x, y, z, alpha, beta (the first five): one LU solve for both."""
    rhs = np.empty((5, 7))
    for r in range(5):
        for c in range(6):
            rhs[r, c] = G[r, c]
        rhs[r, 6] = h[r]
    sol = np.linalg.solve(np.ascontiguousarray(M[:5, :5]), rhs)
    return np.ascontiguousarray(sol[:, :6]), np.ascontiguousarray(sol[:, 6])
