"""The ``dsp`` node: force control of the redundant branch 6 (the DSP's role).

A thin shell (see ``pusupu_ros.controller_node``): per step it joins the
load cell (``/pusupu/load_cell``, force.z [N]) and the planner's distributed
setpoint of branch 6 (``/pusupu/force_setpoint``), runs the force controller
of this package (``pi``, ``fuzzy_pid`` or ``fofpid``) and publishes the torque
command of drive 6 [N m] on ``/pusupu/dsp/command``. With ``redundant: false``
(branch 6 disconnected) it commands zero torque. Its ``/pusupu/dsp/state`` carries
the setpoint it acted on as ``reference`` (after the PMAC -> DSP link's delay and
hold; the planner's undelayed one is ``/pusupu/force_setpoint``), so ``error`` is
the error the controller saw.

Run: ``python -m pusupu_force_ctrl.dsp_node --ros-args --params-file FILE``.
"""

from __future__ import annotations

from geometry_msgs.msg import WrenchStamped

from pusupu_common import contract
from pusupu_ros.controller_node import ControllerRoleNode
from pusupu_ros.node_base import main
from pusupu_common.validation import finite
from pusupu_msgs.msg import AxisCommand, ForceDistribution

from .dsp_params import GAIN_NAMES, SCHEMA, controller_overrides, refuse_change
from .factory import make_force_controller
from .role import DspRole, link_of

class DspNode(ControllerRoleNode):
    measurement_type = WrenchStamped
    measurement_topic = contract.TOPIC_LOAD_CELL
    setpoint_type = ForceDistribution
    setpoint_topic = contract.TOPIC_FORCE_SETPOINT
    command_topic = contract.TOPIC_DSP_COMMAND
    state_topic = contract.TOPIC_DSP_STATE
    mode = AxisCommand.MODE_TORQUE
    axis_names = [contract.FORCE_AXIS_NAME]

    def __init__(self, **kwargs):
        super().__init__("dsp", SCHEMA, **kwargs)

    def build(self, dt_s: float) -> str:
        name = self.param("controller")
        gains = controller_overrides(name, {n: self.param(n) for n in GAIN_NAMES})   # the declared gains
        link = link_of(self.param("link_delay_s"), self.param("setpoint_hold_periods"), dt_s, "dsp")
        report = link.report(dt_s)
        text = (f"PMAC -> DSP link: delay {link.delay_s:g} s applied as {link.delay_periods} control periods of "
                f"{dt_s * 1e3:g} ms = {report['delay_applied_s']:g} s (rounding {report['delay_rounding_s']:+.3g} s), "
                f"a new setpoint every {link.hold_periods} periods")
        if report["delay_rounding_s"]:
            self.get_logger().warning(text)
        else:
            self.get_logger().info(text)
        self.role = DspRole(make_force_controller(name, dt_s, overrides=gains), self.param("redundant"), link)
        return name

    # run-time gain changes: only the running controller's retunable gains, applied
    # bumplessly between two ticks (the others are read-only, see dsp_params)
    def check_parameter(self, name, value):
        return refuse_change(self.param("controller"), name, value) if name in GAIN_NAMES else None

    def on_parameters_changed(self, changed):
        gains = {n.partition(".")[2]: v for n, v in changed.items() if n in GAIN_NAMES}
        if gains and hasattr(self, "role"):
            self.role.controller.retune(gains)

    def measurement_from(self, values) -> float:
        return finite("load cell force [N]", values.wrench_force_z, "dsp")

    def setpoint_from(self, values) -> float:
        return finite("branch 6 force setpoint [N]", values.branch_force[contract.REDUNDANT_BRANCH],
                      "dsp")

    def compute(self, setpoint, measurement):
        torque = self.role.step(setpoint, measurement)
        # the reference the controller acted on (the link's), not the one sent for this tick
        return [float(torque)], [self.role.reference_N], [measurement], self.role.saturated


def run(args=None) -> int:
    return main(DspNode, args)


if __name__ == "__main__":
    raise SystemExit(run())
