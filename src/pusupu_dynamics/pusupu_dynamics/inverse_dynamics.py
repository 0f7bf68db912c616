"""Trajectory samples -> F', G and the force distributions: the production entry point.

Used by the ``pusupu dou`` job, the planner and the calibration; the numbers come from
the compiled kernels (``fast.solve``), the same code the plant uses for M, h and G: ::

    res = inverse_dynamics(geom, q, qd, qdd)                 # batch (..., 6)
    res.F_prime, res.G, res.distributions["wls"].branch_force_N
    res = run_trajectory(geom, DouCircle(geom), dt_s=0.001)   # samples a trajectory first
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from . import fast
from .distribution import Distribution

if TYPE_CHECKING:
    from .geometry import Geometry
    from .trajectory import PoseTrajectory

DEFAULT_METHODS = ("non_redundant", "wls", "minimax")


@dataclass(frozen=True)
class InverseDynamicsResult:
    """t_s (...) or None; q, qd, qdd, F_prime (..., 6); G (..., 6, 7); slider_m, slider_velocity_m_s (..., 6);
    distributions: method name -> Distribution."""

    t_s: np.ndarray | None
    q: np.ndarray
    qd: np.ndarray
    qdd: np.ndarray
    slider_m: np.ndarray
    slider_velocity_m_s: np.ndarray
    F_prime: np.ndarray
    G: np.ndarray
    distributions: dict[str, Distribution]


def inverse_dynamics(geom: Geometry, q, qd, qdd, external_wrench=None, methods=DEFAULT_METHODS,
                     t_s=None, force_limits_N=None) -> InverseDynamicsResult:
    """F' = M q_ddot + h, G and every requested distribution ("non_redundant", "wls",
    "minimax"; ``force_limits_N`` for minimax) for a batch of samples (..., 6)."""
    methods = tuple(methods)
    sol = fast.solve(geom, q, qd, qdd, methods=methods, external_wrench=external_wrench,
                     force_limits_N=force_limits_N)
    out = {m: Distribution.of(sol.tau[m], m, sol.condition_number[m], sol.residual[m]) for m in methods}
    return InverseDynamicsResult(t_s=t_s, q=np.asarray(q, dtype=float), qd=np.asarray(qd, dtype=float),
                                 qdd=np.asarray(qdd, dtype=float), slider_m=sol.slider_m,
                                 slider_velocity_m_s=sol.slider_velocity_m_s, F_prime=sol.F_prime, G=sol.G,
                                 distributions=out)


def run_trajectory(geom: Geometry, trajectory: PoseTrajectory, dt_s: float = 0.001, external_wrench=None,
                   methods=DEFAULT_METHODS) -> InverseDynamicsResult:
    """Check the trajectory (stroke, reach, conditioning), sample it every dt_s and solve."""
    trajectory.check(geom, dt_s)
    t = trajectory.times(dt_s)
    q, qd, qdd = trajectory.sample(t)
    return inverse_dynamics(geom, q, qd, qdd, external_wrench=external_wrench, methods=methods, t_s=t)
