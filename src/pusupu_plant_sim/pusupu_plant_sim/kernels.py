"""Compiled per-sub-step kernels of the plant (numba, no ROS, no Python objects).

These are the only implementation of the drive sub-step and of the coupled
drive/compliance/mechanism sub-step loop: :class:`~pusupu_plant_sim.drive.DriveBank`
and :class:`~pusupu_plant_sim.plant.Plant` both call them. Arrays are
modified in place. The equations are documented where they are set up:
``drive.py`` (drive loops, ZOH blocks) and ``mechanism.py`` (compliance,
frozen mechanism matrices, semi-implicit Euler).

Drive state layout per axis a: x[a, :] = (z_I, v, i, omega, theta).

The mechanism side travels as one named record (``MECH_DTYPE``, a one-element
structured array that :class:`~pusupu_plant_sim.mechanism.MechanismSim` owns and
exposes as views): its state, the matrices frozen for the period and the branch
constants, so the compiled calls take one argument for all of them.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from pusupu_common.contract import REDUNDANT_BRANCH
from pusupu_dynamics.mechanism_kernels import force_matrix_of_jacobian, pose_mass_force

IX_I = 2
IX_W = 3
IX_TH = 4
N_FREE = 5   # free coordinates x, y, z, alpha, beta (q[0:5]); gamma (q[5]) is held by the UPU
GAMMA = 5    # the twist's coordinate, and the row of Dou eq. 43 that gives M_c

_F8 = np.float64
MECH_DTYPE = np.dtype([
    ("q", _F8, (6,)), ("qd", _F8, (6,)),               # state (x, y, z [m], alpha, beta, gamma [rad])
    ("q_k", _F8, (6,)), ("s_k", _F8, (6,)),             # period start: pose, exact slider heights [m]
    ("J", _F8, (6, 6)), ("M", _F8, (6, 6)), ("h", _F8, (6,)), ("G", _F8, (6, 7)),   # frozen at q_k
    ("A_f", _F8, (N_FREE, 6)), ("b_f", _F8, (N_FREE,)),  # q_f'' = A_f F - b_f
    ("lead_over_2pi", _F8, (6,)), ("stiffness", _F8, (6,)), ("damping", _F8, (6,)),  # per branch
    ("forces", _F8, (6,)),                              # branch forces of the last sub-step [N]
    # branch-6 load cell's low-pass (sensors.py): state (y, y') [N, N/s], its exact ZOH over
    # one sub-step, the force held over the sub-step as input
    ("cell", _F8, (2,)), ("cell_Ad", _F8, (2, 2)), ("cell_Bd", _F8, (2,)),
])
CELL_BRANCH = REDUNDANT_BRANCH   # the load cell is in branch 6 (a constant to numba)


FR_C, FR_S, FR_V, FR_W = 0, 1, 2, 3   # friction row: Coulomb, breakaway [N m], viscous [N m s/rad], Stribeck [rad/s]


@njit(cache=True)
def friction_torque_Nm(fric, a, speed_rad_s):
    """Sliding friction magnitude at ``speed_rad_s`` (Stribeck curve, >= 0):
    T_C + (T_S - T_C) exp(-(omega / omega_S)^2) + b |omega|."""
    w = abs(speed_rad_s)
    t = fric[a, FR_C] + fric[a, FR_V] * w
    if fric[a, FR_W] > 0.0:
        r = w / fric[a, FR_W]
        t += (fric[a, FR_S] - fric[a, FR_C]) * np.exp(-r * r)
    return t


@njit(cache=True)
def drive_substep(x, w, Ad, Bd, z_speed, cmd, load, speed_mode, kv, kv_int, inv_ke, i_max, w_max, fric):
    """One ZOH sub-step of every drive with ``cmd`` and ``load`` held.

    Speed PI (speed-mode axes): T_ref = kv (clip(cmd) - omega) + z_speed,
    i_ref = clip(T_ref / K_e, +-i_max); torque mode: i_ref = clip(cmd / K_e).
    Conditional integration: the speed integral is frozen while i_ref is
    clamped and the error pushes further into the clamp. Then
    x <- Ad x + Bd (i_ref, T_load + T_f) per axis (block diagonal).

    Friction T_f (rails + screw, on the motor shaft; ``fric`` row per axis, all zero:
    none) is stick-slip safe because the end-of-step speed is linear in the held load
    torque, omega+ = omega_free + Bd[3, 1] T: T_stop = -omega_free / Bd[3, 1] is the
    torque that ends the sub-step at rest. |T_stop| <= T_S: the shaft sticks (omega+ = 0,
    and a shaft that was at rest keeps its angle, so a push below breakaway never
    creeps); otherwise it slips with the Stribeck torque at the step's start speed,
    never more than |T_stop|, so friction never reverses the motion: it only dissipates.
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
        x0 = x[a, 0]
        x1 = x[a, 1]
        x2 = x[a, 2]
        x3 = x[a, 3]
        x4 = x[a, 4]
        t_load = load[a]
        stuck = False
        if fric[a, FR_S] > 0.0 or fric[a, FR_C] > 0.0 or fric[a, FR_V] > 0.0:
            w_free = (Ad[a, IX_W, 0] * x0 + Ad[a, IX_W, 1] * x1 + Ad[a, IX_W, 2] * x2 + Ad[a, IX_W, 3] * x3
                      + Ad[a, IX_W, 4] * x4 + Bd[a, IX_W, 0] * i_ref + Bd[a, IX_W, 1] * t_load)
            t_stop = -w_free / Bd[a, IX_W, 1]
            if abs(t_stop) <= fric[a, FR_S]:
                t_f = t_stop
                stuck = True
            else:
                t_f = min(friction_torque_Nm(fric, a, x3), abs(t_stop))
                if t_stop < 0.0:
                    t_f = -t_f
            t_load += t_f
        w[a] = i_ref
        w[n + a] = t_load
        for r in range(5):
            x[a, r] = (Ad[a, r, 0] * x0 + Ad[a, r, 1] * x1 + Ad[a, r, 2] * x2 + Ad[a, r, 3] * x3
                       + Ad[a, r, 4] * x4 + Bd[a, r, 0] * i_ref + Bd[a, r, 1] * t_load)
        if stuck:
            x[a, IX_W] = 0.0
            if x3 == 0.0:
                x[a, IX_TH] = x4


