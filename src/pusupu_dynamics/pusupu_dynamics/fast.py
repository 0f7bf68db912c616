"""Single-sample numba kernels of the mechanism core (microseconds per call).

The vectorized modules (kinematics, kane, distribution) are the reference: these
kernels evaluate the same equations for ONE sample with scalar loops, so that the
plant simulator (every 1 ms period) and a 1 kHz planner avoid numpy's per-call
overhead. Conventions, symbols and equation numbers are those of kinematics.py and
kane.py (Dou et al. 2014); test_fast.py checks every kernel against the reference.

Use::

    pg = pack(geometry)                                # once: FastGeometry of float64 arrays
    s, J_A, M, h, G = plant_terms(pg, q, qd)           # plant, one period (no checks)
    tau, cond = single_pose_inverse_dynamics(pg, q, qd, qdd, "minimax")   # planner (checked)

Every public function taking ``pg`` is a thin Python wrapper around a ``*_kernel``
function of the same name that takes ``pg.data`` (one flat float64 vector) instead;
callers counting every microsecond may call the kernels directly. Inputs must be
contiguous float64 arrays of shape (6,) (``q``, ``qd``, ``qdd``), (6, 7) (``G``).

The plant-side kernels do no checks (a pose whose link cannot reach its rail gives
inf/NaN Jacobian rows, where the reference refuses the pose); the planner's
``single_pose_inverse_dynamics`` refuses bad input with the reference's InputError.
The compiled code is cached next to this file (numba ``cache=True``): the first call
in a fresh checkout compiles (seconds), later processes load the cache.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
from numba import njit

from pusupu_common.validation import InputError, finite_array, one_of

from .geometry import Geometry

# error_model="numpy": a float division by zero gives inf/NaN (as in the numpy reference)
# instead of raising, and the compiled loops carry no Python-style checks.
_jit = njit(cache=True, error_model="numpy")

# ------------------------------------------------------------------ packing
# Layout of FastGeometry.data (flat float64); the kernels index it with these constants.
_RAIL = 0            # (6, 2) rail xy [m], row-major
_JOINT = 12          # (6, 3) platform joints b_i in the platform frame [m]
_UPU_LOCAL = 30      # (3,) platform-side UPU joint in the platform frame [m]
_I_BODY = 33         # (3, 3) platform inertia about its centre, platform frame [kg m^2]
_L = 42              # PUS link length [m]
_M_PLATFORM = 43     # masses [kg]
_M_SLIDER = 44
_M_LINK = 45
_K_LINK = 46         # transverse link inertia [kg m^2]
_M_MU = 47           # base-side UPU link mass [kg]
_M_MD = 48           # platform-side UPU link mass [kg]
_K_UPU = 49          # sum of the two UPU link transverse inertias [kg m^2]
_L_MU = 50           # base-side UPU link centre of mass from the base U-joint [m]
_L_MD = 51           # platform-side UPU link centre of mass from the platform U-joint [m]
_UPU_BASE_Z = 52     # base U-joint height [m]
_GRAVITY = 53        # [m/s^2]
_SLIDER_MIN = 54     # stroke [m]
_SLIDER_MAX = 55
_N_DATA = 56


class FastGeometry(NamedTuple):
    """A Geometry packed into float64 arrays for the kernels (build with :func:`pack`).

    data: flat (56,) vector the kernels read (layout: the ``_RAIL`` ... constants);
    the other fields are read-only views / copies for people: rail_xy_m (6, 2),
    joint_local_m (6, 3), upu_local_m (3,), platform_inertia_body_kgm2 (3, 3);
    geometry: the source Geometry (used only to build error messages).
    """

    data: np.ndarray
    rail_xy_m: np.ndarray
    joint_local_m: np.ndarray
    upu_local_m: np.ndarray
    platform_inertia_body_kgm2: np.ndarray
    geometry: Geometry


def pack(geometry: Geometry) -> FastGeometry:
    """Pack ``geometry`` once into the flat float64 layout the kernels take."""
    g = geometry
    d = np.zeros(_N_DATA)
    d[_RAIL:_RAIL + 12] = g.rail_xy_m.reshape(-1)
    d[_JOINT:_JOINT + 18] = g.joint_local_m.reshape(-1)
    d[_UPU_LOCAL:_UPU_LOCAL + 3] = g.upu_local_m
    d[_I_BODY:_I_BODY + 9] = g.platform_inertia_body_kgm2.reshape(-1)
    d[_L] = g.link_length_m
    d[_M_PLATFORM] = g.platform_mass_kg
    d[_M_SLIDER] = g.slider_mass_kg
    d[_M_LINK] = g.link_mass_kg
    d[_K_LINK] = g.link_inertia_kgm2
    d[_M_MU] = g.upu_base_link_mass_kg
    d[_M_MD] = g.upu_platform_link_mass_kg
    d[_K_UPU] = g.upu_base_link_inertia_kgm2 + g.upu_platform_link_inertia_kgm2
    d[_L_MU] = g.upu_base_link_com_m
    d[_L_MD] = g.upu_platform_link_com_m
    d[_UPU_BASE_Z] = g.upu_base_joint_z_m
    d[_GRAVITY] = g.gravity_m_s2
    d[_SLIDER_MIN] = g.slider_min_m
    d[_SLIDER_MAX] = g.slider_max_m
    d.setflags(write=False)
    return FastGeometry(data=d, rail_xy_m=d[_RAIL:_RAIL + 12].reshape(6, 2),
                        joint_local_m=d[_JOINT:_JOINT + 18].reshape(6, 3), upu_local_m=d[_UPU_LOCAL:_UPU_LOCAL + 3],
                        platform_inertia_body_kgm2=d[_I_BODY:_I_BODY + 9].reshape(3, 3), geometry=g)


# ------------------------------------------------------------ pose terms
@_jit
def _pose(p, q):
    """R, J_d, r_b (6,3), d = B - A (6,3), slider heights (6), r_pu, UPU axis s, l_mid, min reach margin.

    Same quantities as kinematics.PoseTerms (Dou eqs. 3-5) and the UPU part of
    kane.PartialVelocities; reach margin = min_i (L^2 - h_i^2) [m^2] (> 0: reachable).
    """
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
    L = p[_L]
    rb = np.empty((6, 3))
    d = np.empty((6, 3))
    sl = np.empty(6)
    margin = np.inf
    for i in range(6):
        bx, by, bz = p[_JOINT + 3 * i], p[_JOINT + 3 * i + 1], p[_JOINT + 3 * i + 2]
        for r in range(3):
            rb[i, r] = R[r, 0] * bx + R[r, 1] * by + R[r, 2] * bz
        hx = q[0] + rb[i, 0] - p[_RAIL + 2 * i]
        hy = q[1] + rb[i, 1] - p[_RAIL + 2 * i + 1]
        rad = L * L - hx * hx - hy * hy
        margin = min(margin, rad)
        dz = math.sqrt(max(rad, 0.0))
        sl[i] = q[2] + rb[i, 2] - dz         # eq. 5, slider below its platform joint
        d[i, 0] = hx
        d[i, 1] = hy
        d[i, 2] = dz
    rp = np.empty(3)
    ux, uy, uz = p[_UPU_LOCAL], p[_UPU_LOCAL + 1], p[_UPU_LOCAL + 2]
    for r in range(3):
        rp[r] = R[r, 0] * ux + R[r, 1] * uy + R[r, 2] * uz
    s = np.empty(3)
    s[0] = q[0] + rp[0]
    s[1] = q[1] + rp[1]
    s[2] = q[2] + rp[2] - p[_UPU_BASE_Z]
    lmid = math.sqrt(s[0] * s[0] + s[1] * s[1] + s[2] * s[2])
    s /= lmid
    return R, Jd, rb, d, sl, rp, s, lmid, margin


@_jit
def _jacobian(Jd, rb, d):
    """Rows J_Ai (Dou eq. 6): l_dot_i = (d_i / d_iz)^T [I, -[r_b]x J_d] q_dot."""
    JA = np.empty((6, 6))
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
def _partials(p, Jd, rb, d, rp, s, lmid, JA):
    """Partial velocities (Dou eqs. 28-36) as in kane.PartialVelocities.

    Returns V_l, W_l (6, 3, 6) of the PUS links, V_mu, V_md, W_mid (3, 6) of the UPU links.
    """
    L = p[_L]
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
    inv_l = 1.0 / lmid
    f_mu = p[_L_MU] * inv_l
    f_md = (lmid - p[_L_MD]) * inv_l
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
    return Vl, Wl, Vmu, Vmd, Wm


@_jit
def _platform_inertia_world(p, R):
    """I_d = R I_body R^T."""
    T = np.empty((3, 3))
    for a in range(3):
        for b in range(3):
            acc = 0.0
            for c in range(3):
                acc += R[a, c] * p[_I_BODY + 3 * c + b]
            T[a, b] = acc
    I = np.empty((3, 3))
    for a in range(3):
        for b in range(3):
            I[a, b] = T[a, 0] * R[b, 0] + T[a, 1] * R[b, 1] + T[a, 2] * R[b, 2]
    return I


@_jit
def _mass(p, R, Jd, JA, Vl, Wl, Vmu, Vmd, Wm):
    """M(q) = sum_b m_b V_b^T V_b + W_b^T I_b W_b (same terms as kane.mass_matrix)."""
    Id = _platform_inertia_world(p, R)
    IJ = np.empty((3, 3))                    # I_d J_d
    for a in range(3):
        for b in range(3):
            IJ[a, b] = Id[a, 0] * Jd[0, b] + Id[a, 1] * Jd[1, b] + Id[a, 2] * Jd[2, b]
    m_s, m_l, k_l = p[_M_SLIDER], p[_M_LINK], p[_K_LINK]
    m_mu, m_md, k_u = p[_M_MU], p[_M_MD], p[_K_UPU]
    M = np.empty((6, 6))
    for a in range(6):
        for b in range(a, 6):
            acc = 0.0
            if a < 3 and b < 3 and a == b:
                acc += p[_M_PLATFORM]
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
def _force(p, q, qd, qdd, wrench, R, Jd, rb, d, rp, s, lmid, JA, Vl, Wl, Vmu, Vmd, Wm):
    """F' (Dou eqs. 37-43), the same body motions and sums as kane.BodyMotion / _generalized_force."""
    L, g = p[_L], p[_GRAVITY]
    sa, ca, sb, cb = math.sin(q[3]), math.cos(q[3]), math.sin(q[4]), math.cos(q[4])
    ad_, bd_ = qd[3], qd[4]
    # J_d_dot (kinematics.angular_velocity_map_rate)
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
    m_d = p[_M_PLATFORM]
    F[0] = m_d * qdd[0]
    F[1] = m_d * qdd[1]
    F[2] = m_d * (qdd[2] + g)
    Id = _platform_inertia_world(p, R)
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
    m_s, m_l, k_l = p[_M_SLIDER], p[_M_LINK], p[_K_LINK]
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
    l_mu, l_md = p[_L_MU], p[_L_MD]
    m_mu, m_md, k_u = p[_M_MU], p[_M_MD], p[_K_UPU]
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
def _force_matrix(JA):
    """G = [J_A1^T ... J_A6^T, e_gamma] (6, 7) (Dou eq. 43)."""
    G = np.zeros((6, 7))
    for i in range(6):
        for k in range(6):
            G[k, i] = JA[i, k]
    G[5, 6] = 1.0
    return G


