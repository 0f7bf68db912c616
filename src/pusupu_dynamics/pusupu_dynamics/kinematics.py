"""Inverse kinematics and slider Jacobian of the 6PUS-UPU robot (Dou et al. 2014, eqs. 3-6):
the vectorised numpy REFERENCE.

Production code (planner, plant, checks) computes these quantities in ``fast`` (compiled,
one sample at a time); this module writes the same equations with whole-array numpy
operations so that the tests can compare the production kernels against an independent
form. It refuses bad input exactly as production does (``checks``). Only
:func:`orientation_quaternion`, :func:`pose_position_quaternion` and its inverse
:func:`pose_from_position_quaternion` are used in production (by the plant node, the
orchestrator and the bag reader): they are not part of the mechanism model.

Generalized coordinates q = (x, y, z, alpha, beta, gamma) [m, rad]; every function is
vectorized over leading sample dimensions (q has shape (..., 6)).
"""

from __future__ import annotations

import math

import numpy as np

from .checks import check_q, refuse_pose
from .geometry import Geometry, home_pose  # noqa: F401  (home_pose: re-exported for importers)


def rotation_matrix(alpha, beta, gamma) -> np.ndarray:
    """R = Rx(alpha) Ry(beta) Rz(gamma), shape (..., 3, 3) (docs/design.md §4.1)."""
    alpha, beta, gamma = np.broadcast_arrays(*(np.asarray(v, dtype=float) for v in (alpha, beta, gamma)))
    sa, ca = np.sin(alpha), np.cos(alpha)
    sb, cb = np.sin(beta), np.cos(beta)
    sg, cg = np.sin(gamma), np.cos(gamma)
    R = np.empty(alpha.shape + (3, 3))
    R[..., 0, 0] = cb * cg
    R[..., 0, 1] = -cb * sg
    R[..., 0, 2] = sb
    R[..., 1, 0] = ca * sg + sa * sb * cg
    R[..., 1, 1] = ca * cg - sa * sb * sg
    R[..., 1, 2] = -sa * cb
    R[..., 2, 0] = sa * sg - ca * sb * cg
    R[..., 2, 1] = sa * cg + ca * sb * sg
    R[..., 2, 2] = ca * cb
    return R


def orientation_quaternion(alpha: float, beta: float, gamma: float) -> tuple[float, float, float, float]:
    """Unit quaternion (x, y, z, w) of R = Rx(alpha) Ry(beta) Rz(gamma) [rad], w >= 0.

    The product q_x(alpha) q_y(beta) q_z(gamma) of the three axis quaternions (Hamilton
    convention, so it composes like the matrices), in closed form on floats: the plant
    node calls it for every published pose, where numpy's per-call overhead on a 3x3
    matrix cost ~10 us. The test suite checks it against :func:`rotation_matrix`.
    """
    sa, ca = math.sin(0.5 * alpha), math.cos(0.5 * alpha)
    sb, cb = math.sin(0.5 * beta), math.cos(0.5 * beta)
    sg, cg = math.sin(0.5 * gamma), math.cos(0.5 * gamma)
    # (sa, 0, 0, ca) * (0, sb, 0, cb) = (sa cb, ca sb, sa sb, ca cb), then * (0, 0, sg, cg)
    x1, y1, z1, w1 = sa * cb, ca * sb, sa * sb, ca * cb
    x, y, z, w = x1 * cg + y1 * sg, y1 * cg - x1 * sg, z1 * cg + w1 * sg, w1 * cg - z1 * sg
    return (-x, -y, -z, -w) if w < 0.0 else (x, y, z, w)


def pose_position_quaternion(pose) -> tuple[float, float, float, float, float, float, float]:
    """(x, y, z [m], qx, qy, qz, qw) of a pose (x, y, z, alpha, beta, gamma) [m, rad]:
    the numbers of the ``geometry_msgs/PoseStamped`` the plant publishes, in field order."""
    return (float(pose[0]), float(pose[1]), float(pose[2]),
            *orientation_quaternion(float(pose[3]), float(pose[4]), float(pose[5])))


