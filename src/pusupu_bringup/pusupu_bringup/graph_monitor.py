"""Watching a running graph (``pusupu run``): progress, stalls and faults.

What the orchestrator learns from ``/diagnostics`` (:class:`Watch`, filled by
:meth:`GraphMonitor.on_diagnostics`), the progress figures and bar on stderr, and the
run's :class:`Fault`: a record built where the fault is found (an ERROR status, a
silent ``/clock``, a child that exited, a signal, a failed check of the results) and
handed unchanged to the summary's ``fault`` and the printed line. The statuses and keys
read are the constants of :mod:`pusupu_ros.lockstep`. The ROS side (the orchestrator's
node and executor, the children's processes) is attached by the caller, so everything
here can be driven by hand in a test.
"""

from __future__ import annotations

import dataclasses
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from rosgraph_msgs.msg import Clock
from tqdm import tqdm

from pusupu_common import contract
from pusupu_ros import lockstep as ls, qos
from pusupu_ros.node_base import RUN_TOKEN_KEY


@dataclass(frozen=True)
class Fault:
    """Why a run ended early (or its results are not to be trusted).

    ``kind``: ``died``, ``error``, ``timeout``, ``lifecycle``, ``signal``, ``counts``,
    ``incomplete``, ``exit_code``, ``write``. ``node``: the node it concerns (None: the
    run as a whole). ``wall_s``: wall time since the children started [s];
    ``sim_time_s``: sim time when it was found [s] (:meth:`measured_until` moves it to
    the last step the bag holds). ``stalled_node``: for a plant that waited in vain for a
    command, the node that held the lockstep up, where it is known.

    The message is ``what``, then (``names_sim_time``) ``at sim time T s`` with
    ``sim_time_s``, then ``why``, then whatever went wrong afterwards (``afterwards``,
    each with its own separator): it is built from these fields, never edited."""

    kind: str
    node: str | None
    what: str
    wall_s: float
    sim_time_s: float
    why: str = ""
    names_sim_time: bool = False
    stalled_node: str | None = None
    afterwards: tuple[str, ...] = ()

    @property
    def message(self) -> str:
        when = f"at sim time {self.sim_time_s:.3f} s" if self.names_sim_time else ""
        return self.what + when + self.why + "".join(self.afterwards)

    def as_dict(self) -> dict:
        """The summary's ``fault``: kind, node, message, wall_s, sim_time_s (and
        ``stalled_node`` when known)."""
        out = {"kind": self.kind, "node": self.node, "message": self.message, "wall_s": self.wall_s,
               "sim_time_s": self.sim_time_s}
        if self.stalled_node is not None:
            out["stalled_node"] = self.stalled_node
        return out

    def measured_until(self, sim_time_s: float) -> Fault:
        """The same fault at a later sim time (the last step measured before it, from the
        bag); an earlier or equal time changes nothing."""
        return dataclasses.replace(self, sim_time_s=sim_time_s) if sim_time_s > self.sim_time_s else self

    def followed_by(self, text: str) -> Fault:
        """The same fault with ``text`` (separator included) appended to its message."""
        return dataclasses.replace(self, afterwards=self.afterwards + (text,))


class FaultStop(Exception):
    """Raised out of the watch loop when a fault ends the run; ``fault`` is the record."""

    def __init__(self, fault: Fault):
        super().__init__(fault.message)
        self.fault = fault


@dataclass
class Watch:
    """What the orchestrator learns from /diagnostics while it runs."""
    clock_ns: int = -1
    clock_wall: float = 0.0
    done: bool = False
    done_wall: float = 0.0
    errors: list = field(default_factory=list)          # (node, message, sim stamp ns, values)
    published: dict = field(default_factory=dict)       # node -> {topic: n}
    recorded_live: dict = field(default_factory=dict)   # topic -> n, from the recorder's status
    final: dict = field(default_factory=dict)           # node -> {key: value} of its last status
    seen: list = field(default_factory=list)            # (stamp ns, node, message) of every status
    plant_steps: list = field(default_factory=list)     # the step of every plant status, in order
    recorder_statuses: int = 0                          # counts statuses of the recorder received


def process_state(pid: int) -> str:
    """The state letter of a process (``R``, ``S``, ``T`` stopped, ...), '' if gone."""
    try:
        return Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except (OSError, IndexError):
        return ""


