"""The ``pmac`` node: position control of axes 1-5 (the Delta Tau PMAC's role).

A thin shell (see ``pusupu_ros.controller_node``): per step it joins the
encoder readings (``/pusupu/joint_states``, positions of axes 1-5 [m]) and the
planner's slider references (``/pusupu/slider_reference``), runs the position
controller of this package (``three_loop`` or ``imc``) and publishes the speed
commands [rad/s] on ``/pusupu/pmac/command``.

Run: ``python -m pusupu_position_ctrl.pmac_node --ros-args --params-file FILE``.
"""

from __future__ import annotations

import time
from math import isfinite

import numpy as np
from sensor_msgs.msg import JointState

from pusupu_common import contract
from pusupu_ros.controller_node import ControllerRoleNode, RoleFault
from pusupu_ros.node_base import main
from pusupu_common.validation import finite_array
from pusupu_dynamics.checks import REDUNDANT_BRANCH
from pusupu_msgs.msg import AxisCommand

from . import make_position_controller
from .following_error import FollowingErrorLimits, FollowingErrorMonitor
from .pmac_params import GAIN_NAMES, LIMIT_NAMES, SCHEMA, controller_overrides
from .role import PmacRole

N_AXES = REDUNDANT_BRANCH       # axes 1-5: the branches before the redundant one (one numbering)


class PmacNode(ControllerRoleNode):
    measurement_type = JointState
    measurement_topic = contract.TOPIC_JOINT_STATES
    setpoint_type = JointState
    setpoint_topic = contract.TOPIC_SLIDER_REFERENCE
    command_topic = contract.TOPIC_PMAC_COMMAND
    state_topic = contract.TOPIC_PMAC_STATE
    mode = AxisCommand.MODE_SPEED
    axis_names = contract.POSITION_AXIS_NAMES

    def __init__(self, **kwargs):
        super().__init__("pmac", SCHEMA, **kwargs)

    def build(self, dt_s: float) -> str:
        name = self.param("controller")
        gains = controller_overrides(name, {n: self.param(n) for n in GAIN_NAMES})   # the declared gains
        limits = FollowingErrorLimits.from_params({n: self.param(n) for n in LIMIT_NAMES})
        self.role = PmacRole(make_position_controller(name, dt_s, n_axes=N_AXES, overrides=gains),
                             FollowingErrorMonitor(limits))
        self._warned = False
        self._nan_step = int(self.param("inject_nan_at_step"))
        self._stall_step = int(self.param("inject_stall_at_step"))
        return name

    # the common case checked with math.isfinite on the tuple (~3 us), the helper only to
    # raise its InputError (~15 us per call through numpy)
    def measurement_from(self, values) -> np.ndarray:
        v = values.position[:N_AXES]
        if not all(map(isfinite, v)):
            finite_array("encoder positions [m]", np.asarray(v), (N_AXES,), "pmac")
        return np.array(v)

    def setpoint_from(self, values) -> np.ndarray:
        v = values.position[:N_AXES]
        if not all(map(isfinite, v)):
            finite_array("slider references [m]", np.asarray(v), (N_AXES,), "pmac")
        return np.array(v)

    def tamper(self, step, command):
        if step == self._nan_step:
            command = [float("nan")] + list(command[1:])
        if step == self._stall_step:
            time.sleep(0.2)
        return command

    def compute(self, setpoint, measurement):
        tick = self.role.step(setpoint, measurement)
        status = tick.status
        if tick.speed_rad_s is None:
            raise RoleFault(status.message)
        if status.level == "WARN" and not self._warned:
            self._warned = True
            self.diagnose("WARN", status.message, {"axis": status.axis, "error_m": status.error_m})
        return tick.speed_rad_s.tolist(), setpoint.tolist(), measurement.tolist(), tick.saturated


def run(args=None) -> int:
    return main(PmacNode, args)


if __name__ == "__main__":
    raise SystemExit(run())
