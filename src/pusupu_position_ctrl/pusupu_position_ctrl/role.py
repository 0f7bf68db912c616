"""The PMAC role's work for one control tick (no ROS): following-error supervision,
then the position controller. The pmac node and the in-process engine both call
:meth:`PmacRole.step`, so they apply the same rule in the same order.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from . import kernels
from .base import PositionController
from .following_error import FollowingErrorMonitor, FollowingErrorStatus


class PmacTick(NamedTuple):   # a named tuple: built every tick, several times cheaper than a dataclass
    """One tick's result. ``speed_rad_s`` is None when the following error is beyond the
    fatal limit: as a PMAC does, no further output, the motion is aborted."""

    status: FollowingErrorStatus
    speed_rad_s: np.ndarray | None    # (n_axes,) motor speed commands [rad/s]
    saturated: bool                   # a command at the speed limit


class PmacRole:
    """Position controller of axes 1-5 under following-error supervision."""

    def __init__(self, controller: PositionController, monitor: FollowingErrorMonitor | None = None):
        self.controller = controller
        self.monitor = monitor or FollowingErrorMonitor()

    def step(self, ref_m, meas_m) -> PmacTick:
        """Check reference minus encoder [m], then (unless fatal) the speed commands."""
        status = self.monitor.check(ref_m, meas_m)
        if status.level == "FATAL":
            return PmacTick(status, None, False)
        speed = self.controller.step(ref_m, meas_m)
        return PmacTick(status, speed, kernels.any_at_limit(speed, self.controller.speed_limit_rad_s))
