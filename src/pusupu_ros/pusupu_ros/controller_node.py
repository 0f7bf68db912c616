"""The shell shared by the two controller roles, ``pmac`` and ``dsp`` (ROS module).

A controller role joins, per step k, the plant's measurement and the
planner's setpoint stamped t_k (whichever arrives first waits for the other),
computes its command with its numerical core, and publishes an
``AxisCommand`` stamped t_k and a ``ControllerState`` with its internals. A
measurement with NaN/Inf is refused at this boundary (ERROR on
``/diagnostics``, no command: the plant's watchdog then stops the run).

A subclass provides the topics and three small functions; it holds no model
logic of its own.

CPU: the inputs are taken as serialized bytes and their numbers read in place, by
field name, in the layout their lockstep publisher gives them (``lockstep.TOPICS``;
any other layout is refused as a fault, never decoded by a silent slow path), and the
outputs are published as bytes
patched into a serialized template (``lockstep.CdrTemplate``, the same bytes rclpy
would send): ~15 us less per message than rclpy's Python message conversion.
"""

from __future__ import annotations

from typing import Any, Sequence

from pusupu_msgs.msg import AxisCommand, ControllerState, RecordBlock

from pusupu_common import contract
from pusupu_ros import cdr, qos
from pusupu_ros import lockstep as ls
from pusupu_ros.matching import wait_for_readers
from pusupu_common.config import set_config_dir
from pusupu_ros.node_base import LifecycleState, ManagedNode, TransitionCallbackReturn
from pusupu_common.realtime import apply_priority, freeze_heap
from pusupu_common.timebase import control_period_ns
from pusupu_common.validation import InputError


class RoleFault(Exception):
    """Raised by :meth:`ControllerRoleNode.compute` for a fatal condition of the role
    (e.g. a following error beyond the fatal limit): the node sends no further
    command, reports the reason as ERROR on /diagnostics and the run stops."""


