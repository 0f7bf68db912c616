"""Kane inverse dynamics of the 6PUS-UPU robot (Dou et al. 2014, eqs. 7-43): the
vectorised numpy REFERENCE.

Production code computes M, h, F' and G in ``fast`` (compiled, one sample at a time);
this module writes the same model with whole-array numpy operations, and the body
positions, velocities and energies the validation tests build Lagrange's equations and
the power balance from. Production code does not call it.

Bodies: the platform, 6 sliders, 6 PUS links and the two UPU links. For each body
we form the partial velocity V (3 x 6) and partial angular velocity W (3 x 6) with
v = V q_dot, omega = W q_dot (Dou eqs. 28-36) and its accelerations (eqs. 19-27).
Kane's equations (37)-(42), with the actuator forces F_qi (along +z on slider i)
and the UPU constraint torque M_c (about the twist gamma, docs/design.md §4.1) moved to the
left, give

    G tau = F'(q, q_dot, q_ddot)
    F' = sum_b [ V_b^T m_b (a_b - g) + W_b^T (I_b eps_b + omega_b x I_b omega_b) ]
         - V_d^T F_ext - W_d^T M_ext,

G = [J_A1^T ... J_A6^T, e_gamma] (6 x 7), tau = (F_q1 .. F_q6, M_c). Because every
a_b is affine in q_ddot, F' = M(q) q_ddot + h(q, q_dot) exactly, with gravity in h.

Modelling notes (shared with the papers):
* PUS link i: omega_li = n_i x (v_bi - v_Ai) / L (eq. 11, no spin about its own
  axis; a slender rod has no axial inertia so the spin does not matter); its centre
  of mass is at mid-length, so v_li = (v_Ai + v_bi) / 2 (eq. 12).
* UPU: omega_mid = s x v_pu / l_mid (eq. 15) for both UPU links (the prismatic pair
  keeps them coaxial); base-side centre of mass at l_mu from the base U-joint
  (eq. 16), platform-side at l_md from the platform U-joint (eq. 17).
* Eq. 25 needs the Coriolis term written out: eps_mid = (s x a_pu - 2 l_dot omega_mid) / l_mid,
  obtained by differentiating eq. 15 (the print drops the cross product layout).
"""

from __future__ import annotations

import numpy as np

from .checks import check_q, check_state, check_wrench
from .geometry import Geometry
from .kinematics import (PoseTerms, angular_velocity_map_rate, rotation_matrix, skew,
                         slider_jacobian_from_terms)

E_GAMMA = np.array([0.0, 0.0, 0.0, 0.0, 0.0, 1.0])


def _mv(M, v):
    """Batched matrix-vector product (..., m, n) x (..., n) -> (..., m)."""
    return np.einsum("...ij,...j->...i", M, v)


class PartialVelocities:
    """Partial velocities of every body at a batch of poses (Dou eqs. 28-36).

    Shapes: V_b, V_A, V_l, W_l: (..., 6, 3, 6); J_A: (..., 6, 6); W_d, V_pu, W_mid,
    V_mu, V_md: (..., 3, 6); s (..., 3) UPU axis, l_mid (...) UPU length [m].
    """

    def __init__(self, geom: Geometry, t: PoseTerms):
        self.geom = geom
        self.t = t
        shape = t.q.shape[:-1]
        L = geom.link_length_m
        eye = np.broadcast_to(np.eye(3), shape + (3, 3))
        self.W_d = np.concatenate([np.zeros(shape + (3, 3)), t.Jd], axis=-1)           # eq. 29
        rot_b = -skew(t.r_b) @ t.Jd[..., None, :, :]                                      # (...,6,3,3)
        self.V_b = np.concatenate([np.broadcast_to(eye[..., None, :, :], rot_b.shape), rot_b], axis=-1)  # eq. 9
        self.J_A = slider_jacobian_from_terms(t)                                          # eq. 6
        self.V_A = np.zeros(shape + (6, 3, 6))
        self.V_A[..., 2, :] = self.J_A                                                   # eq. 30
        self.W_l = skew(t.n) @ (self.V_b - self.V_A) / L                                 # eq. 31
        self.V_l = 0.5 * (self.V_A + self.V_b)                                           # eq. 32
        # UPU (eqs. 33-35)
        L_mid = t.P_u - np.array([0.0, 0.0, geom.upu_base_joint_z_m])
        self.l_mid = np.linalg.norm(L_mid, axis=-1)
        self.s = L_mid / self.l_mid[..., None]
        self.V_pu = np.concatenate([eye, -skew(t.r_pu) @ t.Jd], axis=-1)                  # eq. 13
        inv_l = 1.0 / self.l_mid[..., None, None]
        self.W_mid = skew(self.s) @ self.V_pu * inv_l                                    # eq. 33
        ss = self.s[..., :, None] * self.s[..., None, :]
        along = ss @ self.V_pu
        perp = self.V_pu - along
        self.V_mu = perp * (geom.upu_base_link_com_m * inv_l)                            # eq. 34
        self.V_md = along + perp * ((self.l_mid[..., None, None] - geom.upu_platform_link_com_m) * inv_l)  # eq. 35


