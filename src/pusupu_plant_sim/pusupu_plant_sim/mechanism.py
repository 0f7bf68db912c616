"""The mechanism side of the plant: forward dynamics of the 6PUS-UPU behind the
branch compliances (no ROS).

Each branch i has an axial compliance (ball screw, nut, bearings, load cell,
link) between the screw nut, which the drive moves to p_i, and the slider,
whose height s_i(q) the mechanism fixes. The branch force along the rail is

    F_i = k (p_i - s_i(q)) + c (p_i' - J_Ai q')          (positive: pushes up)

so branch forces, the load cell and the internal force of position loops that
fight each other are results of the simulation, not inputs. The mechanism obeys
the same Kane model, computed by the same compiled kernels, as the planner
(``pusupu_dynamics.fast``):

    M(q) q'' + h(q, q') = G(q) (F_1..F_6, M_c)              (Dou eq. 43)

The UPU branch holds the twist gamma (docs/design.md §4.1), so gamma stays at its
initial value, gamma' = gamma'' = 0, and the five free coordinates
f = (x, y, z, alpha, beta) follow M_ff q_f'' = (G F)_f - h_f; the gamma row
gives the constraint torque M_c.

Stiffness and damping (defaults: the plant schema's ``model.compliance.*``): a 32 mm ball screw
of about 1 m free length has an axial stiffness of about 1.3e8 N/m, a preloaded
nut about 5e8 N/m, the support bearings about 4e8 N/m and a compact load cell
1e8 to 5e8 N/m; the slender PUS link and its two joints are the weakest part,
a few 1e7 N/m. In series that is about 2e7 N/m. Damping is set for a damping
ratio of about 0.2 against a 30 kg effective mass (structural damping of
machine frames is 0.02-0.1; the extra damping stands in for the joints' losses;
the rails' and screws' friction acts on the motor shafts, ``friction.py``).

Time integration: within one control period the mass matrix, bias force, G
and the Jacobian rows are frozen at the period's start q_k (they change by far
less than 0.1 % over 1 ms at the speeds of the Dou circle), and the slider
heights inside the period are s_k + J_A(q_k) (q - q_k), with s_k the exact
inverse kinematics at q_k. The neglected second-order term is about
|d2s/dq2| |q' T|^2 / 2: at the Dou circle's 0.14 m/s and T = 1 ms, below
1e-7 m, i.e. below 2 N of spring force at the end of a period, and it does
not accumulate because every period starts from the exact kinematics.
Semi-implicit Euler on the mechanism, exact ZOH on the drives; the sub-step is
chosen from the stiffest mode (``omega_max * dt_sub <= omega_dt_max``) so the
explicit coupling is stable and accurate.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from pusupu_common.validation import InputError, finite_array, positive, non_negative
from pusupu_dynamics import fast
from pusupu_dynamics.checks import NON_REDUNDANT_COLUMNS, REDUNDANT_BRANCH
from pusupu_dynamics.geometry import Geometry

from . import kernels

FREE = np.arange(kernels.N_FREE)  # x, y, z, alpha, beta; gamma (5) is held by the UPU
GAMMA = kernels.GAMMA


@dataclass(frozen=True)
class ComplianceParams:
    """Axial branch compliance between screw nut and slider."""

    stiffness_N_m: float = 2.0e7
    damping_N_s_m: float = 1.0e4

    def __post_init__(self):
        # Store the checked floats: YAML 1.1 reads "2.0e7" as a string, which
        # float() accepts but arithmetic would not.
        object.__setattr__(self, "stiffness_N_m", positive("compliance.stiffness_N_m", self.stiffness_N_m))
        object.__setattr__(self, "damping_N_s_m", non_negative("compliance.damping_N_s_m", self.damping_N_s_m))


class MechanismSim:
    """State (q, q') of the mechanism, its frozen per-period matrices and the branch constants.

    All of it lives in one named record (``record``, of ``kernels.MECH_DTYPE``) that the
    compiled sub-steps take as one argument; the attributes ``q``, ``qd``, ``q_k``,
    ``s_k``, ``J``, ``M``, ``h``, ``G``, ``A_f``, ``b_f`` are views into it.

    Args:
        geometry: the robot (the same object the planner uses).
        compliance: branch stiffness and damping.
        q0: initial generalized coordinates (x, y, z [m], alpha, beta, gamma [rad]).
        lead_over_2pi: the six screws' lead / (2 pi) [m/rad].
        branch6_connected: False disconnects branch 6 (no stiffness, no damping).
    """

    def __init__(self, geometry: Geometry, compliance: ComplianceParams, q0: np.ndarray,
                 lead_over_2pi=None, branch6_connected: bool = True):
        self.geometry = geometry
        self.compliance = compliance
        self.record = np.zeros(1, kernels.MECH_DTYPE)
        r = self.record[0]
        for name in kernels.MECH_DTYPE.names:
            setattr(self, name, r[name])
        self.q[:] = finite_array("initial pose q0", q0, (6,))
        if lead_over_2pi is not None:
            self.lead_over_2pi[:] = lead_over_2pi
        self.stiffness[:] = compliance.stiffness_N_m
        self.damping[:] = compliance.damping_N_s_m
        if not branch6_connected:
            # Non-redundant reference: branch 6 carries no force at all.
            self.stiffness[REDUNDANT_BRANCH] = 0.0
            self.damping[REDUNDANT_BRANCH] = 0.0
        self._geo = geometry.record
        self._freeze()

    # -- per control period -------------------------------------------------
    def _freeze(self) -> None:
        """Evaluate the configuration-dependent matrices at the current state: one
        compiled call (``kernels.freeze``, the planner's kernels from
        ``pusupu_dynamics.fast``) gives s(q), J_A, M, h, G and the free dynamics."""
        self.check_reach(kernels.freeze(self._geo, self.record))

    def check_reach(self, reach_margin_m2: float) -> None:
        """Refuse the frozen state when freeze's reach margin says a link cannot reach its rail."""
        if not reach_margin_m2 > 0.0:
            # the checked solve says which branch and why
            z = np.zeros(6)
            fast.solve(self.geometry, self.q.copy(), z, z, methods=())
            raise InputError("mechanism pose q", self.q.tolist(), "a pose every link can reach")

    def begin_period(self) -> None:
        """Re-evaluate the frozen matrices at the current state (once per control period;
        ``Plant.step`` has the compiled period do it)."""
        self._freeze()

    def stiffest_mode_rad_s(self) -> float:
        """Highest natural frequency of the mechanism on its six springs (frozen matrices)."""
        k = self.compliance.stiffness_N_m
        J_f = self.J[:, FREE]
        K_ff = k * J_f.T @ J_f
        M_ff = self.M[np.ix_(FREE, FREE)]
        w2 = np.linalg.eigvals(np.linalg.solve(M_ff, K_ff)).real.max()
        # The nut side adds the reflected rotor inertia in series; the branch
        # mode with the slider alone is bounded by k / m_slider.
        w2 = max(w2, k / self.geometry.slider_mass_kg)
        return math.sqrt(w2)

    def static_branch_forces_N(self, redundant_force_6_N: float) -> np.ndarray:
        """Branch forces that hold the current pose at rest with F_6 given.

        Solves G (F, M_c) = h(q, 0) with F_6 fixed: the five remaining forces
        and M_c are then determined (branch 6 removed, G is 6 x 6).
        """
        G = self.G
        h = fast.plant_terms(self.geometry, self.q, np.zeros(6)).h   # h(q, 0): at rest
        rhs = h - G[:, REDUNDANT_BRANCH] * redundant_force_6_N
        sol = np.linalg.solve(G[:, NON_REDUNDANT_COLUMNS], rhs)
        forces = np.empty(6)
        forces[:REDUNDANT_BRANCH] = sol[:REDUNDANT_BRANCH]
        forces[REDUNDANT_BRANCH] = redundant_force_6_N
        return forces
