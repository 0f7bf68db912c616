"""Friction of each branch's linear guide (rail) and ball screw (no ROS).

Where it acts: the rail's carriage is bolted to the ball-screw nut, and the screw's
drag (preloaded nut, support bearings) acts on the screw; both move with the motor
shaft up to the stiff screw/nut/bearing part of the branch (about 1e8 N/m and more,
``mechanism.py``), while the weak part, the PUS link and its joints, lies beyond the
carriage, as does the branch-6 load cell. So both are reflected onto the motor shaft,
where the compiled sub-step integrates them stick-slip safe (``kernels.drive_substep``),
one degree of freedom per branch, and the load cell measures the force after them: the
force loop has to push through the friction, as on the rig.

Per branch, in the shaft's terms (r = lead / 2 pi [m/rad]):

    T_C = r F_C,rail + T_C,screw          Coulomb [N m]
    T_S = r F_S,rail + T_S,screw          breakaway [N m]
    b   = r^2 b_rail + b_screw            viscous [N m s/rad]
    omega_S = v_S / r                     Stribeck speed [rad/s], v_S at the nut [m/s]

    |T_f(omega)| = T_C + (T_S - T_C) exp(-(omega / omega_S)^2) + b |omega|   while sliding

Left out: the load-dependent part of the screw's friction (its efficiency, ~0.9) and of
the guide's (mu ~ 0.002-0.003 of the normal load): they need the branch's normal forces.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from pusupu_common.config import check_keys
from pusupu_common.validation import InputError, located, non_negative

N_BRANCHES = 6
KEYS = {"enabled", "rail", "screw", "stribeck_velocity_m_s"}
RAIL_KEYS = {"coulomb_N", "breakaway_N", "viscous_N_s_m"}
SCREW_KEYS = {"coulomb_Nm", "breakaway_Nm", "viscous_Nm_s_rad"}


def per_branch(quantity: str, value, where: str | None = None) -> tuple[float, ...]:
    """A number >= 0 for all six branches, or a list of six (branch 1..6)."""
    if isinstance(value, (list, tuple)):
        if len(value) != N_BRANCHES:
            raise InputError(quantity, value, "a number >= 0 or a list of six (branches 1-6)", where)
        return tuple(non_negative(f"{quantity}[{i}]", v, where) for i, v in enumerate(value))
    return (non_negative(quantity, value, where),) * N_BRANCHES


@dataclass(frozen=True)
class FrictionParams:
    """Rail + screw friction per branch (each a number or six); ``enabled`` false: none."""

    enabled: bool = False
    rail_coulomb_N: tuple = (0.0,) * N_BRANCHES
    rail_breakaway_N: tuple = (0.0,) * N_BRANCHES
    rail_viscous_N_s_m: tuple = (0.0,) * N_BRANCHES
    screw_coulomb_Nm: tuple = (0.0,) * N_BRANCHES
    screw_breakaway_Nm: tuple = (0.0,) * N_BRANCHES
    screw_viscous_Nm_s_rad: tuple = (0.0,) * N_BRANCHES
    stribeck_velocity_m_s: tuple = (0.0,) * N_BRANCHES

    def __post_init__(self):
        if not isinstance(self.enabled, bool):
            raise InputError("friction.enabled", self.enabled, "true or false")
        for name in ("rail_coulomb_N", "rail_breakaway_N", "rail_viscous_N_s_m", "screw_coulomb_Nm",
                     "screw_breakaway_Nm", "screw_viscous_Nm_s_rad", "stribeck_velocity_m_s"):
            key = "friction." + name.replace("rail_", "rail.").replace("screw_", "screw.")
            object.__setattr__(self, name, per_branch(key, getattr(self, name)))
        for part, c, s in (("rail", self.rail_coulomb_N, self.rail_breakaway_N),
                           ("screw", self.screw_coulomb_Nm, self.screw_breakaway_Nm)):
            for i in range(N_BRANCHES):
                if s[i] < c[i]:
                    unit = "N" if part == "rail" else "Nm"
                    raise InputError(f"friction.{part}.breakaway_{unit} (branch {i + 1})", s[i],
                                     f">= friction.{part}.coulomb_{unit} = {c[i]:g} (breakaway is the "
                                     "peak of the Stribeck curve)")

    @classmethod
    def from_dict(cls, data: dict, where: str) -> "FrictionParams":
        """From a mapping like the plant model's ``friction`` section (plant_params.model_config) (all keys required)."""
        check_keys(data, KEYS, where=f"{where}: friction")
        check_keys(data["rail"], RAIL_KEYS, where=f"{where}: friction.rail")
        check_keys(data["screw"], SCREW_KEYS, where=f"{where}: friction.screw")
        r, s = data["rail"], data["screw"]
        return located(where, lambda: cls(
            enabled=data["enabled"], rail_coulomb_N=r["coulomb_N"], rail_breakaway_N=r["breakaway_N"],
            rail_viscous_N_s_m=r["viscous_N_s_m"], screw_coulomb_Nm=s["coulomb_Nm"],
            screw_breakaway_Nm=s["breakaway_Nm"], screw_viscous_Nm_s_rad=s["viscous_Nm_s_rad"],
            stribeck_velocity_m_s=data["stribeck_velocity_m_s"]))

    def shaft_terms(self, lead_over_2pi) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """(T_C, T_S [N m], b [N m s/rad], omega_S [rad/s]) per branch on the motor shaft
        (all zero when not enabled)."""
        r = np.asarray(lead_over_2pi, dtype=float)
        if not self.enabled:
            z = np.zeros(N_BRANCHES)
            return z, z.copy(), z.copy(), z.copy()
        fc, fs, fb = (np.array(v) for v in (self.rail_coulomb_N, self.rail_breakaway_N, self.rail_viscous_N_s_m))
        tc, ts, tb = (np.array(v) for v in (self.screw_coulomb_Nm, self.screw_breakaway_Nm,
                                            self.screw_viscous_Nm_s_rad))
        vs = np.array(self.stribeck_velocity_m_s)
        return r * fc + tc, r * fs + ts, r * r * fb + tb, vs / r