class BodyMotion:
    """Velocities and accelerations of every body (Dou eqs. 3-27) for (q, qd, qdd)."""

    def __init__(self, pv: PartialVelocities, qd: np.ndarray, qdd: np.ndarray):
        g, t = pv.geom, pv.t
        L = g.link_length_m
        q = t.q
        # platform (eq. 3 and its derivative)
        self.v_d = qd[..., :3]
        self.w_d = _mv(t.Jd, qd[..., 3:])
        Jd_dot = angular_velocity_map_rate(q[..., 3], q[..., 4], qd[..., 3], qd[..., 4])
        self.a_d = qdd[..., :3]
        self.e_d = _mv(t.Jd, qdd[..., 3:]) + _mv(Jd_dot, qd[..., 3:])
        w = self.w_d[..., None, :]
        # spherical joints b_i (eqs. 9, 19)
        self.v_b = self.v_d[..., None, :] + np.cross(w, t.r_b)
        self.a_b = (self.a_d[..., None, :] + np.cross(self.e_d[..., None, :], t.r_b)
                    + np.cross(w, np.cross(w, t.r_b)))
        # sliders: d . (v_b - v_A) = 0 and its derivative d . (a_b - a_A) + |v_b - v_A|^2 = 0
        self.ld = _mv(pv.J_A, qd)
        self.v_A = np.zeros_like(self.v_b)
        self.v_A[..., 2] = self.ld
        rel_v = self.v_b - self.v_A
        self.ldd = (np.einsum("...k,...k->...", t.d, self.a_b) + np.einsum("...k,...k->...", rel_v, rel_v)) / t.d[..., 2]
        self.a_A = np.zeros_like(self.a_b)
        self.a_A[..., 2] = self.ldd
        # PUS links (eqs. 11, 12, 21, 22)
        self.w_l = np.cross(t.n, rel_v) / L
        self.v_l = 0.5 * (self.v_A + self.v_b)
        self.e_l = np.cross(t.n, self.a_b - self.a_A) / L
        self.a_l = 0.5 * (self.a_A + self.a_b)
        # UPU (eqs. 13-17, 23-27)
        s, l = pv.s, pv.l_mid
        v_pu = self.v_d + np.cross(self.w_d, t.r_pu)
        a_pu = self.a_d + np.cross(self.e_d, t.r_pu) + np.cross(self.w_d, np.cross(self.w_d, t.r_pu))
        l_dot = np.einsum("...k,...k->...", s, v_pu)
        self.w_m = np.cross(s, v_pu) / l[..., None]
        self.e_m = (np.cross(s, a_pu) - 2.0 * l_dot[..., None] * self.w_m) / l[..., None]
        l_ddot = l * np.einsum("...k,...k->...", self.w_m, self.w_m) + np.einsum("...k,...k->...", s, a_pu)
        s_dot = np.cross(self.w_m, s)
        s_ddot = np.cross(self.e_m, s) + np.cross(self.w_m, s_dot)
        l_mu, l_md = g.upu_base_link_com_m, g.upu_platform_link_com_m
        self.v_mu = s_dot * l_mu
        self.a_mu = s_ddot * l_mu
        self.v_md = s * l_dot[..., None] + s_dot * (l - l_md)[..., None]
        self.a_md = (s_ddot * (l - l_md)[..., None] + 2.0 * s_dot * l_dot[..., None]
                     + s * l_ddot[..., None])


def _platform_inertia_world(g: Geometry, R: np.ndarray) -> np.ndarray:
    return R @ g.platform_inertia_body_kgm2 @ np.swapaxes(R, -1, -2)


