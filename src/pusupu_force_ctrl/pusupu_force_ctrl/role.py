"""The DSP role's work for one control tick (no ROS): branch 6's force loop, or zero
torque when the robot runs non-redundant (branch 6 disconnected). The dsp node and
the in-process engine both call :meth:`DspRole.step`.
"""

from __future__ import annotations

from .base import ForceController


class DspRole:
    """Force controller of branch 6; ``redundant=False`` commands zero torque."""

    def __init__(self, controller: ForceController, redundant: bool = True):
        self.controller = controller
        self.redundant = bool(redundant)

    def step(self, force_ref_N: float, force_meas_N: float) -> float:
        """Torque command [N m] from the branch-6 setpoint and the load cell [N]."""
        return self.controller.step(force_ref_N, force_meas_N) if self.redundant else 0.0

    @property
    def saturated(self) -> bool:
        return bool(self.controller.saturated)
