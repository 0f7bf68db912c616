"""Following-error limits of the position axes, as a PMAC applies them (no ROS).

Each axis has a warning limit and a fatal limit on |reference - encoder|
(a PMAC's Ixx12 and Ixx11). Beyond the warning limit the axis is reported;
beyond the fatal limit the PMAC zeroes its output, disables the amplifier and
aborts the motion: here :meth:`FollowingErrorMonitor.check` says FATAL and the
caller stops the run (the engine and the pmac node both do). The limits are parameters
of the pmac node (``following_error.warning_m``, ``following_error.fatal_m``), with
their defaults in its schema (``schema/pmac.yaml``).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from pusupu_common.validation import InputError, finite_array, positive

from . import kernels
from .pmac_params import following_error_limits

LEVELS = ("OK", "WARN", "FATAL")


@dataclass(frozen=True)
class FollowingErrorLimits:
    warning_m: float
    fatal_m: float

    def __post_init__(self):
        object.__setattr__(self, "warning_m", positive("following_error.warning_m", self.warning_m))
        object.__setattr__(self, "fatal_m", positive("following_error.fatal_m", self.fatal_m))
        if self.fatal_m < self.warning_m:
            raise InputError("following_error.fatal_m", self.fatal_m, f">= warning_m = {self.warning_m}")

    @classmethod
    def default(cls) -> "FollowingErrorLimits":
        """The pmac schema's defaults."""
        return cls(**following_error_limits({}))

    @classmethod
    def from_params(cls, values) -> "FollowingErrorLimits":
        """From a pmac node's parameter values by full name (missing ones: the defaults)."""
        return cls(**following_error_limits(values))


@dataclass(frozen=True)
class FollowingErrorStatus:
    level: str            # OK, WARN or FATAL
    axis: int             # 1-based axis with the largest error (0 when OK)
    error_m: float        # that axis's following error, reference - encoder [m]

    @property
    def message(self) -> str:
        if self.level == "OK":
            return "following errors within limits"
        kind = "fatal" if self.level == "FATAL" else "warning"
        return f"axis {self.axis} following error {self.error_m * 1e3:.3f} mm beyond the {kind} limit"


STATUS_OK = FollowingErrorStatus("OK", 0, 0.0)   # immutable: every tick within the limits returns it


class FollowingErrorMonitor:
    """Checks every tick; remembers the worst level seen."""

    def __init__(self, limits: FollowingErrorLimits | None = None):
        self.limits = limits or FollowingErrorLimits.default()
        self.worst = STATUS_OK

    def check(self, ref_m, meas_m) -> FollowingErrorStatus:
        ref, meas = np.asarray(ref_m, dtype=float), np.asarray(meas_m, dtype=float)
        k = -1
        # fast path (every tick): same shapes and finite errors, so both inputs are finite
        if ref.shape == meas.shape and ref.ndim == 1 and ref.size:
            k, e = kernels.largest_abs_difference(ref, meas)
        if k < 0:
            err = finite_array("reference [m]", ref_m) - finite_array("encoder [m]", meas_m)
            k = int(np.argmax(np.abs(err)))
            e = float(err[k])
        if abs(e) <= self.limits.warning_m:
            return STATUS_OK
        status = FollowingErrorStatus("FATAL" if abs(e) > self.limits.fatal_m else "WARN", k + 1, e)
        if LEVELS.index(status.level) > LEVELS.index(self.worst.level):
            self.worst = status
        return status