def _generalized_force(g: Geometry, pv: PartialVelocities, m: BodyMotion, external_wrench=None) -> np.ndarray:
    t = pv.t
    grav = np.array([0.0, 0.0, -g.gravity_m_s2])
    I_d = _platform_inertia_world(g, t.R)
    # platform: V_d = [I 0], W_d = [0 J_d]   (eqs. 28, 29, 38, 39)
    f_lin = g.platform_mass_kg * (m.a_d - grav)
    torque = _mv(I_d, m.e_d) + np.cross(m.w_d, _mv(I_d, m.w_d))
    F = np.concatenate([f_lin, np.zeros_like(f_lin)], axis=-1) + np.einsum("...ki,...k->...i", pv.W_d, torque)
    # sliders: v_A = J_A q_dot e_z
    F = F + np.einsum("...ji,...j->...i", pv.J_A, g.slider_mass_kg * (m.ldd + g.gravity_m_s2))
    # PUS links: rod inertia k (I - n n^T); W_l^T n = 0 and omega_l . n = 0, so this is k W_l^T eps_l
    F = F + np.einsum("...jki,...jk->...i", pv.V_l, g.link_mass_kg * (m.a_l - grav))
    F = F + np.einsum("...jki,...jk->...i", pv.W_l, g.link_inertia_kgm2 * m.e_l)
    # UPU links (same rod argument about the axis s)
    k_u = g.upu_link_inertia_kgm2
    F = F + np.einsum("...ki,...k->...i", pv.V_mu, g.upu_base_link_mass_kg * (m.a_mu - grav))
    F = F + np.einsum("...ki,...k->...i", pv.V_md, g.upu_platform_link_mass_kg * (m.a_md - grav))
    F = F + np.einsum("...ki,...k->...i", pv.W_mid, k_u * m.e_m)
    if external_wrench is not None:
        w = check_wrench(external_wrench)
        w = np.broadcast_to(w, F.shape)  # one wrench for every sample, or one per sample
        F = F - np.concatenate([w[..., :3], np.einsum("...ki,...k->...i", pv.W_d[..., 3:], w[..., 3:])], axis=-1)
    return F


def generalized_force(geom: Geometry, q, qd, qdd, external_wrench=None) -> np.ndarray:
    """F' (..., 6): the generalized force the actuators plus the UPU constraint supply.

    Actuators and constraint satisfy G tau = F' (Dou eqs. 42-43). ``external_wrench``
    (..., 6) = (F [N], M [Nm]) acts on the platform at its centre, world frame.
    """
    q, qd, qdd = check_state(q, qd, qdd)
    t = PoseTerms(geom, q)
    pv = PartialVelocities(geom, t)
    return _generalized_force(geom, pv, BodyMotion(pv, qd, qdd), external_wrench)


def force_matrix_from_jacobian(J_A: np.ndarray) -> np.ndarray:
    """G = [J_A1^T ... J_A6^T, e_gamma] (..., 6, 7) from the slider Jacobian (..., 6, 6)."""
    G = np.empty(J_A.shape[:-2] + (6, 7))
    G[..., :, :6] = np.swapaxes(J_A, -1, -2)
    G[..., :, 6] = E_GAMMA
    return G


def force_matrix(geom: Geometry, q) -> np.ndarray:
    """G (..., 6, 7) with G tau = F', tau = (F_q1 .. F_q6 [N], M_c [Nm]) (Dou eq. 43)."""
    return force_matrix_from_jacobian(slider_jacobian_from_terms(PoseTerms(geom, q)))


def mass_matrix(geom: Geometry, q) -> np.ndarray:
    """M(q) (..., 6, 6), symmetric positive definite, with F' = M q_ddot + h."""
    q = check_q(q)
    g = geom
    t = PoseTerms(g, q)
    pv = PartialVelocities(g, t)
    I_d = _platform_inertia_world(g, t.R)
    M = np.zeros(q.shape[:-1] + (6, 6))
    M[..., :3, :3] = g.platform_mass_kg * np.eye(3)
    M = M + np.swapaxes(pv.W_d, -1, -2) @ I_d @ pv.W_d
    M = M + g.slider_mass_kg * np.einsum("...ji,...jk->...ik", pv.J_A, pv.J_A)
    M = M + g.link_mass_kg * np.einsum("...jai,...jak->...ik", pv.V_l, pv.V_l)
    M = M + g.link_inertia_kgm2 * np.einsum("...jai,...jak->...ik", pv.W_l, pv.W_l)
    M = M + g.upu_base_link_mass_kg * np.swapaxes(pv.V_mu, -1, -2) @ pv.V_mu
    M = M + g.upu_platform_link_mass_kg * np.swapaxes(pv.V_md, -1, -2) @ pv.V_md
    M = M + g.upu_link_inertia_kgm2 * np.swapaxes(pv.W_mid, -1, -2) @ pv.W_mid
    return M


