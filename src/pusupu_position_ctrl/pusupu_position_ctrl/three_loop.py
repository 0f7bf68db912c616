"""Three-loop baseline (Wen Fig. 3, Table II): P position loop over the drive's PI loops.

G_APR = K_P: ``omega_cmd [rad/s] = K_P [rad/s per mm] * 1000 * (x_ref - x_meas) [m]``,
clamped to +-speed_limit. The speed and current PIs live in the drive
(pusupu_plant_sim.drive, speed mode).

Interpretation of K_P = 15 against the paper's design rule (zeta = 1, cut-off 10 pi
rad/s): Fig. 3 applies K_s at the output, so the position loop compares slider
positions in mm and commands motor speed in rad/s; K_P = 15 (rad/s)/mm is a loop
gain K_P K_s = 23.9 1/s. Over the drive's speed loop (closed-loop poles -99 +- 68j
with Table II read as K (1 + 1/(T s)) and a torque-reference speed PI, see
the plant schema), the closed position loop has a dominant REAL pole at -28 rad/s and a
pair at -85 +- 71j: no overshoot, cut-off 0.9 * 10 pi rad/s. That is the reading
chosen; tests pin the pole locations.
"""

from __future__ import annotations

from typing import Mapping

import numpy as np

from pusupu_common.config import check_keys
from pusupu_common.validation import positive

from .base import PositionController

KEYS = frozenset({"kp_rad_s_per_mm"})


class ThreeLoop(PositionController):
    """P position loop of the three-loop scheme; stateless apart from nothing."""

    name = "three_loop"

    def __init__(self, dt_s: float, n_axes: int, kp_rad_s_per_mm: float, speed_limit_rad_s: float):
        super().__init__(dt_s, n_axes, speed_limit_rad_s)
        self.kp_rad_s_per_mm = positive("kp_rad_s_per_mm", kp_rad_s_per_mm, "ThreeLoop")
        self._kp_rad_s_per_m = 1000.0 * self.kp_rad_s_per_mm

    @classmethod
    def from_config(cls, section: Mapping, speed_limit_rad_s: float, dt_s: float, n_axes: int,
                    where: str) -> "ThreeLoop":
        check_keys(section, KEYS, where=where)
        return cls(dt_s, n_axes, section["kp_rad_s_per_mm"], speed_limit_rad_s)

    def reset(self) -> None:
        """No state to reset (a P controller)."""

    def step(self, ref_m, meas_m) -> np.ndarray:
        ref, meas = self._inputs(ref_m, meas_m)
        u = self._kp_rad_s_per_m * (ref - meas)
        return np.clip(u, -self.speed_limit_rad_s, self.speed_limit_rad_s)