def last_error_line(log_path) -> str:
    """The last line of a node's log when it is an exception (``OSError: [Errno 28] No
    space left on device``), so the fault says why it died; '' otherwise."""
    try:
        with open(log_path, "rb") as f:
            f.seek(0, 2)
            f.seek(max(0, f.tell() - 4096))
            lines = [ln.strip() for ln in f.read().decode(errors="replace").splitlines() if ln.strip()]
    except (OSError, TypeError):
        return ""
    last = lines[-1] if lines else ""
    head = last.split(":", 1)[0]
    return last[:300] if head.endswith(("Error", "Exception", "Interrupt")) else ""


def progress_figures(sim_s: float, wall_s: float) -> tuple[float, float, float]:
    """(sim time [s], wall time [s], real-time factor sim/wall; 0 before any wall time)."""
    return sim_s, wall_s, sim_s / wall_s if wall_s > 0 else 0.0


def progress_postfix(sim_s: float, wall_s: float) -> str:
    """The text beside the progress bar: ``wall 12.3 s, RTF 0.81``."""
    _, wall, rtf = progress_figures(sim_s, wall_s)
    return f"wall {wall:.1f} s, RTF {rtf:.2f}"


class ProgressBar:
    """tqdm on stderr: sim time of ``total_s``, wall time and real-time factor."""

    def __init__(self, total_s: float):
        self.bar = tqdm(total=round(total_s, 3), unit="s", desc="sim time", file=sys.stderr,
                        bar_format="{desc}: {n:.3f}/{total:.3f} s |{bar}| {postfix}")

    def show(self, sim_s: float, wall_s: float) -> None:
        self.bar.n = round(sim_s, 3)
        self.bar.set_postfix_str(progress_postfix(sim_s, wall_s), refresh=False)
        self.bar.refresh()

    def close(self) -> None:
        self.bar.close()