def pose_from_position_quaternion(position_m, quaternion) -> np.ndarray:
    """Poses (x, y, z, alpha, beta, gamma) [m, rad], shape (n, 6), of positions (n, 3) and
    unit quaternions (x, y, z, w) (n, 4): the inverse of :func:`pose_position_quaternion`
    (a recorded ``PoseStamped`` back to the pose the plant had).

    With R = Rx(alpha) Ry(beta) Rz(gamma) (:func:`rotation_matrix`): R02 = s_beta,
    R12 = -s_alpha c_beta, R22 = c_alpha c_beta, R01 = -c_beta s_gamma, R00 = c_beta c_gamma,
    so alpha = atan2(-R12, R22), beta = atan2(R02, hypot(R12, R22)), gamma = atan2(-R01,
    R00): exact for |beta| < pi/2 (the workspace is far inside it) and independent of the
    quaternion's sign and of a norm off 1 by rounding.
    """
    p = np.asarray(position_m, dtype=float).reshape(-1, 3)
    q = np.asarray(quaternion, dtype=float).reshape(-1, 4)
    x, y, z, w = q[:, 0], q[:, 1], q[:, 2], q[:, 3]
    s = 2.0 / np.maximum(np.einsum("ij,ij->i", q, q), np.finfo(float).tiny)     # 2 / |q|^2
    r00 = 1.0 - s * (y * y + z * z)
    r01 = s * (x * y - z * w)
    r02 = s * (x * z + y * w)
    r12 = s * (y * z - x * w)
    r22 = 1.0 - s * (x * x + y * y)
    out = np.empty((len(p), 6))
    out[:, :3] = p
    out[:, 3] = np.arctan2(-r12, r22)
    out[:, 4] = np.arctan2(r02, np.hypot(r12, r22))
    out[:, 5] = np.arctan2(-r01, r00)
    out[:, 3:] += 0.0          # -0.0 (atan2 of -0) as 0.0, as the engine has it
    return out


def angular_velocity_map(alpha, beta) -> np.ndarray:
    """J_d with omega_d = J_d (alpha_dot, beta_dot, gamma_dot), shape (..., 3, 3) (Dou eq. 3).

    Derivation for R = Rx(alpha) Ry(beta) Rz(gamma): the three rates turn about
    e_x, about Rx(alpha) e_y and about Rx(alpha) Ry(beta) e_z, so
    omega = alpha_dot (1, 0, 0) + beta_dot (0, c_alpha, s_alpha)
          + gamma_dot (s_beta, -s_alpha c_beta, c_alpha c_beta).
    Hence J_d = [[1, 0, s_beta], [0, c_alpha, -s_alpha c_beta], [0, s_alpha, c_alpha c_beta]].
    Both papers print -s_alpha (without c_beta) in the middle row; that is a misprint
    (their third row keeps the c_beta). The test suite checks this map against
    finite differences of R: [omega]x = R_dot R^T.
    """
    alpha, beta = np.broadcast_arrays(np.asarray(alpha, dtype=float), np.asarray(beta, dtype=float))
    sa, ca, sb, cb = np.sin(alpha), np.cos(alpha), np.sin(beta), np.cos(beta)
    J = np.zeros(alpha.shape + (3, 3))
    J[..., 0, 0] = 1.0
    J[..., 0, 2] = sb
    J[..., 1, 1] = ca
    J[..., 1, 2] = -sa * cb
    J[..., 2, 1] = sa
    J[..., 2, 2] = ca * cb
    return J


def angular_velocity_map_rate(alpha, beta, alpha_dot, beta_dot) -> np.ndarray:
    """d/dt J_d(alpha, beta), shape (..., 3, 3) (enters eps_d = J_d qdd_rot + J_d_dot qd_rot)."""
    alpha, beta, ad, bd = np.broadcast_arrays(*(np.asarray(v, dtype=float) for v in (alpha, beta, alpha_dot, beta_dot)))
    sa, ca, sb, cb = np.sin(alpha), np.cos(alpha), np.sin(beta), np.cos(beta)
    Jd = np.zeros(alpha.shape + (3, 3))
    Jd[..., 0, 2] = cb * bd
    Jd[..., 1, 1] = -sa * ad
    Jd[..., 1, 2] = -ca * cb * ad + sa * sb * bd
    Jd[..., 2, 1] = ca * ad
    Jd[..., 2, 2] = -sa * cb * ad - ca * sb * bd
    return Jd


