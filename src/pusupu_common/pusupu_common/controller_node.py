"""The shell shared by the two controller roles, ``pmac`` and ``dsp`` (ROS module).

A controller role joins, per step k, the plant's measurement and the
planner's setpoint stamped t_k (whichever arrives first waits for the other),
computes its command with its numerical core, and publishes an
``AxisCommand`` stamped t_k and a ``ControllerState`` with its internals. A
measurement with NaN/Inf is refused at this boundary (ERROR on
``/diagnostics``, no command: the plant's watchdog then stops the run).

A subclass provides the topics and three small functions; it holds no model
logic of its own.
"""

from __future__ import annotations

from typing import Any, Sequence

from pusupu_msgs.msg import AxisCommand, ControllerState

from . import lockstep as ls
from .node_base import LifecycleState, ManagedNode, TransitionCallbackReturn
from .timebase import control_period_ns
from .validation import InputError


# Parameters every controller role has (merged into each role's spec).
STATE_PARAMETERS = {
    "state_every_n_steps": {"default": 1, "description": "publish the ControllerState topic every n-th "
                            "step (1: every step; commands are always published every step)",
                            "range": (1, 1_000_000), "read_only": True},
}


class ControllerRoleNode(ls.CountedDiagnostics, ManagedNode):
    """Lockstep controller shell. Subclasses set the class attributes and implement
    :meth:`build`, :meth:`measurement_of`, :meth:`setpoint_of` and :meth:`compute`."""

    measurement_type: Any
    measurement_topic: str
    setpoint_type: Any
    setpoint_topic: str
    command_topic: str
    state_topic: str
    mode: int
    axis_names: Sequence[str]
    clock_from_steps = True      # sim time = the stamp t_k of the step it computes

    def __init__(self, node_name: str, parameters: dict, **kwargs):
        super().__init__(node_name, parameters, **kwargs)
        self.published: dict[str, int] = {}
        self._active = False
        self._fault = None

    # -- subclass interface
    def build(self, dt_s: float) -> str:
        """Create the numerical core from the parameters; return its name."""
        raise NotImplementedError

    def measurement_of(self, msg):
        raise NotImplementedError

    def setpoint_of(self, msg):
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
            self.dt_ns = control_period_ns(self.param("control_rate_hz"))
            self.controller_name = self.build(self.dt_ns * 1e-9)
        except InputError as exc:
            self.get_logger().error(str(exc))
            self.diagnose("ERROR", f"configuration refused: {exc}")
            return TransitionCallbackReturn.FAILURE
        self._joiner = ls.StepJoiner(("measurement", "setpoint"))
        self._state_every = int(self.param("state_every_n_steps"))
        self._k_state = self._state_every - 1      # step 0 is always published
        self.pub_cmd = self.create_publisher(AxisCommand, self.command_topic, ls.DATA_QOS)
        self.pub_state = self.create_publisher(ControllerState, self.state_topic, ls.DATA_QOS)
        self.create_subscription(self.measurement_type, self.measurement_topic,
                                 lambda m: self._on_input("measurement", m), ls.DATA_QOS)
        self.create_subscription(self.setpoint_type, self.setpoint_topic,
                                 lambda m: self._on_input("setpoint", m), ls.DATA_QOS)
        self._cmd = AxisCommand(mode=self.mode, axis_names=list(self.axis_names))
        self._state = ControllerState(controller=self.controller_name, axis_names=list(self.axis_names))
        self.diagnose("OK", "configured", {"controller": self.controller_name})
        return TransitionCallbackReturn.SUCCESS

    def on_activate(self, state: LifecycleState) -> TransitionCallbackReturn:
        self._active = True
        return super().on_activate(state)

    def on_deactivate(self, state: LifecycleState) -> TransitionCallbackReturn:
        self._active = False
        self.diagnose("ERROR" if self._fault else "OK", self._fault or "deactivated", with_counts=True)
        return super().on_deactivate(state)

    # -- lockstep
    def _on_input(self, source: str, msg) -> None:
        if not self._active or self._fault:
            return
        try:
            step = ls.step_of(msg.header.stamp, self.dt_ns)
            both = self._joiner.put(source, step, msg)
            if both is None:
                return
            command, reference, measured, saturated = self.compute(self.setpoint_of(both["setpoint"]),
                                                                   self.measurement_of(both["measurement"]))
            command = self.tamper(step, command)
        except InputError as exc:
            self._fault = f"input refused: {exc}"
            self.exit_code = 3
            self.get_logger().error(self._fault)
            self.diagnose("ERROR", self._fault)
            return
        self.set_sim_time_ns(step * self.dt_ns)
        stamp = ls.stamp_of(step, self.dt_ns)
        cmd = self._cmd
        cmd.header.stamp = stamp
        cmd.step = step
        cmd.command = command
        self.pub_cmd.publish(cmd)
        self.count(self.command_topic)
        self._k_state += 1
        if self._k_state < self._state_every:
            return
        self._k_state = 0
        st = self._state
        st.header.stamp = stamp
        st.step = step
        st.reference = reference
        st.measured = measured
        st.error = [r - m for r, m in zip(reference, measured)]
        st.output = command
        st.saturated = bool(saturated)
        self.pub_state.publish(st)
        self.count(self.state_topic)