class GraphMonitor:
    """This run's view of the graph while it runs: :attr:`watch` and :attr:`fault`.

    ``nodes``: the run's node names; ``run_token``: the token every status of this run's
    nodes carries (``node_base.RUN_TOKEN_KEY``); ``dt_ns``: the control period;
    ``n_steps``: the steps of the run. :meth:`attach` gives it the children (name ->
    object with ``proc`` and ``log_path``) and the check that raises when one has
    exited; :meth:`subscribe` the orchestrator's ROS node and executor (``ros.node``,
    ``ros.executor``) to listen with."""

    def __init__(self, nodes, run_token: str, dt_ns: int, n_steps: int, model_nodes=("planner", "pmac", "dsp",
                                                                                        "plant")):
        self.nodes = tuple(nodes)
        self.model_nodes = tuple(model_nodes)
        self.run_token = run_token
        self.dt_ns = int(dt_ns)
        self.n_steps = int(n_steps)
        self.watch = Watch()
        self.fault: Fault | None = None
        self.t0 = time.monotonic()         # wall time 0 of the faults; reset when the children start
        self.ros = None
        self.children: dict = {}
        self.raise_if_died: Callable[[], None] = lambda: None
        self._clock_sub = None
        self.run_control = None            # run_control.RunControl: pauses, and the plant's holds

    def attach(self, children: dict, raise_if_died: Callable[[], None]) -> None:
        self.children, self.raise_if_died = children, raise_if_died

    # -- faults
    def sim_s(self) -> float:
        """The latest sim time known [s] (0 before the first step)."""
        return max(self.watch.clock_ns, 0) * 1e-9

    def fault_now(self, kind: str, node: str | None, what: str, **fields) -> Fault:
        """A :class:`Fault` found now: wall time since :attr:`t0`, sim time :meth:`sim_s`."""
        return Fault(kind, node, what, wall_s=round(time.monotonic() - self.t0, 3), sim_time_s=self.sim_s(),
                     **fields)

    def set_fault(self, fault: Fault) -> Fault:
        """Keep ``fault`` unless the run has one already (the first one found is the
        cause); returns the run's fault."""
        if self.fault is None:
            self.fault = fault
        return self.fault

    def stop_with(self, fault: Fault) -> None:
        """Keep ``fault`` (as :meth:`set_fault`) and end the watch: raises :class:`FaultStop`."""
        raise FaultStop(self.set_fault(fault))

    # -- /diagnostics
    def subscribe(self, ros) -> None:
        """Listen to /diagnostics on ``ros.node`` (spun by ``ros.executor``) from now on,
        transient-local as the recorder (lockstep.DIAGNOSTICS_QOS): a status a node sent
        before this reader matched its writer still arrives. Progress comes from the plant's
        periodic status (its step = the /clock it published), not from a /clock
        subscription: at 1 kHz that subscription cost this process about 0.45 ms of CPU
        per step, a sixth of the whole graph's (bench_graph.py)."""
        self.ros = ros
        self.ros.node.create_subscription(DiagnosticArray, contract.TOPIC_DIAGNOSTICS, self.on_diagnostics,
                                          qos.DIAGNOSTICS_QOS)

    def on_diagnostics(self, arr) -> None:
        """Take one DiagnosticArray into :attr:`watch` (only this run's nodes: by name and
        by the run's token, so a node of another graph on this domain, even one with our
        names, cannot end this run)."""
        w = self.watch
        stamp = ls.stamp_ns(arr.header.stamp)
        for st in arr.status:
            node = st.hardware_id.lstrip("/")
            values = {kv.key: kv.value for kv in st.values}
            if node not in self.nodes or values.pop(RUN_TOKEN_KEY, None) != self.run_token:
                continue
            w.seen.append((stamp, node, st.message))
            if node == "recorder":
                if st.name.endswith(": " + contract.STATUS_COUNTS_NAME):
                    w.recorded_live = {k[len(contract.RECORDED_PREFIX):]: int(v) for k, v in values.items()
                                       if k.startswith(contract.RECORDED_PREFIX)}
                    w.recorder_statuses += 1
                continue
            counts = ls.counts_of(st)
            if counts:
                w.published[node] = counts
                w.final[node] = values
            if st.level == DiagnosticStatus.ERROR:
                w.errors.append((node, st.message, stamp, values))
            if node == "plant" and self.run_control is not None:
                self.run_control.on_plant_status(st.message, values)
            if node == "plant" and contract.KEY_STEP in values:
                w.plant_steps.append(int(values[contract.KEY_STEP]))
                ns = int(values[contract.KEY_STEP]) * self.dt_ns
                if ns > w.clock_ns:
                    w.clock_ns, w.clock_wall = ns, time.monotonic()
            if node == "plant" and st.message == contract.STATUS_RUN_COMPLETE and not w.done:
                w.done, w.done_wall = True, time.monotonic()
                w.clock_ns = max(w.clock_ns, (self.n_steps - 1) * self.dt_ns)

    def check_errors(self) -> None:
        """The first ERROR status received ends the run (:class:`FaultStop`); a plant's
        command timeout (``lockstep.KEY_FAULT``) names the node that stalled."""
        if not self.watch.errors:
            return
        node, message, stamp, values = self.watch.errors[0]
        culprit, why = None, ""
        if node == "plant" and values.get(contract.KEY_FAULT) == contract.FAULT_COMMAND_TIMEOUT:
            culprit, why = self.who_stalled(stamp)
        self.stop_with(self.fault_now("error", node, f"node {node} reported an ERROR at sim time "
                                      f"{stamp * 1e-9:.3f} s: {message}" + (f"; {why}" if why else ""),
                                      stalled_node=culprit))

    def check_stall(self, now: float, stall_s: float) -> None:
        """No progress of the plant (its step, from its statuses) for ``stall_s`` of wall
        time ends the run (:class:`FaultStop`), naming the node that stalled where it can
        be found."""
        w = self.watch
        if self.run_control is not None and self.run_control.holding():
            w.clock_wall = now             # paused: no progress is asked for; the window starts at resume
            return
        if now - w.clock_wall <= stall_s:
            return
        culprit, why = self.who_stalled(w.clock_ns) if w.clock_ns >= 0 else (None, "")
        self.stop_with(self.fault_now("timeout", culprit, f"no progress of the plant for {stall_s:.1f} s wall (stuck ",
                                      names_sim_time=True, why=")" + (f"; {why}" if why else "")))

    def who_stalled(self, stamp_ns: int, timeout_s: float = 5.0) -> tuple[str | None, str]:
        """Which node held the lockstep up when the plant waited in vain for a command at
        step k = ``stamp_ns`` / dt: a stopped process (``T`` in /proc), else the first one
        along the chain whose output for step k never reached the recorder: the planner
        (setpoints), else pmac/dsp (commands); with both commands recorded, the plant
        itself did not take them in time. The recorder's counts come from its periodic
        status: one received after the fault is waited for (bounded by ``timeout_s``).
        Returns (node or None, why in words)."""
        w = self.watch
        k = stamp_ns // self.dt_ns
        for name in self.model_nodes:
            if process_state(self.children[name].proc.pid) == "T":
                return name, f"node {name} is stopped (process state T): it stalled the graph at step {k}"
        n0, end = w.recorder_statuses, time.monotonic() + timeout_s
        try:
            while w.recorder_statuses == n0 and time.monotonic() < end:
                self.ros.executor.spin_once(timeout_sec=0.05)
        except Exception:  # noqa: BLE001 - best effort on the fault path
            pass
        if w.recorder_statuses == n0:
            return None, ""
        rec = w.recorded_live
        chain = (("planner", (contract.TOPIC_SLIDER_REFERENCE, contract.TOPIC_FORCE_SETPOINT)),
                 ("pmac", (contract.TOPIC_PMAC_COMMAND,)), ("dsp", (contract.TOPIC_DSP_COMMAND,)))
        for name, topics in chain:
            have = min(rec.get(t, 0) for t in topics)       # steps 0 .. have - 1 recorded
            if have <= k:
                return name, (f"node {name} stalled: its {' and '.join(topics)} reached step {have - 1} "
                              f"only (recorder's counts), the plant waited at step {k}")
        return "plant", (f"the pmac and dsp commands for step {k} were sent (recorded), the plant did not "
                         f"take them in time: the plant stalled")

    def child_died(self, exits, also: str = "") -> Fault:
        """The fault of children that exited (``exits``: the supervisor's ChildExit list,
        first one first; ``also``: the text naming them all, when more than one)."""
        e = exits[0]
        if e.name != "plant":
            self.await_fresh_sim_time()
        child = self.children.get(e.name)
        why = last_error_line(getattr(child, "log_path", None))
        return self.set_fault(self.fault_now(
            "died", e.name, f"node {e.name} died (exit code {e.returncode}) {e.after_s:.2f} s after it started, ",
            names_sim_time=True, why=(f" ({why})" if why else "") + (f"; also: {also}" if len(exits) > 1 else "")))

    def await_fresh_sim_time(self, timeout_s: float = 10.0) -> None:
        """After another node died: the plant's sim time now, not the plant's last
        periodic status (0.25 s of wall time old, more on a loaded machine; the bag
        cannot tell when the recorder died). A /clock subscription made now takes only
        ticks published after it matched, so after the death: wait for one. A plant that
        does not step any more (a controller or the planner died: it waits for a command)
        publishes no tick; its statuses then tell its step: two received after the
        subscription with the same step mean it stands still. Bounded by ``timeout_s``
        and by the plant's own end."""
        if self.ros is None:
            return
        w = self.watch
        fresh: list[int] = []
        try:
            if self._clock_sub is None:
                self._clock_sub = self.ros.node.create_subscription(
                    Clock, contract.TOPIC_CLOCK, lambda m: fresh.append(ls.stamp_ns(m.clock)), qos.CLOCK_QOS)
            n0 = len(w.plant_steps)
            end = time.monotonic() + timeout_s
            while not fresh and time.monotonic() < end and not w.done:
                if self.children["plant"].proc.poll() is not None:
                    break
                steps = w.plant_steps[n0:]
                if len(steps) >= 2 and steps[-1] == steps[-2]:
                    break
                self.ros.executor.spin_once(timeout_sec=0.05)
            if fresh and max(fresh) > w.clock_ns:
                w.clock_ns, w.clock_wall = max(fresh), time.monotonic()
        except Exception:  # noqa: BLE001 - best effort on the fault path
            pass

    # -- counts
    def published_totals(self) -> dict[str, int]:
        """Messages published per topic, summed over the model nodes' final statuses."""
        out: dict[str, int] = {}
        for node in self.model_nodes:
            for t, n in self.watch.published.get(node, {}).items():
                out[t] = out.get(t, 0) + n
        return out

    def drained(self) -> bool:
        """Every model node's final counts are in and the recorder has recorded at least
        as many of every topic (its own live counts)."""
        if not set(self.model_nodes) <= set(self.watch.published):
            return False
        got = self.watch.recorded_live
        return all(got.get(t, 0) >= n for t, n in self.published_totals().items())

    # -- the run
    def run_until_done(self, t_start: float, stall_s: float, progress: bool) -> float:
        """Spin until the plant's ``run complete`` (returns the wall time from ``t_start``
        to it [s]); every 0.1 s a child's exit, an ERROR status or a stall ends it
        (ChildDied from the attached check, :class:`FaultStop`). ``progress``: the bar."""
        w = self.watch
        bar = ProgressBar((self.n_steps - 1) * self.dt_ns * 1e-9) if progress else None
        try:
            w.clock_wall = time.monotonic()
            last_ui = last_poll = 0.0
            while not w.done:
                self.ros.executor.spin_once(timeout_sec=0.05)
                now = time.monotonic()
                if now - last_poll > 0.1:
                    last_poll = now
                    self.raise_if_died()
                    self.check_errors()
                    self.check_stall(now, stall_s)
                if bar is not None and now - last_ui > 0.2:
                    last_ui = now
                    bar.show(self.sim_s(), now - t_start)
            if bar is not None:
                bar.show(self.sim_s(), w.done_wall - t_start)
        finally:
            if bar is not None:
                bar.close()
        return w.done_wall - t_start
