"""The mechanism's terms at one pose, compiled: inverse kinematics, J_A, the partial
velocities, M, F' (Kane, Dou et al. 2014 eqs. 3-43) and G, one sample at a time with scalar
loops (no numpy per-call overhead).

The plant calls :func:`plant_terms` every control period; ``pusupu_plant_sim.kernels.freeze``
calls :func:`pose_mass_force` and :func:`force_matrix_of_jacobian` in place; the batch
:func:`pusupu_dynamics.fast.solve` calls :func:`pose_terms`, :func:`partial_velocities` and
:func:`generalized_force` per sample. The vectorised numpy modules ``kinematics`` and
``kane`` are the labelled reference these kernels are tested against.

The geometry reaches the kernels as a named record's element (``Geometry.record[0]``;
fields named as the Geometry's attributes); the pose terms and the partial velocities
travel as named tuples (``Pose``, ``Partials``). No checks: a link that cannot reach its
rail gives inf/NaN rows. Compiled code is cached next to this file (numba ``cache=True``).
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
from numba import njit

# error_model="numpy": a float division by zero gives inf/NaN (as in the numpy reference)
# instead of raising, and the compiled loops carry no Python-style checks. The package's
# other kernel modules (distribution_kernels, fast) compile with the same settings.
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
def pose_terms(g, q):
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
def partial_velocities(g, t):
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
def mass_matrix(g, t, pv):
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
def generalized_force(geo, t, pv, q, qd, qdd, wrench):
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


# ------------------------------------------------------- the plant's terms
@_jit
def pose_mass_force(geo, q, qd):
    """(Pose, Partials, M, h) at (q, qd) sharing one evaluation of the pose terms; ``geo``
    is the geometry record's element (``Geometry.record[0]``); no checks."""
    t = pose_terms(geo, q)
    pv = partial_velocities(geo, t)
    zero = np.zeros(6)
    return t, pv, mass_matrix(geo, t, pv), generalized_force(geo, t, pv, q, qd, zero, zero)


@_jit
def plant_terms_kernel(geo, q, qd):
    t, pv, M, h = pose_mass_force(geo[0], q, qd)
    return PlantTerms(t.slider_m, pv.J_A, M, h, force_matrix_of_jacobian(pv.J_A))


def plant_terms(geometry, q, qd) -> PlantTerms:
    """s (6,) [m], J_A (6, 6), M (6, 6), h (6,) and G (6, 7) at (q, qd) (no checks: a link
    out of reach gives non-finite rows)."""
    return plant_terms_kernel(geometry.record, q, qd)


__all__ = ["Pose", "Partials", "PlantTerms", "pose_terms", "partial_velocities", "mass_matrix",
           "generalized_force", "force_matrix_of_jacobian", "pose_mass_force", "plant_terms_kernel",
           "plant_terms"]