# ------------------------------------------------------- mechanism kernels
@_jit
def slider_heights_kernel(p, q):
    return _pose(p, q)[4]


@_jit
def slider_jacobian_kernel(p, q):
    R, Jd, rb, d, sl, rp, s, lmid, margin = _pose(p, q)
    return _jacobian(Jd, rb, d)


@_jit
def force_matrix_kernel(p, q):
    R, Jd, rb, d, sl, rp, s, lmid, margin = _pose(p, q)
    return _force_matrix(_jacobian(Jd, rb, d))


@_jit
def generalized_force_kernel(p, q, qd, qdd, wrench):
    R, Jd, rb, d, sl, rp, s, lmid, margin = _pose(p, q)
    JA = _jacobian(Jd, rb, d)
    Vl, Wl, Vmu, Vmd, Wm = _partials(p, Jd, rb, d, rp, s, lmid, JA)
    return _force(p, q, qd, qdd, wrench, R, Jd, rb, d, rp, s, lmid, JA, Vl, Wl, Vmu, Vmd, Wm)


@_jit
def mass_matrix_kernel(p, q):
    R, Jd, rb, d, sl, rp, s, lmid, margin = _pose(p, q)
    JA = _jacobian(Jd, rb, d)
    Vl, Wl, Vmu, Vmd, Wm = _partials(p, Jd, rb, d, rp, s, lmid, JA)
    return _mass(p, R, Jd, JA, Vl, Wl, Vmu, Vmd, Wm)


