"""The plant simulator node: drives, mechanism and sensors; owns ``/clock``.

A thin shell over :class:`pusupu_plant_sim.plant.Plant`. Lockstep mode
(default, docs/design.md §3.2): on activation it publishes ``/clock`` and the measurement
of step 0; whenever the PMAC command and the DSP command of the current step k
have both arrived it integrates to t_k+1 and publishes ``/clock`` and the
measurement of step k+1. A command that does not arrive within
``command_timeout_s`` of wall time is a fault (ERROR on ``/diagnostics``,
drives stopped), never a silent hold. A command with NaN/Inf or of the wrong
size is rejected at this boundary, reported and recorded, and stops the run.

Real-time mode (``realtime: true``): a servo loop on absolute wall-clock tick
times (:meth:`PlantNode.run_loop`); a command not in by its tick's deadline is
late: the last one is held and counted, and ``max_consecutive_late`` late ticks
in a row stop the run with a named watchdog fault. Lateness per tick against its
own deadline and the accumulated lag are reported separately on ``/diagnostics``
(``pusupu_common.realtime.TickTiming``; in lockstep, where nothing is late, the steps
and each one's round trip instead).

Every message published is also appended to the plant's record block, which goes
to the recorder on ``/pusupu/record`` (``lockstep.RecordBuffer``).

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
from std_msgs.msg import Int64

from pusupu_common import contract
from pusupu_ros import cdr, qos
from pusupu_ros import lockstep as ls
from pusupu_ros.matching import wait_for_readers
from pusupu_common.config import set_config_dir
from pusupu_common.realtime import LockstepGate, TickTiming, apply_priority, freeze_heap
from pusupu_ros.node_base import LifecycleState, ManagedNode, TransitionCallbackReturn, main
from pusupu_common.timebase import control_period_ns
from pusupu_common.validation import InputError
from pusupu_dynamics.kinematics import pose_position_quaternion
from pusupu_msgs.msg import AxisCommand, RecordBlock

from .plant_params import SCHEMA
from .scenario_spec import plant_from_scenario_file


#: what the real-time watchdog's fault tells the user to do (docs/guide/realtime.md)
WATCHDOG_ADVICE = ("; the machine did not give the chain its CPU in time: run it under SCHED_FIFO "
                   "(--chain-priority, default 50 in real time; as root or with CAP_SYS_NICE or an rtprio "
                   "limit, else the summary's scheduling says 'refused'), stop other jobs and observers "
                   "(ros2 topic echo/hz at full rate), or run lockstep instead (no --realtime; --rate 1.0 "
                   "to watch it at real-time speed)")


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
        self._rt_running = self._status_due = False     # the real-time loop runs / a status waits for it
        self._held_pair = None       # lockstep: both commands of the current step, held by the gate
        self._clip_warned = False    # the load cell's beyond-range warning is logged once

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
        self.pub_clock = self.create_publisher(ClockMsg, contract.TOPIC_CLOCK, qos.CLOCK_QOS)
        self.pub_joint = self.create_publisher(JointState, contract.TOPIC_JOINT_STATES, qos.DATA_QOS)
        self.pub_cell = self.create_publisher(WrenchStamped, contract.TOPIC_LOAD_CELL, qos.DATA_QOS)
        self.pub_pose = self.create_publisher(PoseStamped, contract.TOPIC_PLATFORM_POSE, qos.DATA_QOS)
        self._rec = cdr.RecordBuffer("plant", self.create_publisher(RecordBlock, contract.TOPIC_RECORD, qos.RECORD_QOS),
                                    self.param("record_block_steps"))
        self._clock_every = int(self.param("clock_every_n_steps"))
        # commands taken as bytes, their numbers read in place when they have the layout
        # the controllers give them (else deserialized): lockstep.CdrTemplate
        self._tpl_cmd = {role: cdr.template_of(topic)
                         for role, topic in (("pmac", contract.TOPIC_PMAC_COMMAND), ("dsp", contract.TOPIC_DSP_COMMAND))}
        self.create_subscription(AxisCommand, contract.TOPIC_PMAC_COMMAND, lambda d: self._on_command("pmac", d),
                                 qos.DATA_QOS, raw=True)
        self.create_subscription(AxisCommand, contract.TOPIC_DSP_COMMAND, lambda d: self._on_command("dsp", d),
                                 qos.DATA_QOS, raw=True)
        wall = Clock(clock_type=ClockType.STEADY_TIME)
        self.create_timer(0.05, self._watchdog, clock=wall)
        self.create_timer(float(self.param("status_period_s")), self._status_timer, clock=wall)
        # serialized once, numbers patched per step (lockstep.CdrTemplate: the same bytes)
        self._tpl_clock = cdr.template_of(contract.TOPIC_CLOCK)
        self._tpl_joint = cdr.template_of(contract.TOPIC_JOINT_STATES)
        self._tpl_cell = cdr.template_of(contract.TOPIC_LOAD_CELL)
        self._tpl_pose = cdr.template_of(contract.TOPIC_PLATFORM_POSE)
        self._realtime = bool(self.param("realtime"))
        self._tick_start = 0.0
        self._timing = TickTiming(self.dt_ns * 1e-9, float(self.param("deadline_fraction")), self._realtime)
        self._max_late = int(self.param("max_consecutive_late"))
        # lockstep pacing (--rate) and the orchestrator's pause / resume / step
        self._gate = LockstepGate(self.dt_ns * 1e-9, float(self.param("lockstep_rate")))
        self.create_subscription(Int64, contract.TOPIC_RUN_CONTROL, self._on_run_control, qos.RUN_CONTROL_QOS)
        scheduling, warning = apply_priority(int(self.param("realtime_priority")))
        if warning:
            self.get_logger().warning(warning)
        self.diagnose("OK", contract.STATUS_CONFIGURED, {contract.KEY_SUBSTEPS: self.plant.n_substeps, "n_steps": self.n_steps,
                                                 contract.KEY_SCHEDULING: scheduling,
                                                 contract.KEY_LOAD_CELL_NOISE: self.plant.load_cell.params.noise_std_N})
        return TransitionCallbackReturn.SUCCESS

    def on_activate(self, state: LifecycleState) -> TransitionCallbackReturn:
        wait_for_readers(self, {contract.TOPIC_JOINT_STATES: self.pub_joint, contract.TOPIC_LOAD_CELL: self.pub_cell,
                               contract.TOPIC_CLOCK: self.pub_clock, contract.TOPIC_RECORD: self._rec.publisher})
        freeze_heap()                # no full collection of the loaded heap mid-run (realtime.freeze_heap)
        self._active = True
        self._waiting_since = time.monotonic()
        if self._realtime:           # the first tick is published by run_loop (node_base.main)
            self._latest: dict[str, _Command] = {}
            self._rt_pending = True
        else:
            self._timing.start(self._waiting_since)
            self._gate.start(0, self._waiting_since)
            self._publish_measurement()
        return super().on_activate(state)

    def on_deactivate(self, state: LifecycleState) -> TransitionCallbackReturn:
        self._rec.flush_and_wait()
        self._status(final=True)
        self._active = False
        return super().on_deactivate(state)

    def on_exit(self) -> None:
        self._rec_flush_on_exit()

    def _rec_flush_on_exit(self) -> None:
        rec = getattr(self, "_rec", None)
        if rec is not None and len(rec):
            rec.flush_and_wait()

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
        # the controllers' inputs first (the critical path: plant -> pmac/dsp -> plant),
        # then /clock and the pose, which only the planner and the recorder take and
        # which go out while pmac and dsp compute
        rec = self._rec
        data = self._tpl_joint.encode(sec, nsec, m.encoder_position_m.tolist(), m.encoder_velocity_m_s.tolist(),
                                      m.branch_force_N.tolist())
        self.pub_joint.publish(data)
        self._timing.published(m.step, self._tick_start if self._realtime else time.monotonic())
        rec.add(contract.TOPIC_JOINT_STATES, data, ns)
        self.count(contract.TOPIC_JOINT_STATES)
        data = self._tpl_cell.encode(sec, nsec, float(m.load_cell_N))
        self.pub_cell.publish(data)
        rec.add(contract.TOPIC_LOAD_CELL, data, ns)
        self.count(contract.TOPIC_LOAD_CELL)
        self.set_sim_time_ns(ns)         # after the controllers' inputs are out
        last = m.step >= self.n_steps - 1
        if m.step % self._clock_every == 0 or last:
            data = self._tpl_clock.encode(sec, nsec)
            self.pub_clock.publish(data)
            rec.add(contract.TOPIC_CLOCK, data, ns)
            self.count(contract.TOPIC_CLOCK)
        data = self._tpl_pose.encode(sec, nsec, *pose_position_quaternion(m.pose))
        self.pub_pose.publish(data)
        rec.add(contract.TOPIC_PLATFORM_POSE, data, ns)
        self.count(contract.TOPIC_PLATFORM_POSE)
        overload = self.plant.overload(m)
        if overload is not None:      # published and recorded, then the drives stop
            return self._raise_fault(overload)
        if last:
            self._done = True
            rec.flush()
            self.diagnose("OK", contract.STATUS_RUN_COMPLETE, {"steps": self.n_steps}, with_counts=True)
        elif (m.step + 1) % rec.block_steps == 0:
            rec.flush()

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
            return self._on_realtime_command(role, msg)
        k = self.plant.step_index
        try:
            step = ls.step_of_ns(msg.stamp_ns, self.dt_ns)
        except InputError as exc:
            return self._raise_fault(f"{role} command refused: {exc}")
        if step != k or msg.step != k:
            return self._raise_fault(f"{role} command for step {msg.step} (stamp step {step}) arrived at step {k}")
        pair = self._joiner.put(role, k, msg)
        if pair is not None:
            now = time.monotonic()
            self._timing.answered(k, now)
            release_at = self._gate.release_at(k)      # once: this is every step's path
            if release_at is None or release_at > now:
                self._held_pair = pair   # paced or paused: run_loop releases it (node_base.main)
                return
            self._release(pair)

    def _release(self, pair) -> None:
        """Integrate the current step with ``pair`` (the gate let it go)."""
        if self._gate.released():
            self._apply(pair["pmac"], pair["dsp"])
            if not (self._fault or self._done):
                self._report_pause()     # the last granted step: held again at the next one
            return
        self._apply(pair["pmac"], pair["dsp"])

    def _on_run_control(self, msg) -> None:
        """The orchestrator's pause (RUN_PAUSE), resume (RUN_RESUME) or step (N > 0: N more
        steps while paused), lockstep only (in real time the servo loop runs on wall-clock
        ticks and the orchestrator refuses these)."""
        if self._realtime or self.plant is None or self._fault or self._done:
            return
        value, k, now = int(msg.data), self.plant.step_index, time.monotonic()
        if value == contract.RUN_PAUSE:
            if not self._gate.paused:
                self._gate.pause()
                self._report_pause()
        elif value == contract.RUN_RESUME:
            if self._gate.paused:
                self._gate.resume(k, now)
                self._waiting_since = now
                self.diagnose("OK", contract.STATUS_RESUMED, {contract.KEY_STEP: k, contract.KEY_T_S: f"{self.plant.t_s:.6f}",
                                                        contract.KEY_PAUSED: "false"})
        elif value > 0:
            self._gate.grant(value, k, now)

    def _report_pause(self) -> None:
        """A status as the plant starts holding at its current step (by a pause, or after
        the last step a step request granted)."""
        self.diagnose("OK", contract.STATUS_PAUSED, {contract.KEY_STEP: self.plant.step_index,
                                               contract.KEY_T_S: f"{self.plant.t_s:.6f}", contract.KEY_PAUSED: "true"})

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
        if not getattr(self, "_defer_publish", False):
            self._publish_measurement()

    def _raise_fault(self, reason: str, cause: str | None = None) -> None:
        """Stop with an ERROR status naming ``reason``; ``cause`` (a lockstep FAULT_*
        constant) goes with it under ``lockstep.KEY_FAULT`` for the orchestrator."""
        self._fault = reason
        self.exit_code = 3
        self.get_logger().error(reason)
        self._rec.flush()                # what was published up to the fault, for the bag
        # A fault stops the drives where they are: nothing more is integrated. The status
        # has the timing and the counts so far (the orchestrator's summary reads them).
        self.diagnose("ERROR", reason, {contract.KEY_STEP: self.plant.step_index, contract.KEY_T_S: self.plant.t_s,
                                        **({contract.KEY_FAULT: cause} if cause else {}),
                                        **self._timing.summary()}, with_counts=True)

    def _watchdog(self) -> None:
        if not self._active or self._fault or self._done or self._realtime:
            return
        if self._held_pair is not None:       # both commands are in: the gate holds them
            self._waiting_since = time.monotonic()
            return
        waited = time.monotonic() - self._waiting_since
        if waited > self.param("command_timeout_s"):
            missing = self._joiner.missing(self.plant.step_index)
            self._raise_fault(f"command timeout: no {' and '.join(missing)} command for step "
                              f"{self.plant.step_index} within {self.param('command_timeout_s')} s",
                              contract.FAULT_COMMAND_TIMEOUT)

    # -- real time ------------------------------------------------------------------
    # A PMAC-like servo loop (docs/design.md §3.6): tick k starts at the absolute wall time
    # T_k = T_0 + k dt (not an accumulating timer) with measurement k; the commands of
    # step k are due at D_k = T_k + deadline_fraction * dt. Both in by then: step k is
    # integrated with them. One late: the last command of that role is held and the
    # tick counted late; max_consecutive_late late ticks in a row of one role stop the
    # run with a watchdog fault naming the node, the step, the sim time and how late.
    def loop_pending(self) -> bool:
        return (getattr(self, "_rt_pending", False) or self._held_pair is not None) and self._active

    def run_loop(self, spin_once, running) -> None:
        """The real-time loop, or in lockstep the wait of a held step (:meth:`_hold_loop`);
        run by node_base.main between executor calls (it spins the executor itself while
        it waits, so commands, the run control and services are served)."""
        if not self._realtime:
            return self._hold_loop(spin_once, running)
        self._rt_pending = False
        dt = self.dt_ns * 1e-9
        frac = float(self.param("deadline_fraction"))
        timing, now = self._timing, time.monotonic
        self._consecutive = {"pmac": 0, "dsp": 0}
        # Start-up, as a servo loop is enabled: measurement 0 goes out and the loop waits
        # (up to command_timeout_s) for both first commands; the wall-clock schedule
        # starts when they are in (the first messages of new DDS writers take longer).
        self._tick_start = now()
        timing.start(self._tick_start)
        self._publish_measurement()
        limit = self._tick_start + float(self.param("command_timeout_s"))
        while not self._fresh(0) and self._active and not self._fault and running():
            if now() > limit:
                return self._raise_fault(f"command timeout in real time: no first command from "
                                         f"{' and '.join(r for r in ('pmac', 'dsp') if r not in self._latest)} "
                                         f"within {self.param('command_timeout_s')} s", contract.FAULT_COMMAND_TIMEOUT)
            spin_once(0.05)
        t0 = now() - frac * dt           # tick 0 answered "at its deadline": the schedule starts here
        self._rt_running = True          # from now on a due status waits for the idle time
        timing.restart(0, t0)
        self._tick_start = t0
        while self._active and not self._fault and not self._done and running():
            k = self.plant.step_index
            deadline = self._tick_start + frac * dt
            while not self._fresh(k) and self._active and not self._fault:
                left = deadline - now()
                if left <= 0:
                    break
                spin_once(left)
            if not self._active or self._fault:
                break
            fresh = {r: self._latest.get(r) is not None and self._latest[r].step == k for r in ("pmac", "dsp")}
            if all(fresh.values()):
                timing.answered(k, self._answered_at)
            else:
                timing.late_tick()
            for role, ok in fresh.items():
                if ok:
                    self._consecutive[role] = 0
                    continue
                self._consecutive[role] += 1
                timing.late(role, self._consecutive[role])
                if self._consecutive[role] >= self._max_late:
                    held = self._latest.get(role)
                    return self._raise_fault(
                        f"watchdog: {self._consecutive[role]} consecutive late commands from {role} at step {k} "
                        f"(sim time {k * dt:.6f} s): " + (f"its newest is for step {held.step}, "
                                                          f"{(k - held.step)} steps behind" if held else
                                                          "none received yet") + timing.late_text(role)
                        + WATCHDOG_ADVICE)
            if any(self._latest.get(r) is None for r in ("pmac", "dsp")):
                return self._raise_fault(f"watchdog: no command at all by the deadline of step {k}")
            self._defer_publish = True       # measurement k+1 goes out at its own tick start
            self._apply(self._latest["pmac"], self._latest["dsp"])
            self._defer_publish = False
            if self._fault or self._done:
                break
            if self._status_due:             # in the idle time between ticks, never in a command window
                self._status_due = False
                self._status()
            planned = t0 + (k + 1) * dt
            while self._active and not self._fault:
                wait = planned - now()       # read once: a negative timeout makes spin_once wait
                if wait <= 0:                # for the next event, however long that takes
                    break
                spin_once(wait)
            self._tick_start = max(planned, now())
            timing.tick(k + 1, self._tick_start - planned)
            self._publish_measurement()

    def _hold_loop(self, spin_once, running) -> None:
        """Lockstep: both commands of the current step are in, the gate holds them (paced
        or paused); wait until it lets them go, serving the executor meanwhile."""
        now = time.monotonic
        while self._held_pair is not None and self._active and not self._fault and running():
            at = self._gate.release_at(self.plant.step_index)
            if at is None:               # paused: the run control comes through the executor
                spin_once(0.1)
                continue
            wait = at - now()            # read once: a negative timeout makes spin_once wait
            if wait > 0:                 # for the next event, however long that takes
                spin_once(wait)
                continue
            pair, self._held_pair = self._held_pair, None
            self._release(pair)

    def _fresh(self, k: int) -> bool:
        lt = self._latest
        return all(r in lt and lt[r].step == k for r in ("pmac", "dsp"))

    def _on_realtime_command(self, role: str, msg: "_Command") -> None:
        t = time.monotonic()
        try:
            step = ls.step_of_ns(msg.stamp_ns, self.dt_ns)
        except InputError as exc:
            return self._raise_fault(f"{role} command refused: {exc}")
        if step != msg.step:
            return self._raise_fault(f"{role} command for step {msg.step} stamped step {step}")
        k = self.plant.step_index
        if msg.step < k:                 # too late: that tick held the previous command
            self._timing.arrived_late(role, msg.step, t)
            return
        self._latest[role] = msg
        if self._fresh(k):
            self._answered_at = t

    def _status_timer(self) -> None:
        """Every status_period_s of wall time. In real time the status (its timing summary
        sorts every tick's lateness so far) waits for the run loop's idle time after the
        current tick is applied: sent from here it delayed the commands' callbacks past
        their deadline once per period."""
        if self._rt_running and not (self._fault or self._done):
            self._status_due = True
        else:
            self._status()

    def _status(self, final: bool = False) -> None:
        """Periodic (while active) and final (on deactivate) status with the counts."""
        if self.plant is None or not self._active:
            return
        clipped = self.plant.load_cell.clipped_readings
        values = {contract.KEY_STEP: self.plant.step_index, contract.KEY_T_S: f"{self.plant.t_s:.6f}",
                  contract.KEY_PAUSED: "true" if self._gate.release_at(self.plant.step_index) is None else "false",
                  **self._timing.summary(), contract.KEY_LOAD_CELL_CLIPPED: clipped}
        if clipped and not self._clip_warned:
            self._clip_warned = True
            cell = self.plant.load_cell.params
            self.get_logger().warning(f"the load cell read beyond its range +-{cell.range_N:g} N ({clipped} readings "
                                      f"by step {self.plant.step_index}, read as +-{cell.range_N:g} N)")
        if self._fault:
            self.diagnose("ERROR", self._fault, values, with_counts=True)
        else:
            self.diagnose("OK", ("deactivated" if final else "running") + (", run complete" if self._done else ""),
                          values, with_counts=True)


def run(args=None) -> int:
    return main(PlantNode, args)


if __name__ == "__main__":
    raise SystemExit(run())
