import numpy as np
import pytest

from pusupu_dynamics.kane import body_positions, body_velocities
from pusupu_dynamics.kinematics import (angular_velocity_map, home_pose, inverse_kinematics,
                                        orientation_quaternion, pose_from_position_quaternion,
                                        pose_position_quaternion, rotation_matrix, slider_jacobian)



def test_rotation_is_proper_and_composed_x_y_z():
    a, b, c = 0.3, -0.2, 0.5
    R = rotation_matrix(a, b, c)
    assert np.allclose(R @ R.T, np.eye(3), atol=1e-14) and np.isclose(np.linalg.det(R), 1.0)
    Rx = rotation_matrix(a, 0, 0)
    Ry = rotation_matrix(0, b, 0)
    Rz = rotation_matrix(0, 0, c)
    assert np.allclose(R, Rx @ Ry @ Rz, atol=1e-14)


def test_orientation_quaternion_is_the_rotation_matrix():
    # R(q) from the standard unit-quaternion formula must be Rx Ry Rz, on small and on
    # large angles (w < 0 before the sign flip), with w >= 0 and |q| = 1.
    rng = np.random.default_rng(7)
    for ang in [*rng.uniform(-0.6, 0.6, (20, 3)), *rng.uniform(-3.1, 3.1, (20, 3)), (0.0, 0.0, 0.0)]:
        x, y, z, w = orientation_quaternion(*ang)
        R = np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                      [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                      [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]])
        assert np.allclose(R, rotation_matrix(*ang), atol=1e-14)
        assert w >= 0.0 and abs(x * x + y * y + z * z + w * w - 1.0) < 1e-14


def test_pose_position_quaternion_is_position_then_quaternion():
    pose = np.array([0.01, -0.02, 0.30, 0.05, -0.04, 0.03])
    out = pose_position_quaternion(pose)
    assert out[:3] == (0.01, -0.02, 0.30) and out[3:] == orientation_quaternion(0.05, -0.04, 0.03)
    assert all(type(v) is float for v in out)          # what the CDR template packs


def test_pose_from_position_quaternion_inverts_it():
    """A recorded pose read back (position, quaternion -> x, y, z, alpha, beta, gamma) is
    the pose the plant had, to rounding: angles within |beta| < pi/2 (the workspace's
    are below 0.6 rad), either quaternion sign, a norm off by rounding."""
    rng = np.random.default_rng(3)
    poses = np.column_stack([rng.uniform(-0.05, 0.05, (200, 2)), rng.uniform(0.25, 0.35, 200),
                             rng.uniform(-3.1, 3.1, 200), rng.uniform(-1.5, 1.5, 200), rng.uniform(-3.1, 3.1, 200)])
    packed = np.array([pose_position_quaternion(p) for p in poses])
    back = pose_from_position_quaternion(packed[:, :3], packed[:, 3:])
    assert back.shape == (200, 6)
    np.testing.assert_array_equal(back[:, :3], poses[:, :3])
    np.testing.assert_allclose(back[:, 3:], poses[:, 3:], rtol=0, atol=1e-12)
    np.testing.assert_allclose(pose_from_position_quaternion(packed[:, :3], -packed[:, 3:] * (1 + 1e-15)),
                               back, rtol=0, atol=1e-12)


def test_angular_velocity_map_matches_rotation_derivative():
    # [omega]x = R_dot R^T with R_dot by central differences (h = 1e-6: truncation ~h^2 = 1e-12,
    # rounding ~1e-16 / 1e-6 = 1e-10; tolerance 1e-8).
    rng = np.random.default_rng(1)
    for _ in range(20):
        ang = rng.uniform(-0.6, 0.6, 3)
        rate = rng.uniform(-2, 2, 3)
        h = 1e-6
        Rp = rotation_matrix(*(ang + h * rate))
        Rm = rotation_matrix(*(ang - h * rate))
        W = (Rp - Rm) / (2 * h) @ rotation_matrix(*ang).T
        omega = np.array([W[2, 1], W[0, 2], W[1, 0]])
        assert np.allclose(omega, angular_velocity_map(ang[0], ang[1]) @ rate, atol=1e-8)


@pytest.mark.parametrize("form", ["production", "reference"])
def test_slider_jacobian_matches_finite_differences_of_ik(geom, states, production, form):
    # Central differences with h = 1e-6 of slider heights of order 0.1 m: truncation
    # ~h^2 * l''' ~ 1e-12, rounding ~1e-17 / 1e-6 = 1e-11; tolerance 1e-8 (dimensionless / m).
    # Both forms: the compiled kernels the planner and plant use, and the numpy reference.
    q, _, _ = states(geom, 50, seed=2)
    if form == "production":
        J, ik = production.slider_jacobian(q), production.inverse_kinematics
    else:
        J, ik = slider_jacobian(geom, q), lambda x: inverse_kinematics(geom, x)
    h = 1e-6
    for k in range(6):
        e = np.zeros(6)
        e[k] = h
        fd = (ik(q + e) - ik(q - e)) / (2 * h)
        assert np.allclose(J[..., :, k], fd, atol=1e-8), k
    assert np.allclose(J[..., :, 2], 1.0)   # the vertical row is 1 for every branch


def test_body_velocities_match_finite_differences_of_positions(geom, states):
    # Every body velocity used by Kane's method is the time derivative of its position
    # (central differences along q(t) = q + qd t, h = 1e-6; tolerance 1e-7 m/s).
    q, qd, _ = states(geom, 20, seed=3)
    v = body_velocities(geom, q, qd)
    h = 1e-6
    pp, pm = body_positions(geom, q + h * qd), body_positions(geom, q - h * qd)
    for name, key in (("platform", "platform_v"), ("slider", "slider_v"), ("link", "link_v"),
                      ("upu_base_link", "upu_base_link_v"), ("upu_platform_link", "upu_platform_link_v")):
        assert np.allclose((pp[name] - pm[name]) / (2 * h), v[key], atol=1e-7), name
    # link and UPU angular velocities: n_dot = w x n, s_dot = w x s (both w perpendicular to the axis)
    n_dot = (pp["n"] - pm["n"]) / (2 * h)
    assert np.allclose(n_dot, np.cross(v["link_w"], body_positions(geom, q)["n"]), atol=1e-7)
    s_dot = (pp["s"] - pm["s"]) / (2 * h)
    assert np.allclose(s_dot, np.cross(v["upu_w"], body_positions(geom, q)["s"]), atol=1e-7)


def test_home_pose_is_mid_stroke_and_symmetric(geom, production):
    l = production.inverse_kinematics(home_pose(geom))
    assert np.allclose(l, inverse_kinematics(geom, home_pose(geom)), atol=1e-15)
    assert np.allclose(l, l[0], atol=1e-12)
    assert geom.slider_min_m < l[0] < geom.slider_max_m


def test_vectorized_equals_per_sample(geom, states):
    q, _, _ = states(geom, 7, seed=4)
    J = slider_jacobian(geom, q.reshape(7, 1, 6))
    assert J.shape == (7, 1, 6, 6)
    for i in range(7):
        assert np.allclose(J[i, 0], slider_jacobian(geom, q[i]), atol=1e-15)