def bias_force(geom: Geometry, q, qd) -> np.ndarray:
    """h(q, q_dot) (..., 6): velocity-product and gravity terms, F' = M q_ddot + h."""
    q, qd, _ = check_state(q, qd)
    return generalized_force(geom, q, qd, np.zeros_like(q))


# ------------------------------------------------------------------ energies
def body_positions(geom: Geometry, q) -> dict[str, np.ndarray]:
    """Centres of mass [m]: platform (...,3), sliders/links (...,6,3), UPU links (...,3)."""
    q = check_q(q)
    t = PoseTerms(geom, q)
    base = np.array([0.0, 0.0, geom.upu_base_joint_z_m])
    L_mid = t.P_u - base
    s = L_mid / np.linalg.norm(L_mid, axis=-1, keepdims=True)
    return {"platform": q[..., :3], "slider": t.A, "link": 0.5 * (t.A + t.B),
            "upu_base_link": base + s * geom.upu_base_link_com_m,
            "upu_platform_link": t.P_u - s * geom.upu_platform_link_com_m,
            "R": t.R, "n": t.n, "s": s}


def body_velocities(geom: Geometry, q, qd) -> dict[str, np.ndarray]:
    """Body velocities (Dou eqs. 3-17) from the partial velocities: v [m/s], w [rad/s]."""
    q, qd, _ = check_state(q, qd)
    pv = PartialVelocities(geom, PoseTerms(geom, q))
    m = BodyMotion(pv, qd, np.zeros_like(q))
    return {"platform_v": m.v_d, "platform_w": m.w_d, "slider_v": m.v_A, "link_v": m.v_l,
            "link_w": m.w_l, "upu_base_link_v": m.v_mu, "upu_platform_link_v": m.v_md, "upu_w": m.w_m}


def kinetic_energy(geom: Geometry, q, qd) -> np.ndarray:
    """T(q, q_dot) [J] summed over all bodies, from the same body velocities."""
    g = geom
    v = body_velocities(g, q, qd)
    R = rotation_of(g, q)
    I_d = _platform_inertia_world(g, R)

    def sq(x):
        return np.einsum("...k,...k->...", x, x)

    T = 0.5 * g.platform_mass_kg * sq(v["platform_v"])
    T = T + 0.5 * np.einsum("...i,...ij,...j->...", v["platform_w"], I_d, v["platform_w"])
    T = T + 0.5 * g.slider_mass_kg * sq(v["slider_v"]).sum(-1)
    T = T + 0.5 * g.link_mass_kg * sq(v["link_v"]).sum(-1) + 0.5 * g.link_inertia_kgm2 * sq(v["link_w"]).sum(-1)
    T = T + 0.5 * g.upu_base_link_mass_kg * sq(v["upu_base_link_v"])
    T = T + 0.5 * g.upu_platform_link_mass_kg * sq(v["upu_platform_link_v"])
    T = T + 0.5 * g.upu_link_inertia_kgm2 * sq(v["upu_w"])
    return T


def rotation_of(geom: Geometry, q) -> np.ndarray:
    q = check_q(q)
    return rotation_matrix(q[..., 3], q[..., 4], q[..., 5])


def potential_energy(geom: Geometry, q) -> np.ndarray:
    """V(q) [J]: gravity potential of all bodies, zero at z = 0."""
    g = geom
    p = body_positions(g, q)
    V = g.platform_mass_kg * p["platform"][..., 2]
    V = V + g.slider_mass_kg * p["slider"][..., 2].sum(-1) + g.link_mass_kg * p["link"][..., 2].sum(-1)
    V = V + g.upu_base_link_mass_kg * p["upu_base_link"][..., 2]
    V = V + g.upu_platform_link_mass_kg * p["upu_platform_link"][..., 2]
    return g.gravity_m_s2 * V