@_jit
def bias_force_kernel(p, q, qd):
    zero = np.zeros(6)
    return generalized_force_kernel(p, q, qd, zero, zero)


@_jit
def plant_terms_kernel(p, q, qd):
    """(s (6), J_A (6,6), M (6,6), h (6), G (6,7)) sharing one evaluation of the pose terms."""
    R, Jd, rb, d, sl, rp, s, lmid, margin = _pose(p, q)
    JA = _jacobian(Jd, rb, d)
    Vl, Wl, Vmu, Vmd, Wm = _partials(p, Jd, rb, d, rp, s, lmid, JA)
    M = _mass(p, R, Jd, JA, Vl, Wl, Vmu, Vmd, Wm)
    zero = np.zeros(6)
    h = _force(p, q, qd, zero, zero, R, Jd, rb, d, rp, s, lmid, JA, Vl, Wl, Vmu, Vmd, Wm)
    return sl, JA, M, h, _force_matrix(JA)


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
        for c in range(5):
            Gr[r, c] = G[r, c]
        Gr[r, 5] = G[r, 6]
    x = _lu_solve(Gr, F)
    tau = np.zeros(7)
    for c in range(5):
        tau[c] = x[c]
    tau[6] = x[5]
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
    """t minimising max_i |a_i + t b_i| exactly (as distribution.minimax_parameter).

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
    return best_t


@_jit
def minimax_tau_kernel(G, F, limits):
    """Exact minimax tau = tau_0 + t n (docs/design.md §5.4) with |F_qi| <= limits_i (inf: no limit).

    Returns (tau (7,), feasible). As distribution.Minimax: t minimises the largest |F_qi|
    and is then clipped to the interval the limits allow (empty interval: feasible False).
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
    t = minimax_parameter_kernel(a, b)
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
    return tau, feasible