def skew(v: np.ndarray) -> np.ndarray:
    """[v]x with [v]x w = v x w, shape (..., 3, 3)."""
    S = np.zeros(v.shape[:-1] + (3, 3))
    S[..., 0, 1] = -v[..., 2]
    S[..., 0, 2] = v[..., 1]
    S[..., 1, 0] = v[..., 2]
    S[..., 1, 2] = -v[..., 0]
    S[..., 2, 0] = -v[..., 1]
    S[..., 2, 1] = v[..., 0]
    return S


class PoseTerms:
    """Position-level quantities of one batch of poses (reference, shared by kane.py).

    Attributes (shapes with leading sample dims ``...``):
        R (...,3,3); Jd (...,3,3); r_b (...,6,3) platform joints relative to P, world frame;
        B (...,6,3); A (...,6,3) slider U-joint centres; d (...,6,3) = B - A; n = d / L;
        slider_m (...,6); r_pu (...,3) UPU platform joint relative to P; P_u (...,3).
    """

    __slots__ = ("q", "R", "Jd", "r_b", "B", "A", "d", "n", "slider_m", "r_pu", "P_u")

    def __init__(self, geom: Geometry, q: np.ndarray):
        q = check_q(q)
        self.q = q
        P = q[..., :3]
        self.R = rotation_matrix(q[..., 3], q[..., 4], q[..., 5])
        self.Jd = angular_velocity_map(q[..., 3], q[..., 4])
        self.r_b = np.einsum("...jk,ik->...ij", self.R, geom.joint_local_m)
        self.B = P[..., None, :] + self.r_b
        rail = geom.rail_xy_m
        hx = self.B[..., 0] - rail[:, 0]
        hy = self.B[..., 1] - rail[:, 1]
        L = geom.link_length_m
        rad = L * L - hx * hx - hy * hy
        dz = np.sqrt(np.maximum(rad, 0.0))
        self.slider_m = self.B[..., 2] - dz
        refuse_pose(geom, q, self.slider_m, rad)
        self.d = np.stack([hx, hy, dz], axis=-1)
        self.n = self.d / L
        self.A = self.B - self.d
        self.r_pu = self.R @ geom.upu_local_m
        self.P_u = P + self.r_pu


def inverse_kinematics(geom: Geometry, q) -> np.ndarray:
    """Slider heights l_i [m], shape (..., 6), from |B_i - A_i| = L (Dou eq. 5).

    The slider sits below its platform joint: A_iz = B_iz - sqrt(L^2 - h_i^2) with h_i
    the horizontal distance from rail i to B_i. Raises InputError when a link cannot
    reach its rail (h_i >= L) or a slider leaves [slider_min_m, slider_max_m].
    """
    return PoseTerms(geom, q).slider_m


def slider_jacobian_from_terms(t: PoseTerms) -> np.ndarray:
    """Rows J_Ai (Dou eq. 6) from precomputed pose terms, shape (..., 6, 6).

    From d_i . (v_b - v_A) = 0 with v_A = (0, 0, l_dot_i) and
    v_b = v_d + omega_d x r_b = [I, -[r_b]x J_d] q_dot:
    l_dot_i = d_i^T [I, -[r_b]x J_d] q_dot / d_iz, so the z entry is 1 for every branch.
    """
    lin = t.d / t.d[..., 2:3]                                   # (...,6,3): d / d_z
    # angular part: lin . (-(r_b x J_d e_k)) = (r_b x lin) . (J_d e_k)
    rot = np.einsum("...ij,...jk->...ik", np.cross(t.r_b, lin), t.Jd)
    return np.concatenate([lin, rot], axis=-1)


def slider_jacobian(geom: Geometry, q) -> np.ndarray:
    """J_A (..., 6, 6): row i maps q_dot to the slider velocity l_dot_i (Dou eq. 6)."""
    return slider_jacobian_from_terms(PoseTerms(geom, q))
