"""The trajectory/dynamics planner node (the host PC's role).

A thin shell over :func:`pusupu_dynamics.planner.plan_setpoints`: on configure
it plans the whole scenario (Kane inverse dynamics and force distribution for
every step, refusing bad trajectories before anything moves); once active it
streams the setpoints of each step k, stamped t_k, ahead of the plant by
``lookahead_steps`` (as a PMAC motion program's look-ahead buffer), following
``/clock``, in setpoint blocks on ``/pusupu/setpoints`` (pusupu_msgs/RecordBlock: the
serialized per-step messages of ``record_block_steps`` steps), in whole blocks, by
:func:`pusupu_dynamics.lookahead.stream_end`: the controllers have at least
``lookahead_steps`` - ``clock_every_n_steps`` + 1 steps of setpoints ahead, and a burst is
at most a block and a clock period (a block costs each process a fraction of what one
wake-up per message costs; refilling a whole look-ahead at once, 500 steps in real time,
came as bursts of ten blocks that made the controllers late): slider references on ``/pusupu/slider_reference``
(sensor_msgs/JointState: position [m], velocity [m/s]) and the distributed
branch forces on ``/pusupu/force_setpoint`` (pusupu_msgs/ForceDistribution).

Run: ``python -m pusupu_dynamics.planner_node --ros-args --params-file FILE``.
"""

from __future__ import annotations

from pathlib import Path

from rosgraph_msgs.msg import Clock as ClockMsg
from sensor_msgs.msg import JointState

from pusupu_common import contract
from pusupu_ros import cdr, qos
from pusupu_ros import lockstep as ls
from pusupu_ros.matching import wait_for_readers
from pusupu_common.config import read_yaml, set_config_dir
from pusupu_ros.node_base import LifecycleState, ManagedNode, TransitionCallbackReturn, main
from pusupu_common.timebase import control_period_ns
from pusupu_common.validation import InputError
from pusupu_msgs.msg import ForceDistribution, RecordBlock

from .lookahead import stream_end
from .planner import plan_setpoints
from .planner_params import SCHEMA
from .scenario_spec import geometry_from_spec, trajectory_from_spec

METHOD_CODES = {"wls": ForceDistribution.METHOD_WLS, "non_redundant": ForceDistribution.METHOD_NON_REDUNDANT,
                "minimax": ForceDistribution.METHOD_MINIMAX}

