"""The plant simulator node: drives, mechanism and sensors; owns ``/clock``.

A thin shell over :class:`pusupu_plant_sim.plant.Plant`. Lockstep mode
(default, docs/design.md §3.2): on activation it publishes ``/clock`` and the measurement
of step 0; whenever the PMAC command and the DSP command of the current step k
have both arrived it integrates to t_k+1 and publishes ``/clock`` and the
measurement of step k+1. A command that does not arrive within
``command_timeout_s`` of wall time is a fault (ERROR on ``/diagnostics``,
drives stopped), never a silent hold. A command with NaN/Inf or of the wrong
size is rejected at this boundary, reported and recorded, and stops the run.

Real-time mode (``realtime: true``): a wall-clock timer steps the plant every
period with the newest commands; a period whose commands have not arrived is
a deadline miss (the last command is held, for at most ``command_timeout_s``);
misses and the tick jitter are reported on ``/diagnostics``.

Run: ``python -m pusupu_plant_sim.plant_node --ros-args --params-file FILE``.
"""

from __future__ import annotations

import time
from typing import NamedTuple

import numpy as np
from geometry_msgs.msg import PoseStamped, WrenchStamped
from rclpy.clock import Clock, ClockType
from rclpy.serialization import deserialize_message
from rosgraph_msgs.msg import Clock as ClockMsg
from sensor_msgs.msg import JointState

from pusupu_common import lockstep as ls
from pusupu_common.config import set_config_dir
from pusupu_common.node_base import LifecycleState, ManagedNode, TransitionCallbackReturn, main
from pusupu_common.timebase import control_period_ns
from pusupu_common.validation import InputError
from pusupu_dynamics.kinematics import orientation_quaternion
from pusupu_msgs.msg import AxisCommand

from .plant_params import SCHEMA
from .scenario_spec import plant_from_scenario_file


class _Command(NamedTuple):
    """What the plant uses of an AxisCommand."""
    stamp_ns: int
    step: int
    mode: int
    command: tuple