@njit(cache=True)
def _slider(m, i):
    """s_i = s_k,i + J_i (q - q_k) [m] (the period's linearised slider height, mechanism.py)."""
    s = m.s_k[i]
    for j in range(6):
        s += m.J[i, j] * (m.q[j] - m.q_k[j])
    return s


@njit(cache=True)
def branch_forces(out, x, m):
    """F_i = k (p_i - s_i) + c (p_i' - s_i'), s' = J q' [N], into ``out``."""
    for i in range(out.shape[0]):
        sd = 0.0
        for j in range(6):
            sd += m.J[i, j] * m.qd[j]
        nut = m.lead_over_2pi[i] * x[i, IX_TH]
        nut_v = m.lead_over_2pi[i] * x[i, IX_W]
        out[i] = m.stiffness[i] * (nut - _slider(m, i)) + m.damping[i] * (nut_v - sd)


@njit(cache=True)
def encoder_reading(nut_m, resolution_m):
    """The nut position [m] quantised to whole encoder counts of ``resolution_m`` [m]
    (np.round: half to even)."""
    return np.round(nut_m / resolution_m) * resolution_m


@njit(cache=True)
def encoder_readings(nut_m, resolution_m, out):
    """:func:`encoder_reading` element by element into ``out`` (arrays of one shape)."""
    for i in range(nut_m.shape[0]):
        out[i] = encoder_reading(nut_m[i], resolution_m[i])


# rows of the block :func:`measurement` fills (one row per quantity, one column per axis)
(ROW_ENCODER, ROW_ENCODER_VELOCITY, ROW_BRANCH_FORCE, ROW_SLIDER, ROW_POSE,
 ROW_MOTOR_TORQUE) = range(6)
MEASUREMENT_ROWS = 6


@njit(cache=True)
def measurement(x, screw_m_per_rad, torque_constant_Nm_A, encoder_resolution_m, cell_filtered, mech, out):
    """Every sensor quantity of the current state into ``out`` (MEASUREMENT_ROWS, 6), rows
    ROW_*: encoder readings [m], nut velocity [m/s] (``DriveBank.nut_position_m`` and
    ``nut_velocity_m_s``: the screw's lead / (2 pi) times the motor angle and speed),
    branch forces [N], slider heights [m], the pose q, the motor torques K_e i [N m].
    Returns (M_c [N m], from the gamma row of Dou eq. 43 at the current acceleration
    q_f'' = A_f F - b_f; the force the load cell's amplifier passes on [N]: its low-pass
    state if ``cell_filtered``, else F_6)."""
    m = mech[0]
    forces = out[ROW_BRANCH_FORCE]
    branch_forces(forces, x, m)
    for i in range(6):
        out[ROW_ENCODER, i] = encoder_reading(screw_m_per_rad[i] * x[i, IX_TH], encoder_resolution_m[i])
        out[ROW_ENCODER_VELOCITY, i] = screw_m_per_rad[i] * x[i, IX_W]
        out[ROW_SLIDER, i] = _slider(m, i)
        out[ROW_POSE, i] = m.q[i]
        out[ROW_MOTOR_TORQUE, i] = torque_constant_Nm_A[i] * x[i, IX_I]
    row = m.h[GAMMA]
    for r in range(N_FREE):
        qdd = -m.b_f[r]
        for i in range(6):
            qdd += m.A_f[r, i] * forces[i]
        row += m.M[GAMMA, r] * qdd
    for i in range(6):
        row -= m.G[GAMMA, i] * forces[i]
    return row / m.G[GAMMA, 6], m.cell[0] if cell_filtered else forces[CELL_BRANCH]