class PlannerNode(ls.CountedDiagnostics, ManagedNode):
    clock_from_steps = True      # its own /clock subscription sets its clock (no TimeSource one)
    spin_batch_s = 0.002         # it streams ahead: /clock taken in bursts (node_base)

    def progress(self) -> int:
        return self._clocks

    def __init__(self, **kwargs):
        super().__init__("planner", SCHEMA.spec(), **kwargs)
        self.table = None
        self._next = 0
        self._clocks = 0
        self._active = False
        self._lookahead = int(self.param("lookahead_steps"))

    def on_parameters_changed(self, changed):
        if "lookahead_steps" in changed:
            self._lookahead = int(changed["lookahead_steps"])

    def on_configure(self, state: LifecycleState) -> TransitionCallbackReturn:
        try:
            set_config_dir(self.param("config_dir"))
            path = Path(self.param("scenario_file"))
            data = read_yaml(path)
            geometry = geometry_from_spec(data["geometry"], path)
            trajectory = trajectory_from_spec(data["trajectory"], geometry, f"{path}: trajectory")
            self.dt_ns = control_period_ns(self.param("control_rate_hz"))
            self.table = plan_setpoints(geometry, trajectory, self.dt_ns * 1e-9, self.param("duration_s"),
                                        method=data["distribution"], redundant=data["redundant"])
        except (InputError, KeyError) as exc:
            self.get_logger().error(f"planning refused: {exc}")
            self.diagnose("ERROR", f"planning refused: {exc}")
            return TransitionCallbackReturn.FAILURE
        # /clock as bytes: only its stamp is used (lockstep.CdrTemplate reads it in place)
        # the per-step topics too, for observers (ros2 topic echo): no reader in the graph
        # takes them (a publish without a matched reader costs ~1 us)
        self.pub_ref = self.create_publisher(JointState, contract.TOPIC_SLIDER_REFERENCE, qos.DATA_QOS)
        self.pub_force = self.create_publisher(ForceDistribution, contract.TOPIC_FORCE_SETPOINT, qos.DATA_QOS)
        self._tpl_clock = cdr.template_of(contract.TOPIC_CLOCK)
        self.create_subscription(ClockMsg, contract.TOPIC_CLOCK, self._on_clock, qos.CLOCK_QOS, raw=True)
        # serialized once, numbers patched per step (lockstep.CdrTemplate: the same bytes)
        self._tpl_ref = cdr.template_of(contract.TOPIC_SLIDER_REFERENCE)
        self._tpl_force = cdr.template_of(contract.TOPIC_FORCE_SETPOINT)
        # the setpoints travel in blocks (one message per record_block_steps steps, each
        # step's JointState and ForceDistribution bytes inside): the controllers take one
        # delivery per block instead of one per step, and the recorder writes the per-step
        # messages from the same blocks
        self._rec = cdr.RecordBuffer("planner", self.create_publisher(RecordBlock, contract.TOPIC_SETPOINTS,
                                                                     qos.RECORD_QOS),
                                    self.param("record_block_steps"))
        self.diagnose("OK", "planned", {"steps": self.table.n_steps, "method": self.table.method,
                                         "max_condition_number": f"{self.table.condition_number.max():.2f}"})
        return TransitionCallbackReturn.SUCCESS

    def on_activate(self, state: LifecycleState) -> TransitionCallbackReturn:
        wait_for_readers(self, {contract.TOPIC_SETPOINTS: self._rec.publisher})
        self._active = True
        self._stream_until(stream_end(0, 0, self._lookahead, self._rec.block_steps))
        return super().on_activate(state)

    def on_deactivate(self, state: LifecycleState) -> TransitionCallbackReturn:
        self._active = False
        self._rec.flush_and_wait()
        self.diagnose("OK", "deactivated", with_counts=True)
        return super().on_deactivate(state)

    def on_exit(self) -> None:
        rec = getattr(self, "_rec", None)
        if rec is not None and len(rec):
            rec.flush_and_wait()

    def _on_clock(self, data: bytes) -> None:
        self._clocks += 1
        c = cdr.decode_strict(self._tpl_clock, contract.TOPIC_CLOCK, data)
        ns = c.clock_sec * 1_000_000_000 + c.clock_nanosec
        self.set_sim_time_ns(ns)
        if self._active:
            end = stream_end(ls.step_of_ns(ns, self.dt_ns), self._next, self._lookahead, self._rec.block_steps)
            if end is not None:
                self._stream_until(end)

    def _stream_until(self, last_step: int) -> None:
        t = self.table
        end = min(last_step, t.n_steps - 1)
        method = METHOD_CODES[t.method]
        rec = self._rec
        while self._next <= end:
            k = self._next
            ns = k * self.dt_ns
            sec, nsec = divmod(ns, 1_000_000_000)
            data = self._tpl_ref.encode(sec, nsec, t.slider_position_m[k].tolist(), t.slider_velocity_m_s[k].tolist())
            self.pub_ref.publish(data)
            rec.add(contract.TOPIC_SLIDER_REFERENCE, data, ns)
            data = self._tpl_force.encode(sec, nsec, k, method, t.branch_force_N[k].tolist(),
                                          float(t.constraint_torque_Nm[k]), t.generalized_force[k].tolist(),
                                          float(t.condition_number[k]), float(t.residual[k]))
            self.pub_force.publish(data)
            rec.add(contract.TOPIC_FORCE_SETPOINT, data, ns)
            self.count(contract.TOPIC_SLIDER_REFERENCE)
            self.count(contract.TOPIC_FORCE_SETPOINT)
            self._next += 1
            if self._next % rec.block_steps == 0 or self._next == t.n_steps:
                rec.flush()


def run(args=None) -> int:
    return main(PlannerNode, args)


if __name__ == "__main__":
    raise SystemExit(run())