class ControllerRoleNode(ls.CountedDiagnostics, ManagedNode):
    """Lockstep controller shell. Subclasses set the class attributes and implement
    :meth:`build`, :meth:`measurement_from`, :meth:`setpoint_from` and :meth:`compute`."""

    measurement_type: Any
    measurement_topic: str
    setpoint_type: Any
    setpoint_topic: str
    command_topic: str
    state_topic: str
    mode: int
    axis_names: Sequence[str]
    clock_from_steps = True      # sim time = the stamp t_k of the step it computes

    def __init__(self, node_name: str, schema, **kwargs):
        super().__init__(node_name, schema.spec(), **kwargs)     # the role's params.Schema
        self._active = False
        self._fault = None

    # -- subclass interface
    def build(self, dt_s: float) -> str:
        """Create the numerical core from the parameters; return its name."""
        raise NotImplementedError

    def measurement_from(self, values):
        """The core's measurement from the measurement topic's fields (a named tuple of
        ``lockstep.TOPICS``' fields of that topic: ``values.position``...), checked."""
        raise NotImplementedError

    def setpoint_from(self, values):
        """The core's setpoint from the setpoint topic's fields (named, as above), checked."""
        raise NotImplementedError

    def compute(self, setpoint, measurement) -> tuple[list[float], list[float], list[float], bool]:
        """(command, reference, measured, saturated) for one step."""
        raise NotImplementedError

    def tamper(self, step: int, command: list[float]) -> list[float]:
        """Test hook (fault injection); the identity unless a subclass overrides it."""
        return command

    # -- lifecycle
    def on_configure(self, state: LifecycleState) -> TransitionCallbackReturn:
        try:
            set_config_dir(self.param("config_dir"))
            self.dt_ns = control_period_ns(self.param("control_rate_hz"))
            self.controller_name = self.build(self.dt_ns * 1e-9)
        except InputError as exc:
            self.get_logger().error(str(exc))
            self.diagnose("ERROR", f"configuration refused: {exc}")
            return TransitionCallbackReturn.FAILURE
        self._setpoints: dict[int, bytes] = {}    # step -> its setpoint's bytes, decoded when computed
        self._waiting = None                      # (step, measurement) whose setpoint is not in yet
        self._state_every = int(self.param("state_every_n_steps"))
        self.pub_cmd = self.create_publisher(AxisCommand, self.command_topic, qos.DATA_QOS)
        self.pub_state = self.create_publisher(ControllerState, self.state_topic, qos.DATA_QOS)
        self._rec = cdr.RecordBuffer(self.get_name(), self.create_publisher(RecordBlock, contract.TOPIC_RECORD,
                                                                           qos.RECORD_QOS),
                                    self.param("record_block_steps"))
        scheduling, warning = apply_priority(int(self.param("realtime_priority")))
        if warning:
            self.get_logger().warning(warning)
        # inputs in the publisher's fast layout (lockstep.TOPICS), read by field name; any
        # other layout is a LayoutError (a fault), never a silent slow path
        self._inputs = {
            "measurement": (self.measurement_topic, cdr.template_of(self.measurement_topic), self.measurement_from),
            "setpoint": (self.setpoint_topic, cdr.template_of(self.setpoint_topic), self.setpoint_from),
        }
        self.create_subscription(self.measurement_type, self.measurement_topic,
                                 self._on_measurement, qos.DATA_QOS, raw=True)
        # the setpoints come in the planner's blocks (lockstep.TOPIC_SETPOINTS), each step's
        # message inside, in the same bytes a per-step topic would carry
        self.create_subscription(RecordBlock, contract.TOPIC_SETPOINTS, self._on_setpoints, qos.RECORD_QOS, raw=True)
        self._tpl_cmd = cdr.template_of(self.command_topic)
        self._tpl_state = cdr.template_of(self.state_topic, controller=self.controller_name)
        self.diagnose("OK", contract.STATUS_CONFIGURED, {"controller": self.controller_name, contract.KEY_SCHEDULING: scheduling})
        return TransitionCallbackReturn.SUCCESS

    def on_activate(self, state: LifecycleState) -> TransitionCallbackReturn:
        wait_for_readers(self, {self.command_topic: self.pub_cmd, contract.TOPIC_RECORD: self._rec.publisher})
        freeze_heap()                # no full collection of the loaded heap mid-run (realtime.freeze_heap)
        self._active = True
        return super().on_activate(state)

    def on_deactivate(self, state: LifecycleState) -> TransitionCallbackReturn:
        self._active = False
        self._rec.flush_and_wait()
        self.diagnose("ERROR" if self._fault else "OK", self._fault or "deactivated", with_counts=True)
        return super().on_deactivate(state)

    def on_exit(self) -> None:
        rec = getattr(self, "_rec", None)
        if rec is not None and len(rec):
            rec.flush_and_wait()

    # -- lockstep
    # The setpoints arrive ahead of their steps, in the planner's blocks (a look-ahead of up
    # to hundreds of steps at once). A block is only filed by step here (its log times are
    # the steps' stamps t_k); a setpoint is decoded and checked when its step is computed.
    # Decoding whole blocks on arrival cost ~200 us of Python per block, which in real time
    # pushed commands past their deadline whenever a burst of blocks came in mid-tick.
    def _on_setpoints(self, data: bytes) -> None:
        if not self._active or self._fault:
            return
        try:
            _, msgs = cdr.decode_record_block(data)
            mine, dt_ns, filed = self.setpoint_topic, self.dt_ns, self._setpoints
            for topic, t_ns, payload in msgs:
                if topic == mine:
                    filed[ls.step_of_ns(t_ns, dt_ns)] = payload
        except InputError as exc:
            return self._refuse(f"input refused: {exc}")
        waiting = self._waiting
        if waiting is not None and waiting[0] in filed:
            self._waiting = None
            self._compute_step(*waiting)

    def _refuse(self, reason: str) -> None:
        self._fault = reason
        self.exit_code = 3
        self.get_logger().error(reason)
        self._rec.flush()            # what was published up to the fault, for the bag
        self.diagnose("ERROR", reason)

    def _on_measurement(self, data: bytes) -> None:
        if not self._active or self._fault:
            return
        try:
            topic, tpl, read = self._inputs["measurement"]
            values = cdr.decode_strict(tpl, topic, data)
            step = ls.step_of_ns(values.header_stamp_sec * 1_000_000_000 + values.header_stamp_nanosec, self.dt_ns)
            measurement = read(values)
        except InputError as exc:
            return self._refuse(f"input refused: {exc}")
        if step in self._setpoints:
            self._compute_step(step, measurement)
        else:                        # its setpoint is not in yet: the block that brings it computes it
            self._waiting = (step, measurement)

    def _compute_step(self, step: int, measurement) -> None:
        ns = step * self.dt_ns
        try:
            topic, tpl, read = self._inputs["setpoint"]
            values = cdr.decode_strict(tpl, topic, self._setpoints.pop(step))
            stamp_ns = values.header_stamp_sec * 1_000_000_000 + values.header_stamp_nanosec
            if stamp_ns != ns:
                raise InputError(f"{topic} stamp [ns]", stamp_ns, f"its setpoint block's log time {ns}")
            command, reference, measured, saturated = self.compute(read(values), measurement)
            command = self.tamper(step, command)
        except (InputError, RoleFault) as exc:
            return self._refuse(str(exc) if isinstance(exc, RoleFault) else f"input refused: {exc}")
        sec, nsec = divmod(ns, 1_000_000_000)
        # compute gives one value per axis, the templates' layout
        rec = self._rec
        data = self._tpl_cmd.encode(sec, nsec, step, self.mode, command)
        self.pub_cmd.publish(data)
        self.set_sim_time_ns(ns)              # after the command: the plant waits for that, not for this
        rec.add(self.command_topic, data, ns)
        self.count(self.command_topic)
        if step % self._state_every == 0:     # steps run 0, 1, 2, ...: internals every n-th
            error = [r - m for r, m in zip(reference, measured)]
            data = self._tpl_state.encode(sec, nsec, step, reference, measured, error, command, bool(saturated))
            self.pub_state.publish(data)
            rec.add(self.state_topic, data, ns)
            self.count(self.state_topic)
        if (step + 1) % rec.block_steps == 0:
            rec.flush()
