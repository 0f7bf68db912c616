"""The production mechanism model: inverse kinematics, J_A, M, h, F', G and the force
distributions, compiled with numba, for the planner and the plant alike.

Each quantity is computed here once, for one sample at a time with scalar loops (no
numpy per-call overhead), and called by:

* the plant every control period: :func:`plant_terms` (s, J_A, M, h, G at (q, q'));
  ``pusupu_plant_sim.kernels.freeze`` calls the same :func:`pose_mass_force` and
  :func:`force_matrix_of_jacobian` in place;
* the planner, ``pusupu dou``, the calibration and the trajectory and geometry checks,
  through :func:`solve` (a checked batch: F', G and the requested distributions).

The vectorised numpy modules ``kinematics``, ``kane`` and ``distribution`` are the
labelled *reference*: the same equations (Dou et al. 2014; symbols and equation numbers
as there), written with whole-array operations, which the tests compare these kernels
against and which production code does not call.

The geometry reaches the kernels as a named record (``Geometry.record``, a one-element
structured array; fields named as the Geometry's attributes); inside, the pose terms and
the partial velocities travel as named tuples (``Pose``, ``Partials``). The kernels do
no checks (a link that cannot reach its rail gives inf/NaN rows); :func:`solve` refuses
bad input with the messages of ``checks`` (the same as the reference's). The compiled
code is cached next to this file (numba ``cache=True``): the first call in a fresh
checkout compiles (seconds), later processes load the cache.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
from numba import njit

from pusupu_common.validation import one_of

from . import checks

# the branch numbering as numba constants (the contract's, through checks): branch 6 and M_c
_REDUNDANT = checks.REDUNDANT_BRANCH
_M_C = checks.CONSTRAINT_TORQUE

# error_model="numpy": a float division by zero gives inf/NaN (as in the numpy reference)
# instead of raising, and the compiled loops carry no Python-style checks.
_jit = njit(cache=True, error_model="numpy")


class Pose(NamedTuple):
    """Position-level terms of one pose (reference: kinematics.PoseTerms, Dou eqs. 3-5).

    R, J_d (3, 3); r_b (6, 3) platform joints relative to P, world frame; d = B - A (6, 3);
    slider_m (6,); r_pu (3,) UPU platform joint relative to P; s (3,) UPU axis and l_mid
    its length [m]; reach_m2 (6,) = L^2 - h_i^2 (> 0: link i reaches its rail).
    """

    R: np.ndarray
    Jd: np.ndarray
    r_b: np.ndarray
    d: np.ndarray
    slider_m: np.ndarray
    r_pu: np.ndarray
    s: np.ndarray
    l_mid: float
    reach_m2: np.ndarray


class Partials(NamedTuple):
    """Partial velocities (reference: kane.PartialVelocities, Dou eqs. 28-36).

    J_A (6, 6); V_l, W_l (6, 3, 6) of the PUS links; V_mu, V_md, W_mid (3, 6) of the UPU links.
    """

    J_A: np.ndarray
    V_l: np.ndarray
    W_l: np.ndarray
    V_mu: np.ndarray
    V_md: np.ndarray
    W_mid: np.ndarray


class PlantTerms(NamedTuple):
    """What the plant needs per period: slider_m (6,), J_A (6, 6), M (6, 6), h (6,), G (6, 7)."""

    slider_m: np.ndarray
    J_A: np.ndarray
    M: np.ndarray
    h: np.ndarray
    G: np.ndarray


# ------------------------------------------------------------ pose terms
@_jit
def _pose(g, q):
    """Pose terms of q (Dou eqs. 3-5) and the UPU axis (the UPU part of eqs. 13-15)."""
    sa, ca = math.sin(q[3]), math.cos(q[3])
    sb, cb = math.sin(q[4]), math.cos(q[4])
    sg, cg = math.sin(q[5]), math.cos(q[5])
    R = np.empty((3, 3))                    # R = Rx(alpha) Ry(beta) Rz(gamma)
    R[0, 0] = cb * cg
    R[0, 1] = -cb * sg
    R[0, 2] = sb
    R[1, 0] = ca * sg + sa * sb * cg
    R[1, 1] = ca * cg - sa * sb * sg
    R[1, 2] = -sa * cb
    R[2, 0] = sa * sg - ca * sb * cg
    R[2, 1] = sa * cg + ca * sb * sg
    R[2, 2] = ca * cb
    Jd = np.zeros((3, 3))                   # omega_d = J_d (alpha_dot, beta_dot, gamma_dot), eq. 3
    Jd[0, 0] = 1.0
    Jd[0, 2] = sb
    Jd[1, 1] = ca
    Jd[1, 2] = -sa * cb
    Jd[2, 1] = sa
    Jd[2, 2] = ca * cb
    L = g.link_length_m
    joint = g.joint_local_m
    rail = g.rail_xy_m
    rb = np.empty((6, 3))
    d = np.empty((6, 3))
    sl = np.empty(6)
    reach = np.empty(6)
    for i in range(6):
        bx, by, bz = joint[i, 0], joint[i, 1], joint[i, 2]
        for r in range(3):
            rb[i, r] = R[r, 0] * bx + R[r, 1] * by + R[r, 2] * bz
        hx = q[0] + rb[i, 0] - rail[i, 0]
        hy = q[1] + rb[i, 1] - rail[i, 1]
        rad = L * L - hx * hx - hy * hy
        reach[i] = rad
        dz = math.sqrt(max(rad, 0.0))
        sl[i] = q[2] + rb[i, 2] - dz         # eq. 5, slider below its platform joint
        d[i, 0] = hx
        d[i, 1] = hy
        d[i, 2] = dz
    rp = np.empty(3)
    u = g.upu_local_m
    for r in range(3):
        rp[r] = R[r, 0] * u[0] + R[r, 1] * u[1] + R[r, 2] * u[2]
    s = np.empty(3)
    s[0] = q[0] + rp[0]
    s[1] = q[1] + rp[1]
    s[2] = q[2] + rp[2] - g.upu_base_joint_z_m
    lmid = math.sqrt(s[0] * s[0] + s[1] * s[1] + s[2] * s[2])
    s /= lmid
    return Pose(R, Jd, rb, d, sl, rp, s, lmid, reach)


@_jit
def _jacobian(t):
    """Rows J_Ai (Dou eq. 6): l_dot_i = (d_i / d_iz)^T [I, -[r_b]x J_d] q_dot."""
    JA = np.empty((6, 6))
    Jd, rb, d = t.Jd, t.r_b, t.d
    for i in range(6):
        dz = d[i, 2]
        lx, ly, lz = d[i, 0] / dz, d[i, 1] / dz, d[i, 2] / dz
        rx, ry, rz = rb[i, 0], rb[i, 1], rb[i, 2]
        cx = ry * lz - rz * ly               # r_b x lin
        cy = rz * lx - rx * lz
        cz = rx * ly - ry * lx
        JA[i, 0] = lx
        JA[i, 1] = ly
        JA[i, 2] = lz
        for k in range(3):
            JA[i, 3 + k] = cx * Jd[0, k] + cy * Jd[1, k] + cz * Jd[2, k]
    return JA


@_jit
def _partials(g, t):
    """Partial velocities of every body (Dou eqs. 28-36)."""
    JA = _jacobian(t)
    Jd, rb, d, rp, s = t.Jd, t.r_b, t.d, t.r_pu, t.s
    L = g.link_length_m
    Vl = np.empty((6, 3, 6))
    Wl = np.empty((6, 3, 6))
    for i in range(6):
        nx, ny, nz = d[i, 0] / L, d[i, 1] / L, d[i, 2] / L
        rx, ry, rz = rb[i, 0], rb[i, 1], rb[i, 2]
        for k in range(6):
            if k < 3:                         # V_b = [I, -[r_b]x J_d] (eq. 9)
                vx, vy, vz = (1.0 if k == 0 else 0.0), (1.0 if k == 1 else 0.0), (1.0 if k == 2 else 0.0)
            else:                             # -(r_b x J_d e_k) = J_d e_k x r_b
                jx, jy, jz = Jd[0, k - 3], Jd[1, k - 3], Jd[2, k - 3]
                vx = jy * rz - jz * ry
                vy = jz * rx - jx * rz
                vz = jx * ry - jy * rx
            va = JA[i, k]                     # V_A = e_z J_Ai (eq. 30)
            uz = vz - va
            Vl[i, 0, k] = 0.5 * vx            # eq. 32
            Vl[i, 1, k] = 0.5 * vy
            Vl[i, 2, k] = 0.5 * (va + vz)
            Wl[i, 0, k] = (ny * uz - nz * vy) / L   # eq. 31: n x (V_b - V_A) / L
            Wl[i, 1, k] = (nz * vx - nx * uz) / L
            Wl[i, 2, k] = (nx * vy - ny * vx) / L
    Vmu = np.empty((3, 6))
    Vmd = np.empty((3, 6))
    Wm = np.empty((3, 6))
    lmid = t.l_mid
    inv_l = 1.0 / lmid
    f_mu = g.upu_base_link_com_m * inv_l
    f_md = (lmid - g.upu_platform_link_com_m) * inv_l
    sx, sy, sz = s[0], s[1], s[2]
    rx, ry, rz = rp[0], rp[1], rp[2]
    for k in range(6):
        if k < 3:                             # V_pu = [I, -[r_pu]x J_d] (eq. 13)
            vx, vy, vz = (1.0 if k == 0 else 0.0), (1.0 if k == 1 else 0.0), (1.0 if k == 2 else 0.0)
        else:
            jx, jy, jz = Jd[0, k - 3], Jd[1, k - 3], Jd[2, k - 3]
            vx = jy * rz - jz * ry
            vy = jz * rx - jx * rz
            vz = jx * ry - jy * rx
        Wm[0, k] = (sy * vz - sz * vy) * inv_l    # eq. 33
        Wm[1, k] = (sz * vx - sx * vz) * inv_l
        Wm[2, k] = (sx * vy - sy * vx) * inv_l
        sv = sx * vx + sy * vy + sz * vz
        ax, ay, az = sx * sv, sy * sv, sz * sv    # along the axis
        Vmu[0, k] = (vx - ax) * f_mu              # eq. 34
        Vmu[1, k] = (vy - ay) * f_mu
        Vmu[2, k] = (vz - az) * f_mu
        Vmd[0, k] = ax + (vx - ax) * f_md         # eq. 35
        Vmd[1, k] = ay + (vy - ay) * f_md
        Vmd[2, k] = az + (vz - az) * f_md
    return Partials(JA, Vl, Wl, Vmu, Vmd, Wm)


@_jit
def _platform_inertia_world(g, R):
    """I_d = R I_body R^T."""
    Ib = g.platform_inertia_body_kgm2
    T = np.empty((3, 3))
    for a in range(3):
        for b in range(3):
            acc = 0.0
            for c in range(3):
                acc += R[a, c] * Ib[c, b]
            T[a, b] = acc
    I = np.empty((3, 3))
    for a in range(3):
        for b in range(3):
            I[a, b] = T[a, 0] * R[b, 0] + T[a, 1] * R[b, 1] + T[a, 2] * R[b, 2]
    return I


@_jit
def _mass(g, t, pv):
    """M(q) = sum_b m_b V_b^T V_b + W_b^T I_b W_b (the reference's kane.mass_matrix terms)."""
    Jd = t.Jd
    JA, Vl, Wl, Vmu, Vmd, Wm = pv.J_A, pv.V_l, pv.W_l, pv.V_mu, pv.V_md, pv.W_mid
    Id = _platform_inertia_world(g, t.R)
    IJ = np.empty((3, 3))                    # I_d J_d
    for a in range(3):
        for b in range(3):
            IJ[a, b] = Id[a, 0] * Jd[0, b] + Id[a, 1] * Jd[1, b] + Id[a, 2] * Jd[2, b]
    m_s, m_l, k_l = g.slider_mass_kg, g.link_mass_kg, g.link_inertia_kgm2
    m_mu, m_md, k_u = g.upu_base_link_mass_kg, g.upu_platform_link_mass_kg, g.upu_link_inertia_kgm2
    M = np.empty((6, 6))
    for a in range(6):
        for b in range(a, 6):
            acc = 0.0
            if a < 3 and b < 3 and a == b:
                acc += g.platform_mass_kg
            if a >= 3 and b >= 3:             # W_d^T I_d W_d, W_d = [0, J_d]
                acc += Jd[0, a - 3] * IJ[0, b - 3] + Jd[1, a - 3] * IJ[1, b - 3] + Jd[2, a - 3] * IJ[2, b - 3]
            sj = 0.0
            sv = 0.0
            sw = 0.0
            for i in range(6):
                sj += JA[i, a] * JA[i, b]
                for c in range(3):
                    sv += Vl[i, c, a] * Vl[i, c, b]
                    sw += Wl[i, c, a] * Wl[i, c, b]
            acc += m_s * sj + m_l * sv + k_l * sw
            u_mu = 0.0
            u_md = 0.0
            u_w = 0.0
            for c in range(3):
                u_mu += Vmu[c, a] * Vmu[c, b]
                u_md += Vmd[c, a] * Vmd[c, b]
                u_w += Wm[c, a] * Wm[c, b]
            acc += m_mu * u_mu + m_md * u_md + k_u * u_w
            M[a, b] = acc
            M[b, a] = acc
    return M
@_jit
def _force(geo, t, pv, q, qd, qdd, wrench):
    """F' (Dou eqs. 37-43) at (q, qd, qdd) with an external wrench (F [N], M [Nm]) on the
    platform (reference: kane.BodyMotion and kane._generalized_force)."""
    R, Jd, rb, d, rp, s, lmid = t.R, t.Jd, t.r_b, t.d, t.r_pu, t.s, t.l_mid
    JA, Vl, Wl, Vmu, Vmd, Wm = pv.J_A, pv.V_l, pv.W_l, pv.V_mu, pv.V_md, pv.W_mid
    L, g = geo.link_length_m, geo.gravity_m_s2
    sa, ca, sb, cb = math.sin(q[3]), math.cos(q[3]), math.sin(q[4]), math.cos(q[4])
    ad_, bd_ = qd[3], qd[4]
    # J_d_dot (reference: kinematics.angular_velocity_map_rate)
    Jdd = np.zeros((3, 3))
    Jdd[0, 2] = cb * bd_
    Jdd[1, 1] = -sa * ad_
    Jdd[1, 2] = -ca * cb * ad_ + sa * sb * bd_
    Jdd[2, 1] = ca * ad_
    Jdd[2, 2] = -sa * cb * ad_ - ca * sb * bd_
    w = np.empty(3)                          # omega_d, eps_d (eq. 3 and its derivative)
    e = np.empty(3)
    for r in range(3):
        w[r] = Jd[r, 0] * qd[3] + Jd[r, 1] * qd[4] + Jd[r, 2] * qd[5]
        e[r] = (Jd[r, 0] * qdd[3] + Jd[r, 1] * qdd[4] + Jd[r, 2] * qdd[5]
                + Jdd[r, 0] * qd[3] + Jdd[r, 1] * qd[4] + Jdd[r, 2] * qd[5])
    wx, wy, wz = w[0], w[1], w[2]
    ex, ey, ez = e[0], e[1], e[2]
    F = np.zeros(6)
    # platform: m_d (a_d - g) and J_d^T (I_d eps_d + omega_d x I_d omega_d)  (eqs. 38, 39)
    m_d = geo.platform_mass_kg
    F[0] = m_d * qdd[0]
    F[1] = m_d * qdd[1]
    F[2] = m_d * (qdd[2] + g)
    Id = _platform_inertia_world(geo, R)
    Iw = np.empty(3)
    Ie = np.empty(3)
    for r in range(3):
        Iw[r] = Id[r, 0] * wx + Id[r, 1] * wy + Id[r, 2] * wz
        Ie[r] = Id[r, 0] * ex + Id[r, 1] * ey + Id[r, 2] * ez
    tx = Ie[0] + wy * Iw[2] - wz * Iw[1]
    ty = Ie[1] + wz * Iw[0] - wx * Iw[2]
    tz = Ie[2] + wx * Iw[1] - wy * Iw[0]
    # external wrench on the platform: - V_d^T F_ext - W_d^T M_ext
    F[0] -= wrench[0]
    F[1] -= wrench[1]
    F[2] -= wrench[2]
    tx -= wrench[3]
    ty -= wrench[4]
    tz -= wrench[5]
    for k in range(3):
        F[3 + k] += Jd[0, k] * tx + Jd[1, k] * ty + Jd[2, k] * tz
    m_s, m_l, k_l = geo.slider_mass_kg, geo.link_mass_kg, geo.link_inertia_kgm2
    for i in range(6):
        rx, ry, rz = rb[i, 0], rb[i, 1], rb[i, 2]
        # v_b = v_d + w x r_b, a_b = a_d + e x r_b + w x (w x r_b)   (eqs. 9, 19)
        cx = wy * rz - wz * ry
        cy = wz * rx - wx * rz
        cz = wx * ry - wy * rx
        vbx, vby, vbz = qd[0] + cx, qd[1] + cy, qd[2] + cz
        abx = qdd[0] + (ey * rz - ez * ry) + (wy * cz - wz * cy)
        aby = qdd[1] + (ez * rx - ex * rz) + (wz * cx - wx * cz)
        abz = qdd[2] + (ex * ry - ey * rx) + (wx * cy - wy * cx)
        ld = 0.0
        for k in range(6):
            ld += JA[i, k] * qd[k]
        rvz = vbz - ld                       # v_b - v_A
        dx, dy, dz = d[i, 0], d[i, 1], d[i, 2]
        ldd = (dx * abx + dy * aby + dz * abz + (vbx * vbx + vby * vby + rvz * rvz)) / dz
        # PUS link: a_l = (a_A + a_b) / 2, eps_l = n x (a_b - a_A) / L  (eqs. 21, 22)
        alx, aly, alz = 0.5 * abx, 0.5 * aby, 0.5 * (ldd + abz)
        nx, ny, nz = dx / L, dy / L, dz / L
        uz = abz - ldd
        elx = (ny * uz - nz * aby) / L
        ely = (nz * abx - nx * uz) / L
        elz = (nx * aby - ny * abx) / L
        fs = m_s * (ldd + g)                  # slider along e_z
        fx, fy, fz = m_l * alx, m_l * aly, m_l * (alz + g)
        tlx, tly, tlz = k_l * elx, k_l * ely, k_l * elz
        for k in range(6):
            F[k] += (JA[i, k] * fs + Vl[i, 0, k] * fx + Vl[i, 1, k] * fy + Vl[i, 2, k] * fz
                     + Wl[i, 0, k] * tlx + Wl[i, 1, k] * tly + Wl[i, 2, k] * tlz)
    # UPU links (eqs. 13-17, 23-27)
    rx, ry, rz = rp[0], rp[1], rp[2]
    cx = wy * rz - wz * ry
    cy = wz * rx - wx * rz
    cz = wx * ry - wy * rx
    vpx, vpy, vpz = qd[0] + cx, qd[1] + cy, qd[2] + cz
    apx = qdd[0] + (ey * rz - ez * ry) + (wy * cz - wz * cy)
    apy = qdd[1] + (ez * rx - ex * rz) + (wz * cx - wx * cz)
    apz = qdd[2] + (ex * ry - ey * rx) + (wx * cy - wy * cx)
    sx, sy, sz = s[0], s[1], s[2]
    l = lmid
    l_dot = sx * vpx + sy * vpy + sz * vpz
    wmx = (sy * vpz - sz * vpy) / l
    wmy = (sz * vpx - sx * vpz) / l
    wmz = (sx * vpy - sy * vpx) / l
    emx = ((sy * apz - sz * apy) - 2.0 * l_dot * wmx) / l
    emy = ((sz * apx - sx * apz) - 2.0 * l_dot * wmy) / l
    emz = ((sx * apy - sy * apx) - 2.0 * l_dot * wmz) / l
    l_ddot = l * (wmx * wmx + wmy * wmy + wmz * wmz) + (sx * apx + sy * apy + sz * apz)
    sdx = wmy * sz - wmz * sy                # s_dot = w_m x s
    sdy = wmz * sx - wmx * sz
    sdz = wmx * sy - wmy * sx
    sddx = (emy * sz - emz * sy) + (wmy * sdz - wmz * sdy)   # s_ddot = e_m x s + w_m x s_dot
    sddy = (emz * sx - emx * sz) + (wmz * sdx - wmx * sdz)
    sddz = (emx * sy - emy * sx) + (wmx * sdy - wmy * sdx)
    l_mu, l_md = geo.upu_base_link_com_m, geo.upu_platform_link_com_m
    m_mu, m_md, k_u = geo.upu_base_link_mass_kg, geo.upu_platform_link_mass_kg, geo.upu_link_inertia_kgm2
    fmux, fmuy, fmuz = m_mu * sddx * l_mu, m_mu * sddy * l_mu, m_mu * (sddz * l_mu + g)
    c_md = l - l_md
    fmdx = m_md * (sddx * c_md + 2.0 * sdx * l_dot + sx * l_ddot)
    fmdy = m_md * (sddy * c_md + 2.0 * sdy * l_dot + sy * l_ddot)
    fmdz = m_md * (sddz * c_md + 2.0 * sdz * l_dot + sz * l_ddot + g)
    tux, tuy, tuz = k_u * emx, k_u * emy, k_u * emz
    for k in range(6):
        F[k] += (Vmu[0, k] * fmux + Vmu[1, k] * fmuy + Vmu[2, k] * fmuz
                 + Vmd[0, k] * fmdx + Vmd[1, k] * fmdy + Vmd[2, k] * fmdz
                 + Wm[0, k] * tux + Wm[1, k] * tuy + Wm[2, k] * tuz)
    return F


@_jit
def force_matrix_of_jacobian(JA):
    """G = [J_A1^T ... J_A6^T, e_gamma] (6, 7) (Dou eq. 43)."""
    G = np.zeros((6, 7))
    for i in range(6):
        for k in range(6):
            G[k, i] = JA[i, k]
    G[5, 6] = 1.0
    return G




# ------------------------------------------------------- mechanism kernels
@_jit
def pose_mass_force(geo, q, qd):
    """(Pose, Partials, M, h) at (q, qd) sharing one evaluation of the pose terms; ``geo``
    is the geometry record's element (``Geometry.record[0]``); no checks."""
    t = _pose(geo, q)
    pv = _partials(geo, t)
    zero = np.zeros(6)
    return t, pv, _mass(geo, t, pv), _force(geo, t, pv, q, qd, zero, zero)


@_jit
def plant_terms_kernel(geo, q, qd):
    t, pv, M, h = pose_mass_force(geo[0], q, qd)
    return PlantTerms(t.slider_m, pv.J_A, M, h, force_matrix_of_jacobian(pv.J_A))


def plant_terms(geometry, q, qd) -> PlantTerms:
    """s (6,) [m], J_A (6, 6), M (6, 6), h (6,) and G (6, 7) at (q, qd) (no checks: a link
    out of reach gives non-finite rows)."""
    return plant_terms_kernel(geometry.record, q, qd)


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
        t = _pose(g, q[k])
        slider[k] = t.slider_m
        reach[k] = t.reach_m2
        ok = True
        for i in range(6):
            ok = ok and t.reach_m2[i] > 0.0 and g.slider_min_m <= t.slider_m[i] <= g.slider_max_m
        if not ok:
            continue
        pv = _partials(g, t)
        Fk = _force(g, t, pv, q[k], qd[k], qdd[k], wrench[k])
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
