"""Trajectory samples -> F', G and the force distributions (the one entry point).

Used by the ``pusupu dou`` job and by the planner node: ::

    res = inverse_dynamics(geom, q, qd, qdd)                 # batch (..., 6)
    res.F_prime, res.G, res.distributions["wls"].branch_force_N
    res = run_trajectory(geom, DouCircle(geom), dt_s=0.001)   # samples a trajectory first
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from pusupu_common.validation import InputError

from .distribution import METHODS, Distribution, Distributor, condition_numbers
from .geometry import Geometry
from .kane import BodyMotion, PartialVelocities, _check_state, _generalized_force, force_matrix_from_jacobian
from .kinematics import PoseTerms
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


def _distributors(methods) -> list[Distributor]:
    out = []
    for m in methods:
        if isinstance(m, Distributor):
            out.append(m)
        elif m in METHODS:
            out.append(METHODS[m]())
        else:
            raise InputError("distribution method", m, "one of " + ", ".join(repr(k) for k in METHODS)
                             + " or a Distributor instance")
    return out


def inverse_dynamics(geom: Geometry, q, qd, qdd, external_wrench=None, methods=DEFAULT_METHODS,
                     t_s=None) -> InverseDynamicsResult:
    """F' = M q_ddot + h, G and every requested distribution for a batch of samples."""
    q, qd, qdd = _check_state(q, qd, qdd)
    dists = _distributors(methods)
    terms = PoseTerms(geom, q)
    pv = PartialVelocities(geom, terms)
    motion = BodyMotion(pv, qd, qdd)
    F = _generalized_force(geom, pv, motion, external_wrench)
    G = force_matrix_from_jacobian(pv.J_A)
    out = {}
    cond_full = condition_numbers(G) if any(d.uses_full_G for d in dists) else None
    for d in dists:
        out[d.method] = d._distribute(G, F, cond=cond_full if d.uses_full_G else None)
    return InverseDynamicsResult(t_s=t_s, q=q, qd=qd, qdd=qdd, slider_m=terms.slider_m,
                                 slider_velocity_m_s=motion.ld,
                                 F_prime=F, G=G, distributions=out)


def run_trajectory(geom: Geometry, trajectory: PoseTrajectory, dt_s: float = 0.001, external_wrench=None,
                   methods=DEFAULT_METHODS) -> InverseDynamicsResult:
    """Check the trajectory (stroke, reach, conditioning), sample it every dt_s and solve."""
    trajectory.check(geom, dt_s)
    t = trajectory.times(dt_s)
    q, qd, qdd = trajectory.sample(t)
    return inverse_dynamics(geom, q, qd, qdd, external_wrench=external_wrench, methods=methods, t_s=t)
