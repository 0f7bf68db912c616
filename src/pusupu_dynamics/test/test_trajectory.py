import numpy as np

from pusupu_dynamics.kinematics import home_pose
from pusupu_dynamics.trajectory import CallableTrajectory, DouCircle, WaypointTrajectory


def _fd_consistent(traj, t, h=1e-6, tol=1e-6):
    # qd and qdd against central differences of q and qd (h = 1e-6 s; truncation ~h^2,
    # rounding ~1e-16/1e-6; tolerance 1e-6 in m/s and m/s^2).
    q, qd, qdd = traj.sample(t)
    qp, qdp, _ = traj.sample(t + h)
    qm, qdm, _ = traj.sample(t - h)
    assert np.allclose((qp - qm) / (2 * h), qd, atol=tol)
    assert np.allclose((qdp - qdm) / (2 * h), qdd, atol=tol)


def test_dou_circle(geom):
    c = DouCircle(geom)
    assert abs(c.cruise_speed_m_s - 0.1408) < 1e-4            # Dou 3.2 / docs/design.md §6.1: about 140.8 mm/s
    assert np.isclose(c.length_m / c.duration_s, 0.125)        # mean speed over the whole motion
    t = c.times(0.001)
    q, qd, qdd = c.sample(t)
    assert np.allclose(np.hypot(q[:, 0], q[:, 1]), 0.1, atol=1e-12)
    assert np.allclose(q[:, 2], geom.home_height_m) and np.all(q[:, 3:] == 0)
    assert np.allclose(qd[[0, -1]], 0.0, atol=1e-12) and np.allclose(q[0], q[-1], atol=1e-12)
    speed = np.hypot(qd[:, 0], qd[:, 1])
    assert np.isclose(speed.max(), c.cruise_speed_m_s)
    inner = t[(np.abs(t - c.ramp_s) > 1e-3) & (np.abs(t - (c.duration_s - c.ramp_s)) > 1e-3) & (t > 1e-3)
              & (t < c.duration_s - 1e-3)]
    _fd_consistent(c, inner)
    c.check(geom)


def test_waypoints_quintic(geom):
    h = home_pose(geom)
    poses = [h, h + [0.05, 0, 0.02, 0.05, 0, 0], h + [0, 0.05, -0.02, 0, -0.05, 0.03]]
    traj = WaypointTrajectory([0.0, 1.0, 2.5], poses)
    q, qd, qdd = traj.sample(np.array([0.0, 1.0, 2.5]))
    assert np.allclose(q, poses) and np.allclose(qd, 0) and np.allclose(qdd, 0)
    _fd_consistent(traj, np.linspace(0.01, 2.49, 50))
    traj.check(geom)


def test_callable_trajectory(geom):
    h = home_pose(geom)

    def fn(t):
        t = t[..., None]
        q = h + np.array([0.02, 0, 0, 0, 0, 0]) * np.sin(t)
        qd = np.array([0.02, 0, 0, 0, 0, 0]) * np.cos(t)
        qdd = -np.array([0.02, 0, 0, 0, 0, 0]) * np.sin(t)
        return q, qd, qdd

    traj = CallableTrajectory(fn, 3.0)
    _fd_consistent(traj, np.linspace(0.1, 2.9, 20))
    traj.check(geom)