# status codes of single_pose_kernel
OK = 0
NOT_FINITE = 1
UNREACHABLE = 2
OUTSIDE_STROKE = 3
INFEASIBLE_LIMITS = 4
METHOD_NON_REDUNDANT = 0
METHOD_WLS = 1
METHOD_MINIMAX = 2


@_jit
def single_pose_kernel(p, q, qd, qdd, wrench, method, limits):
    """F', G and one distribution for one sample: (tau (7,), condition number, status).

    status: OK, NOT_FINITE (q, qd, qdd or wrench), UNREACHABLE (a link cannot reach its
    rail), OUTSIDE_STROKE, INFEASIBLE_LIMITS (minimax); tau is NaN unless OK.
    The condition number is that of the G the method uses (6x7, or 6x6 for non_redundant).
    """
    tau = np.full(7, np.nan)
    for k in range(6):
        if not (math.isfinite(q[k]) and math.isfinite(qd[k]) and math.isfinite(qdd[k])
                and math.isfinite(wrench[k])):
            return tau, np.nan, NOT_FINITE
    R, Jd, rb, d, sl, rp, s, lmid, margin = _pose(p, q)
    if not margin > 0.0:
        return tau, np.nan, UNREACHABLE
    for i in range(6):
        if sl[i] < p[_SLIDER_MIN] or sl[i] > p[_SLIDER_MAX]:
            return tau, np.nan, OUTSIDE_STROKE
    JA = _jacobian(Jd, rb, d)
    Vl, Wl, Vmu, Vmd, Wm = _partials(p, Jd, rb, d, rp, s, lmid, JA)
    F = _force(p, q, qd, qdd, wrench, R, Jd, rb, d, rp, s, lmid, JA, Vl, Wl, Vmu, Vmd, Wm)
    G = _force_matrix(JA)
    if method == METHOD_NON_REDUNDANT:
        tau, cond = non_redundant_tau_kernel(G, F)
        return tau, cond, OK
    cond = condition_number_kernel(G)
    if method == METHOD_WLS:
        return wls_tau_kernel(G, F), cond, OK
    tau, feasible = minimax_tau_kernel(G, F, limits)
    return tau, cond, OK if feasible else INFEASIBLE_LIMITS


@_jit
def batch_kernel(p, q, qd, qdd, wrench, method, limits):
    """single_pose_kernel over n samples: (tau (n, 7), cond (n,), status (n,))."""
    n = q.shape[0]
    tau = np.empty((n, 7))
    cond = np.empty(n)
    status = np.empty(n, dtype=np.int64)
    for k in range(n):
        t, c, st = single_pose_kernel(p, q[k], qd[k], qdd[k], wrench, method, limits)
        tau[k] = t
        cond[k] = c
        status[k] = st
    return tau, cond, status