class PlantNode(ls.CountedDiagnostics, ManagedNode):
    clock_from_steps = True      # it publishes /clock: its own clock follows what it publishes

    def __init__(self, **kwargs):
        super().__init__("plant", SCHEMA.spec(), **kwargs)
        self.plant = None
        self._joiner = ls.StepJoiner(("pmac", "dsp"))
        self._active = False
        self._fault = None
        self._done = False

    # -- lifecycle ------------------------------------------------------------------
    def on_configure(self, state: LifecycleState) -> TransitionCallbackReturn:
        try:
            set_config_dir(self.param("config_dir"))
            self.dt_ns = control_period_ns(self.param("control_rate_hz"))
            noise = self.param("load_cell_noise_std_N")
            limit = self.param("branch_force_limit_N")
            self.plant, _, _ = plant_from_scenario_file(self.param("scenario_file"), self.dt_ns * 1e-9,
                                                        noise if noise >= 0 else None,
                                                        limit if limit > 0 else None)
        except InputError as exc:
            self.get_logger().error(str(exc))
            self.diagnose("ERROR", f"configuration refused: {exc}")
            return TransitionCallbackReturn.FAILURE
        self.n_steps = int(self.param("n_steps"))
        self.pub_clock = self.create_publisher(ClockMsg, ls.TOPIC_CLOCK, ls.CLOCK_QOS)
        self.pub_joint = self.create_publisher(JointState, ls.TOPIC_JOINT_STATES, ls.DATA_QOS)
        self.pub_cell = self.create_publisher(WrenchStamped, ls.TOPIC_LOAD_CELL, ls.DATA_QOS)
        self.pub_pose = self.create_publisher(PoseStamped, ls.TOPIC_PLATFORM_POSE, ls.DATA_QOS)
        # commands taken as bytes, their numbers read in place when they have the layout
        # the controllers give them (else deserialized): lockstep.CdrTemplate
        self._tpl_cmd = {role: ls.CdrTemplate(ls.layout_of(topic), [*ls.STAMP_FIELDS, "step", "mode", "command"])
                         for role, topic in (("pmac", ls.TOPIC_PMAC_COMMAND), ("dsp", ls.TOPIC_DSP_COMMAND))}
        self.create_subscription(AxisCommand, ls.TOPIC_PMAC_COMMAND, lambda d: self._on_command("pmac", d),
                                 ls.DATA_QOS, raw=True)
        self.create_subscription(AxisCommand, ls.TOPIC_DSP_COMMAND, lambda d: self._on_command("dsp", d),
                                 ls.DATA_QOS, raw=True)
        wall = Clock(clock_type=ClockType.STEADY_TIME)
        self.create_timer(0.05, self._watchdog, clock=wall)
        self.create_timer(float(self.param("status_period_s")), self._status, clock=wall)
        # serialized once, numbers patched per step (lockstep.CdrTemplate: the same bytes)
        self._tpl_clock = ls.CdrTemplate(ClockMsg(), ["clock.sec", "clock.nanosec"])
        self._tpl_joint = ls.CdrTemplate(ls.layout_of(ls.TOPIC_JOINT_STATES),
                                         [*ls.STAMP_FIELDS, "position", "velocity", "effort"])
        self._tpl_cell = ls.CdrTemplate(ls.layout_of(ls.TOPIC_LOAD_CELL), [*ls.STAMP_FIELDS, "wrench.force.z"])
        self._tpl_pose = ls.CdrTemplate(ls.layout_of(ls.TOPIC_PLATFORM_POSE), [
                                                     *ls.STAMP_FIELDS, "pose.position.x", "pose.position.y",
                                                     "pose.position.z", "pose.orientation.x", "pose.orientation.y",
                                                     "pose.orientation.z", "pose.orientation.w"])
        self._realtime = bool(self.param("realtime"))
        self._misses = 0
        self._jitter_s: list[float] = []
        self.diagnose("OK", "configured", {"substeps": self.plant.n_substeps, "n_steps": self.n_steps})
        return TransitionCallbackReturn.SUCCESS

    def on_activate(self, state: LifecycleState) -> TransitionCallbackReturn:
        self._active = True
        self._waiting_since = time.monotonic()
        self._publish_measurement()
        if self._realtime:
            self._latest: dict[str, _Command] = {}
            self._next_tick = time.monotonic()
            self.create_timer(self.dt_ns * 1e-9, self._realtime_tick, clock=Clock(clock_type=ClockType.STEADY_TIME))
        return super().on_activate(state)

    def on_deactivate(self, state: LifecycleState) -> TransitionCallbackReturn:
        self._status(final=True)
        self._active = False
        return super().on_deactivate(state)

    def check_parameter(self, name, value):
        if name == "load_cell_noise_std_N" and value < 0 and self.plant is not None:
            return "a running plant takes a noise level >= 0 [N]"
        return None

    def on_parameters_changed(self, changed):
        if "load_cell_noise_std_N" in changed and self.plant is not None:
            self.plant.set_load_cell_noise(changed["load_cell_noise_std_N"])

    # -- lockstep -------------------------------------------------------------------
    def _publish_measurement(self) -> None:
        m = self.plant.measure()
        ns = m.step * self.dt_ns
        sec, nsec = divmod(ns, 1_000_000_000)
        self.set_sim_time_ns(ns)
        # the controllers' inputs first (the critical path: plant -> pmac/dsp -> plant),
        # then /clock and the pose, which only the planner and the recorder take and
        # which go out while pmac and dsp compute
        self.pub_joint.publish(self._tpl_joint.encode(sec, nsec, m.encoder_position_m.tolist(),
                                                      m.encoder_velocity_m_s.tolist(), m.branch_force_N.tolist()))
        self.count(ls.TOPIC_JOINT_STATES)
        self.pub_cell.publish(self._tpl_cell.encode(sec, nsec, float(m.load_cell_N)))
        self.count(ls.TOPIC_LOAD_CELL)
        self.pub_clock.publish(self._tpl_clock.encode(sec, nsec))
        self.count(ls.TOPIC_CLOCK)
        q = m.pose
        o = orientation_quaternion(float(q[3]), float(q[4]), float(q[5]))
        self.pub_pose.publish(self._tpl_pose.encode(sec, nsec, float(q[0]), float(q[1]), float(q[2]), *o))
        self.count(ls.TOPIC_PLATFORM_POSE)
        overload = self.plant.overload(m)
        if overload is not None:      # published and recorded, then the drives stop
            return self._raise_fault(overload)
        if m.step >= self.n_steps - 1:
            self._done = True
            self.diagnose("OK", "run complete", {"steps": self.n_steps}, with_counts=True)

    def _on_command(self, role: str, data: bytes) -> None:
        if not self._active or self._fault or self._done:
            return
        v = self._tpl_cmd[role].decode(data)
        if v is None:                    # not the controllers' layout: the ordinary way
            m = deserialize_message(data, AxisCommand)
            msg = _Command(ls.stamp_ns(m.header.stamp), m.step, m.mode, tuple(m.command))
        else:
            msg = _Command(v[0] * 1_000_000_000 + v[1], v[2], v[3], v[4])
        if self._realtime:
            self._latest[role] = msg
            return
        k = self.plant.step_index
        try:
            step = ls.step_of_ns(msg.stamp_ns, self.dt_ns)
        except InputError as exc:
            return self._raise_fault(f"{role} command refused: {exc}")
        if step != k or msg.step != k:
            return self._raise_fault(f"{role} command for step {msg.step} (stamp step {step}) arrived at step {k}")
        pair = self._joiner.put(role, k, msg)
        if pair is not None:
            self._apply(pair["pmac"], pair["dsp"])

    def _apply(self, pmac: "_Command", dsp: "_Command") -> None:
        try:
            if pmac.mode != AxisCommand.MODE_SPEED or dsp.mode != AxisCommand.MODE_TORQUE:
                raise InputError("command modes (pmac, dsp)", (pmac.mode, dsp.mode),
                                 f"({AxisCommand.MODE_SPEED} speed, {AxisCommand.MODE_TORQUE} torque)")
            if len(dsp.command) != 1:
                raise InputError("dsp command length", len(dsp.command), "1 (axis 6)")
            self.plant.step(np.asarray(pmac.command, dtype=float), float(dsp.command[0]))
        except InputError as exc:
            return self._raise_fault(f"command rejected at the plant: {exc}")
        self._waiting_since = time.monotonic()
        self._publish_measurement()

    def _raise_fault(self, reason: str) -> None:
        self._fault = reason
        self.exit_code = 3
        self.get_logger().error(reason)
        # A fault stops the drives where they are: nothing more is integrated.
        self.diagnose("ERROR", reason, {"step": self.plant.step_index, "t_s": self.plant.t_s})

    def _watchdog(self) -> None:
        if not self._active or self._fault or self._done or self._realtime:
            return
        waited = time.monotonic() - self._waiting_since
        if waited > self.param("command_timeout_s"):
            missing = self._joiner.missing(self.plant.step_index)
            self._raise_fault(f"command timeout: no {' and '.join(missing)} command for step "
                              f"{self.plant.step_index} within {self.param('command_timeout_s')} s")

    # -- real time ------------------------------------------------------------------
    def _realtime_tick(self) -> None:
        if not self._active or self._fault or self._done:
            return
        now = time.monotonic()
        self._jitter_s.append(now - self._next_tick)
        self._next_tick += self.dt_ns * 1e-9
        k = self.plant.step_index
        fresh = all(r in self._latest and self._latest[r].step == k for r in ("pmac", "dsp"))
        if not fresh:
            self._misses += 1
            if now - self._waiting_since > self.param("command_timeout_s"):
                return self._raise_fault(f"command timeout in real time at step {k}")
            if not all(r in self._latest for r in ("pmac", "dsp")):
                return
        else:
            self._waiting_since = now
        self._apply(self._latest["pmac"], self._latest["dsp"])

    def _status(self, final: bool = False) -> None:
        """Periodic (while active) and final (on deactivate) status with the counts."""
        if self.plant is None or not self._active:
            return
        values = {"step": self.plant.step_index, "t_s": f"{self.plant.t_s:.6f}"}
        if self._realtime and self._jitter_s:
            jit = np.abs(np.array(self._jitter_s))
            values.update({"deadline_misses": self._misses, "jitter_median_us": f"{np.median(jit) * 1e6:.1f}",
                           "jitter_p99_us": f"{np.percentile(jit, 99) * 1e6:.1f}"})
        if self._fault:
            self.diagnose("ERROR", self._fault, values, with_counts=True)
        else:
            self.diagnose("OK", ("deactivated" if final else "running") + (", run complete" if self._done else ""),
                          values, with_counts=True)


def run(args=None) -> int:
    return main(PlantNode, args)


if __name__ == "__main__":
    raise SystemExit(run())
