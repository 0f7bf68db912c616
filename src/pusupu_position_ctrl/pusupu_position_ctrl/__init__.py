"""PMAC role: three-loop and 2-DOF IMC position control of axes 1-5, and the pmac node.

Numerical core (no ROS): ``make_position_controller(name, dt_s, n_axes=5, overrides=None)``
returns a controller with ``step(ref_m, meas_m) -> speed_cmd_rad_s`` and ``reset()``.
"""

from __future__ import annotations

from typing import Mapping

from pusupu_common.config import check_keys
from pusupu_common.validation import InputError, one_of

from .base import CONFIG_FILE, PositionController, shipped_config, speed_limit_rad_s
from .imc import Imc2Dof, ImcPid
from .three_loop import ThreeLoop

CONTROLLERS = {"three_loop": ThreeLoop, "imc": Imc2Dof, "imc_pid": ImcPid}

__all__ = ["make_position_controller", "PositionController", "ThreeLoop", "Imc2Dof", "ImcPid",
           "CONTROLLERS"]


def make_position_controller(name: str, dt_s: float, n_axes: int = 5,
                             overrides: Mapping | None = None) -> PositionController:
    """Build the named controller ("three_loop", "imc" or "imc_pid") from the shipped YAML.

    ``overrides`` replaces keys of the controller's section (unknown keys are errors).
    The output clamp is the drive's speed limit (the plant schema's drive.speed_limit_rad_s, :func:`speed_limit_rad_s`).
    """
    one_of("position controller", name, list(CONTROLLERS))
    cfg = shipped_config()
    check_keys(cfg, set(CONTROLLERS), where=CONFIG_FILE)
    section = dict(cfg[name])
    if overrides:
        if not isinstance(overrides, Mapping):
            raise InputError("overrides", overrides, "a mapping of parameter names to values")
        unknown = sorted(set(overrides) - set(section))
        if unknown:
            raise InputError(f"override {unknown[0]!r}", overrides[unknown[0]],
                             "one of " + ", ".join(sorted(section)), name)
        section.update(overrides)
    return CONTROLLERS[name].from_config(section, speed_limit_rad_s(), dt_s, n_axes,
                                         where=f"{CONFIG_FILE}: {name}")