# --------------------------------------------------------- Python wrappers
def slider_heights(pg: FastGeometry, q: np.ndarray) -> np.ndarray:
    """Slider heights l_i [m] (6,) at pose q (6,) (Dou eq. 5; no stroke or reach check)."""
    return slider_heights_kernel(pg.data, q)


def slider_jacobian(pg: FastGeometry, q: np.ndarray) -> np.ndarray:
    """J_A (6, 6), row i maps q_dot to l_dot_i (Dou eq. 6)."""
    return slider_jacobian_kernel(pg.data, q)


def force_matrix(pg: FastGeometry, q: np.ndarray) -> np.ndarray:
    """G (6, 7) with G tau = F' (Dou eq. 43)."""
    return force_matrix_kernel(pg.data, q)


_ZERO6 = np.zeros(6)
_ZERO6.setflags(write=False)
_NO_LIMITS = np.full(6, np.inf)
_NO_LIMITS.setflags(write=False)


def generalized_force(pg: FastGeometry, q, qd, qdd, external_wrench=None) -> np.ndarray:
    """Kane F' (6,) [N, Nm] for one sample; external_wrench (F [N], M [Nm]) on the platform."""
    return generalized_force_kernel(pg.data, q, qd, qdd, _ZERO6 if external_wrench is None else external_wrench)


def mass_matrix(pg: FastGeometry, q) -> np.ndarray:
    """M(q) (6, 6), F' = M q_ddot + h, built from the partial velocities."""
    return mass_matrix_kernel(pg.data, q)


def bias_force(pg: FastGeometry, q, qd) -> np.ndarray:
    """h(q, q_dot) (6,): velocity-product and gravity terms."""
    return bias_force_kernel(pg.data, q, qd)


def plant_terms(pg: FastGeometry, q, qd):
    """(s (6,) [m], J_A (6, 6), M (6, 6), h (6,), G (6, 7)) at (q, qd): the plant's per-period need."""
    return plant_terms_kernel(pg.data, q, qd)


_METHOD_CODES = {"non_redundant": METHOD_NON_REDUNDANT, "wls": METHOD_WLS, "minimax": METHOD_MINIMAX}
_COND_MAX: list[float] = []


def _condition_number_max() -> float:
    if not _COND_MAX:
        from .distribution import defaults
        _COND_MAX.append(float(defaults()["condition_number_max"]))
    return _COND_MAX[0]


def _as_vector6(name: str, x) -> np.ndarray:
    """x as a contiguous float64 (6,) array (fast when it already is one); finiteness is checked
    by the kernel."""
    if type(x) is np.ndarray and x.dtype == np.float64 and x.shape == (6,) and x.flags.c_contiguous:
        return x
    arr = finite_array(name, x, (6,))
    if arr.shape != (6,):
        raise InputError(name + " shape", arr.shape, "(6,) (one sample; use inverse_dynamics for a batch)")
    return np.ascontiguousarray(arr, dtype=np.float64)


def single_pose_inverse_dynamics(pg: FastGeometry, q, qd, qdd, method: str = "wls", external_wrench=None,
                                 force_limits_N=None, condition_number_max: float | None = None):
    """(tau (7,), condition_number) for one sample: F', G and one distribution.

    tau = (F_q1 .. F_q6 [N], M_c [Nm]); method "wls" (W = I), "non_redundant" (branch 6
    removed) or "minimax" (optional force_limits_N, 6 positive values). The condition
    number is that of the G the method uses. Bad input (NaN/Inf, wrong shape, a pose
    outside the stroke or out of reach, a near-singular G above condition_number_max,
    default from distribution_default.yaml, infeasible limits) raises the InputError of
    the vectorized path (inverse_dynamics.inverse_dynamics).
    """
    code = _METHOD_CODES.get(method)
    if code is None:
        one_of("distribution method", method, tuple(_METHOD_CODES))
    q = _as_vector6("q (x, y, z [m], alpha, beta, gamma [rad])", q)
    qd = _as_vector6("qd (velocity of q)", qd)
    qdd = _as_vector6("qdd (acceleration of q)", qdd)
    wrench = _ZERO6 if external_wrench is None else _as_vector6(
        "external_wrench (Fx, Fy, Fz [N], Mx, My, Mz [Nm])", external_wrench)
    if force_limits_N is None:
        limits = _NO_LIMITS
    else:
        limits = _as_vector6("force_limits_N", force_limits_N)
        if not np.all(limits > 0.0):
            raise InputError("force_limits_N", limits, "6 positive branch force limits [N]")
    tau, cond, status = single_pose_kernel(pg.data, q, qd, qdd, wrench, code, limits)
    limit = _condition_number_max() if condition_number_max is None else condition_number_max
    if status == OK and cond <= limit:
        return tau, cond
    _raise_reference_error(pg, q, qd, qdd, wrench, method, limits if force_limits_N is not None else None,
                           limit, status, cond)
    raise AssertionError("unreachable")  # pragma: no cover