@njit(cache=True)
def freeze(geo, mech):
    """Start a period at the current state: q_k = q, the exact slider heights s_k and
    J_A, M, h(q, q'), G there (``pusupu_dynamics.mechanism_kernels``, the planner's kernels), and
    A_f = M_ff^-1 G_f(:, :6), b_f = M_ff^-1 h_f over the free coordinates (one LU solve).
    Returns min_i (L^2 - h_i^2): not > 0 when a link cannot reach its rail."""
    m = mech[0]
    t, pv, M, h = pose_mass_force(geo[0], m.q, m.qd)
    G = force_matrix_of_jacobian(pv.J_A)
    m.q_k[:] = m.q
    m.s_k[:] = t.slider_m
    m.J[:] = pv.J_A
    m.M[:] = M
    m.h[:] = h
    m.G[:] = G
    reach = t.reach_m2.min()
    if not reach > 0.0:
        return reach   # out of reach: J_A has inf rows, and the LU solve would refuse them
    rhs = np.empty((N_FREE, 7))
    for r in range(N_FREE):
        for c in range(6):
            rhs[r, c] = G[r, c]
        rhs[r, 6] = h[r]
    sol = np.linalg.solve(np.ascontiguousarray(M[:N_FREE, :N_FREE]), rhs)
    m.A_f[:] = sol[:, :6]
    m.b_f[:] = sol[:, 6]
    return reach


@njit(cache=True)
def plant_period(n_sub, dt_sub, speed, torque, speed_range, torque_range, disturbance, x, w, Ad, Bd, z_speed,
                 speed_mode, kv, kv_int, inv_ke, i_max, w_max, fric, mech, geo):
    """One control period with the commands held: ``speed`` [rad/s] on the drives before the
    last, ``torque`` [N m] on the last. Commands beyond their range (|speed| <= speed_range
    per axis, |torque| <= torque_range; NaN is beyond) are refused before anything moves:
    returns (False, NaN). Otherwise ``n_sub`` coupled sub-steps (forces, drives (ZOH),
    mechanism (semi-implicit Euler), the load cell's filter on branch 6's force), then
    :func:`freeze` at the new state for the next period. ``fric``: see :func:`drive_substep`.

    The free coordinates are q[0:5]; gamma (q[5]) is held by the UPU. q_f'' = A_f F - b_f
    with the matrices frozen for the period. ``mech.forces`` holds the branch forces used
    in the last sub-step on return. Returns (True, freeze's reach margin), or (True, NaN)
    (nothing frozen) when the state is no longer finite (the simulation diverged).
    """
    m = mech[0]
    n = x.shape[0]
    cmd = np.empty(n)
    for a in range(n - 1):
        if not abs(speed[a]) <= speed_range[a]:
            return False, np.nan
        cmd[a] = speed[a]
    if not abs(torque) <= torque_range:
        return False, np.nan
    cmd[n - 1] = torque
    load = np.empty(n)
    forces = m.forces
    q, qd = m.q, m.qd
    for _ in range(n_sub):
        branch_forces(forces, x, m)
        for a in range(n):
            load[a] = forces[a] * m.lead_over_2pi[a] + disturbance[a]
        drive_substep(x, w, Ad, Bd, z_speed, cmd, load, speed_mode, kv, kv_int, inv_ke, i_max, w_max, fric)
        c0 = m.cell[0]
        c1 = m.cell[1]
        u = forces[CELL_BRANCH]
        m.cell[0] = m.cell_Ad[0, 0] * c0 + m.cell_Ad[0, 1] * c1 + m.cell_Bd[0] * u
        m.cell[1] = m.cell_Ad[1, 0] * c0 + m.cell_Ad[1, 1] * c1 + m.cell_Bd[1] * u
        for r in range(N_FREE):
            acc = -m.b_f[r]
            for i in range(n):
                acc += m.A_f[r, i] * forces[i]
            qd[r] += dt_sub * acc
            q[r] += dt_sub * qd[r]
    if not (np.all(np.isfinite(q)) and np.all(np.isfinite(qd)) and np.all(np.isfinite(x))):
        return True, np.nan
    return True, freeze(geo, mech)
