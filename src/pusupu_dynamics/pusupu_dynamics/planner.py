"""The planner's core (the host PC's role): a trajectory turned into the
setpoints of every control step, computed ahead of the run (no ROS).

For each step k, at t_k = k dt: the pose q, the slider position and velocity
references of the six axes (inverse kinematics, Dou eqs. 5-6) and the
distributed branch-force setpoint (Kane inverse dynamics, Dou eq. 43, and a
distribution, Dou eqs. 44-49). Like a PMAC motion program's look-ahead buffer,
the whole table exists before the first tick, so the planner is never on the
critical path of the lockstep loop; the planner node streams rows of it.

After the trajectory ends the table holds its last pose at rest until
``duration_s``, so a scenario can watch the robot settle.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from pusupu_common.validation import InputError, one_of, positive

from .checks import PLANNER_METHODS
from .geometry import Geometry
from .inverse_dynamics import inverse_dynamics
from .trajectory import PoseTrajectory


@dataclass(frozen=True)
class SetpointTable:
    """Setpoints of every control step; rows are steps k = 0 .. n_steps - 1 (SI units)."""

    dt_s: float
    method: str
    t_s: np.ndarray                  # (n,)
    pose: np.ndarray                 # (n, 6) q
    pose_velocity: np.ndarray        # (n, 6) q'
    slider_position_m: np.ndarray    # (n, 6)
    slider_velocity_m_s: np.ndarray  # (n, 6)
    branch_force_N: np.ndarray       # (n, 6) distributed F_q1..F_q6
    constraint_torque_Nm: np.ndarray  # (n,) M_c
    generalized_force: np.ndarray    # (n, 6) F'
    condition_number: np.ndarray     # (n,)
    residual: np.ndarray             # (n,) |G tau - F'|

    @property
    def n_steps(self) -> int:
        return int(self.t_s.shape[0])


def check_twist(t_s: np.ndarray, q: np.ndarray, where: str = "planner") -> None:
    """Refuse a trajectory whose twist gamma moves: the UPU branch holds it."""
    twist = np.abs(q[:, 5] - q[0, 5])
    if twist.max() > 1e-9:
        k = int(np.argmax(twist))
        raise InputError(f"gamma at t = {t_s[k]:.4f} s", float(q[k, 5]),
                         f"the start value {q[0, 5]:.6g} rad: the UPU branch holds the twist gamma constant",
                         where)


def _planned_method(method: str, redundant: bool) -> str:
    """The distribution the planner uses: ``non_redundant`` when branch 6 is off."""
    method = one_of("distribution", method, PLANNER_METHODS, "planner")
    return method if redundant else "non_redundant"


def planned_steps(duration_s: float, dt_s: float) -> int:
    """Samples t_0 .. t_{n-1} of a plan over ``duration_s`` at period ``dt_s`` [s]
    (:func:`plan_setpoints`' table length)."""
    return int(np.floor(duration_s / dt_s + 1e-9)) + 1


def plan_setpoints(geometry: Geometry, trajectory: PoseTrajectory, dt_s: float,
                   duration_s: float | None = None, method: str = "wls",
                   redundant: bool = True) -> SetpointTable:
    """Sample ``trajectory`` every ``dt_s`` up to ``duration_s`` and solve each step.

    Args:
        method: the distribution of the force setpoints, one of ``PLANNER_METHODS``.
        redundant: False plans for the robot with branch 6 disconnected, which
            forces the ``non_redundant`` distribution (F_q6 = 0).
    Raises:
        InputError: bad arguments, or a trajectory that leaves the stroke, the
            reach of a link or the well-conditioned workspace (checked before
            any setpoint is produced).
    """
    dt = positive("control period dt_s", dt_s, "planner")
    method = _planned_method(method, redundant)
    end = trajectory.duration_s
    total = end if duration_s is None else positive("duration_s", duration_s, "planner")
    if total < end - 1e-12:
        raise InputError("duration_s", total, f">= the trajectory's duration {end:.6g} s", "planner")
    trajectory.check(geometry, dt)
    n = planned_steps(total, dt)
    t = np.arange(n) * dt
    q, qd, qdd = trajectory.sample(np.minimum(t, end))
    check_twist(t, q)
    hold = t > end
    qd = np.where(hold[:, None], 0.0, qd)
    qdd = np.where(hold[:, None], 0.0, qdd)
    res = inverse_dynamics(geometry, q, qd, qdd, methods=(method,), t_s=t)
    dist = res.distributions[method]
    return SetpointTable(
        dt_s=dt, method=method, t_s=t, pose=res.q, pose_velocity=res.qd,
        slider_position_m=res.slider_m, slider_velocity_m_s=res.slider_velocity_m_s,
        branch_force_N=np.asarray(dist.branch_force_N), constraint_torque_Nm=np.asarray(dist.constraint_torque_Nm),
        generalized_force=res.F_prime, condition_number=np.asarray(dist.condition_number),
        residual=np.asarray(dist.residual))


def initial_setpoint(geometry: Geometry, trajectory: PoseTrajectory, method: str = "wls",
                     redundant: bool = True) -> tuple[np.ndarray, float]:
    """The start pose q(0) and branch 6's setpoint F_q6(0): what the plant needs
    to start in equilibrium. Computed as one row of :func:`plan_setpoints`
    (same batch code path), so a graph run and an in-process run start alike."""
    method = _planned_method(method, redundant)
    q, qd, qdd = trajectory.sample(np.zeros(1))
    res = inverse_dynamics(geometry, q, qd, qdd, methods=(method,), t_s=np.zeros(1))
    return res.q[0].copy(), float(np.asarray(res.distributions[method].branch_force_N)[0, 5])
