"""Driving ``pusupu run`` from a test: the command line, the run as a child process
(waited for, or started and stopped by the ``procs`` fixture), the orchestrator's
children by node name, the test's own rclpy node on the graph (``Graph``: graph,
parameter, lifecycle and Trigger clients), and what a finished run folder holds.
"""
from __future__ import annotations

import functools
import json
import os
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

from mcap.reader import make_reader
from rosgraph_msgs.msg import Clock
from std_srvs.srv import Trigger

from pusupu_bringup.supervisor import LifecycleClient
from pusupu_ros import lockstep as ls

# a run the test acts on while it goes: 6 s of sim time (6001 steps); a test that must act
# before it ends pauses it first (the orchestrator's ~/pause), as the run may go several
# times faster than real time
LIVE_SETTLE_S = 5.75
LIVE_STEPS = 6001
# the orchestrator's children, by the module each runs
NODE_MODULES = (("recorder", b"recorder_node"), ("planner", b"planner_node"),
                ("pmac", b"pmac_node"), ("dsp", b"dsp_node"), ("plant", b"plant_node"))


@functools.cache
def fifo_allowed() -> bool:
    """Whether this machine lets a process of ours take SCHED_FIFO (root, CAP_SYS_NICE or
    an rtprio limit): what the chain's nodes get then, tried in a throwaway child."""
    r = subprocess.run([sys.executable, "-c", "import os; os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(50))"],
                       capture_output=True)
    return r.returncode == 0


def run_cmd(*args) -> list[str]:
    """``pusupu run --no-progress ARGS...`` with this interpreter."""
    return [sys.executable, "-m", "pusupu.cli", "run", "--no-progress", *map(str, args)]


def pusupu_run(*args, timeout=240) -> subprocess.CompletedProcess:
    """``pusupu run ARGS...`` to its end (text output captured)."""
    return subprocess.run(run_cmd(*args), capture_output=True, text=True, timeout=timeout, env=os.environ.copy())


def start_run(procs: list[subprocess.Popen], *args) -> subprocess.Popen:
    """``pusupu run ARGS...`` started in its own session and added to ``procs`` (the
    fixture that stops it after the test)."""
    p = subprocess.Popen(run_cmd(*args), stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                         env=os.environ.copy(), start_new_session=True)
    procs.append(p)
    return p


def stop_runs(procs: list[subprocess.Popen]) -> None:
    """SIGTERM each run still going, by pid (the orchestrator stops its children); after
    30 s SIGKILL for its children and itself."""
    for p in procs:
        if p.poll() is None:
            os.kill(p.pid, signal.SIGTERM)
            try:
                p.wait(timeout=30)
            except subprocess.TimeoutExpired:
                for pid in children_of(p.pid).values():
                    os.kill(pid, signal.SIGKILL)
                os.kill(p.pid, signal.SIGKILL)
                p.wait(timeout=5)


def children_of(pid: int) -> dict[str, int]:
    """Node name -> pid of the orchestrator's children (by their command line)."""
    out = {}
    for d in Path("/proc").iterdir():
        if not d.name.isdigit():
            continue
        try:
            ppid = int((d / "stat").read_text().rsplit(")", 1)[1].split()[1])
            cmd = (d / "cmdline").read_bytes().split(b"\0")
        except (OSError, IndexError, ValueError):
            continue
        if ppid == pid:
            for node, mod in NODE_MODULES:
                if any(c.endswith(mod) for c in cmd):
                    out[node] = int(d.name)
    return out


def summary_of(out: Path) -> dict:
    """The run folder's summary.json."""
    return json.loads((out / "summary.json").read_text())


def independent_counts(bag_dir: Path) -> dict[str, int]:
    """Messages per topic in the bag, counted by the mcap library's own summary."""
    with open(bag_dir / "bag_0.mcap", "rb") as f:
        s = make_reader(f).get_summary()
    return {s.channels[c].topic: n for c, n in s.statistics.channel_message_counts.items()}


class Graph:
    """The test's own rclpy node on the test's domain (graph, parameter, lifecycle clients)."""

    def __init__(self, domain_id: int):
        self.lc = LifecycleClient(domain_id, node_name="graph_test")
        self.node = self.lc.node
        self.clock_ns = -1
        self._triggers = {}
        self.node.create_subscription(Clock, ls.TOPIC_CLOCK, self._clock, ls.CLOCK_QOS)

    def _clock(self, msg):
        self.clock_ns = ls.stamp_ns(msg.clock)

    def spin(self, s: float):
        end = time.monotonic() + s
        while time.monotonic() < end:
            self.lc.executor.spin_once(timeout_sec=0.02)

    def wait(self, cond, timeout_s: float, what: str, proc=None):
        end = time.monotonic() + timeout_s
        while not cond():
            if proc is not None and proc.poll() is not None:
                raise AssertionError(f"pusupu run ended (code {proc.returncode}) before {what}")
            if time.monotonic() > end:
                raise AssertionError(f"timeout waiting for {what}")
            self.spin(0.05)

    def call(self, future, timeout_s=10.0):
        self.lc.executor.spin_until_future_complete(future, timeout_sec=timeout_s)
        assert future.done()
        return future.result()

    def trigger(self, service: str, timeout_s=60.0) -> tuple[bool, str]:
        """Call the orchestrator's ``~/<service>`` (std_srvs/srv/Trigger): (success, message)."""
        if service not in self._triggers:
            self._triggers[service] = self.node.create_client(Trigger, f"/pusupu_orchestrator/{service}")
        client = self._triggers[service]
        assert client.wait_for_service(timeout_sec=timeout_s), service
        r = self.call(client.call_async(Trigger.Request()), timeout_s)
        return r.success, r.message

    def held_step(self, proc, other_than: int | None = None) -> int:
        """Wait until the orchestrator says the plant holds (``~/is_paused``) at a step
        other than ``other_than``; that step."""
        found = []

        def held():
            ok, msg = self.trigger("is_paused")
            m = re.match(r"paused at step (\d+)", msg)
            if ok and m and int(m.group(1)) != other_than:
                found.append(int(m.group(1)))
            return bool(found)
        self.wait(held, 120, "the plant to hold", proc)
        return found[0]

    def close(self):
        self.lc.close()