def _raise_reference_error(pg, q, qd, qdd, wrench, method, limits, limit, status, cond):
    """Build the error through the vectorized reference, so that messages are identical."""
    from .distribution import Minimax, refuse_near_singular
    from .inverse_dynamics import inverse_dynamics
    from .kane import _check_state
    from .kinematics import inverse_kinematics
    geom = pg.geometry
    if status == NOT_FINITE:
        _check_state(q, qd, qdd)
        finite_array("external_wrench (Fx, Fy, Fz [N], Mx, My, Mz [Nm])", wrench, (6,))
    elif status in (UNREACHABLE, OUTSIDE_STROKE):
        inverse_kinematics(geom, q)
    elif status == INFEASIBLE_LIMITS:
        inverse_dynamics(geom, q, qd, qdd, external_wrench=wrench,
                         methods=(Minimax(force_limits_N=limits, condition_number_max=limit),))
    what = "G without branch 6 (6x6)" if method == "non_redundant" else "G (6x7)"
    refuse_near_singular(np.asarray(cond), limit, what)
    # rounding put the reference on the other side of a bound: refuse all the same
    raise InputError("single pose (fast path)", f"status {status}", "a reachable pose inside the stroke, "
                     "finite inputs and force limits that admit a distribution")


__all__ = ["FastGeometry", "pack", "slider_heights", "slider_jacobian", "force_matrix", "generalized_force",
           "mass_matrix", "bias_force", "plant_terms", "single_pose_inverse_dynamics", "wls_tau_kernel",
           "non_redundant_tau_kernel", "minimax_tau_kernel", "minimax_parameter_kernel",
           "condition_number_kernel", "single_pose_kernel", "plant_terms_kernel"]


def batch_inverse_dynamics(pg: FastGeometry, q, qd, qdd, method: str = "wls",
                           condition_number_max: float | None = None):
    """(tau (n, 7), condition_number (n,)) for a batch of samples (n, 6), compiled.

    The same kernel as :func:`single_pose_inverse_dynamics` in a compiled loop: the fast
    way to plan a long trajectory. Any refused sample (NaN/Inf, out of reach or stroke,
    near-singular G) raises the vectorized path's InputError for the first such sample.
    """
    code = _METHOD_CODES.get(method)
    if code is None:
        one_of("distribution method", method, tuple(_METHOD_CODES))
    arrays = [np.ascontiguousarray(finite_array(name, x, (6,)), dtype=np.float64).reshape(-1, 6)
              for name, x in (("q", q), ("qd", qd), ("qdd", qdd))]
    if not (arrays[0].shape == arrays[1].shape == arrays[2].shape):
        raise InputError("q, qd, qdd shapes", [a.shape for a in arrays], "the same (n, 6) shape")
    tau, cond, status = batch_kernel(pg.data, arrays[0], arrays[1], arrays[2], _ZERO6, code, _NO_LIMITS)
    limit = _condition_number_max() if condition_number_max is None else condition_number_max
    bad = np.flatnonzero((status != OK) | ~(cond <= limit))
    if bad.size:
        k = int(bad[0])
        _raise_reference_error(pg, arrays[0][k], arrays[1][k], arrays[2][k], _ZERO6, method, None, limit,
                               int(status[k]), float(cond[k]))
    return tau, cond


def warm(geometry: Geometry | None = None) -> None:
    """Call every kernel once: compiles it, or loads it from numba's cache."""
    from .kinematics import home_pose
    geometry = Geometry.default() if geometry is None else geometry
    pg = pack(geometry)
    q, z = home_pose(geometry), np.zeros(6)
    plant_terms(pg, q, z)
    for m in ("wls", "non_redundant", "minimax"):
        single_pose_inverse_dynamics(pg, q, z, z, m)
        batch_inverse_dynamics(pg, q[None], z[None], z[None], m)
    for f in (slider_heights, slider_jacobian, force_matrix, mass_matrix):
        f(pg, q)
    bias_force(pg, q, z)
    generalized_force(pg, q, z, z)
