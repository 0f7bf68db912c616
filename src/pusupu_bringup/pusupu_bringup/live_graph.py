"""A handle on a graph run in a child process: :class:`LiveGraph`.

The run is :func:`pusupu_bringup.driver.drive` in its own process and ROS domain (so
that the caller's process keeps its own rclpy context and its signals), started as a
library call, ``python -m pusupu_bringup.driver OPTIONS.json ERROR.json``. The handle
chooses the run folder itself and learns the outcome from that folder's
``summary.json`` and the exit code; nothing the child prints is read. While it runs
the handle talks to the nodes with rclpy's own clients (its own node ``pusupu_api``).
"""

from __future__ import annotations

import contextlib
import importlib
import json
import os
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

from rcl_interfaces.msg import ParameterType
from rclpy.parameter import Parameter, parameter_value_to_python
from rclpy.parameter_client import AsyncParameterClient
from rclpy.serialization import deserialize_message
from rosgraph_msgs.msg import Clock

from pusupu_common import contract
from pusupu_common.runs import new_run_dir
from pusupu_common.validation import InputError, in_range

from pusupu_analysis.run_data import RunResult, run_result
from pusupu_analysis import run_params
from pusupu_bringup.driver import GraphOptions, plan
from pusupu_bringup.supervisor import LifecycleClient, reserve_domain_id
from pusupu_ros import lockstep as ls
from pusupu_ros.qos import CLOCK_QOS, topic_qos

__all__ = ["LiveGraph", "RunEnded", "SetResult", "child_processes"]


class RunEnded(RuntimeError):
    """The run ended (complete, a fault, a signal) before what was waited for happened."""


@dataclass
class SetResult:
    """The answer to :meth:`LiveGraph.set_parameter`: ``successful``, else the node's
    ``reason``; ``sim_time_s``: the latest /clock this handle had seen when it asked."""

    node: str
    name: str
    value: Any
    successful: bool
    reason: str
    sim_time_s: float

    def __bool__(self) -> bool:
        return self.successful


def _stat(pid: int) -> list[str] | None:
    """The fields of ``/proc/<pid>/stat`` after the command name (state, ppid, ...), None if gone."""
    try:
        return Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    except (OSError, IndexError):
        return None


def child_processes(pid: int) -> dict[int, str]:
    """The processes whose parent is ``pid`` (the run's nodes, under the orchestrator):
    pid -> start time (so that a pid the kernel gave to another process later is told apart)."""
    out = {}
    for d in Path("/proc").iterdir():
        if d.name.isdigit():
            fields = _stat(int(d.name))
            if fields is not None and len(fields) > 19 and fields[1] == str(pid):
                out[int(d.name)] = fields[19]
    return out


class LiveGraph:
    """A graph run in its own process and ROS domain, and a handle on it::

        with pusupu.LiveGraph("dou_circle", force_controller="pi") as graph:
            graph.wait_until(1.0)                                   # sim time [s]
            graph.set_parameter("plant", "load_cell_noise_std_N", 5.0)
            print(graph.latest("/pusupu/load_cell").wrench.force.z)
        result = graph.result()                                     # after the end

    ``options``: the run's :class:`~pusupu_bringup.driver.GraphOptions`, checked in this
    process as ``pusupu run`` checks them (:func:`~pusupu_bringup.driver.plan`:
    InputError, nothing started); ``cleanup``: closed with the handle. The domain is this process's ``ROS_DOMAIN_ID`` when
    set, else a free one reserved for the run (``supervisor.reserve_domain_id``); discovery
    is limited to this machine. The rclpy node (``pusupu_api``, its own Context) is made
    on first use of a live method.
    """

    def __init__(self, options: GraphOptions, cleanup: contextlib.ExitStack | None = None):
        self._stack = cleanup if cleanup is not None else contextlib.ExitStack()
        try:
            # every check pusupu run makes before it starts (scenario, plan, parameters)
            run = plan(replace(options, progress=False))
        except BaseException:
            self._stack.close()
            raise
        self.options = replace(options, progress=False)
        self.scenario_name = run.scenario.name
        self.run_name = f"run-{run.scenario.name}-{options.position_controller}-{options.force_controller}"
        self.out = options.out
        self.end_time_s = (run.n_steps - 1) * run.dt_ns * 1e-9      # the last step's sim time
        self.run_dir: Path | None = None   # start(): the folder this handle chose for the run
        self.proc: subprocess.Popen | None = None
        self.domain_id: int | None = None
        self._lease = None
        self._ros = None
        self._tmp: Path | None = None
        self._clock_ns = -1
        self._events = 0                   # callbacks run (latest() drains until none is left)
        self._latest: dict[str, tuple[bytes, type]] = {}
        self._params: dict[str, Any] = {}
        self._result: RunResult | None = None
        self._error: InputError | None = None

    # -- process
    def start(self) -> "LiveGraph":
        """Start the run: its folder made here (``out``, or a new one under the runs root),
        then the driver in a child process (``python -m pusupu_bringup.driver``) on its own
        ROS domain, in its own session (a Ctrl-C at the terminal reaches the caller, which
        then stops the run); its output goes to ``logs/driver.log`` in the run folder."""
        if self.proc is not None:
            raise RuntimeError("this LiveGraph was started already")
        self._lease = reserve_domain_id(respect_env=True)
        self.domain_id = self._lease.domain_id
        self.run_dir = new_run_dir(self.run_name, self.out)
        self._tmp = Path(self._stack.enter_context(tempfile.TemporaryDirectory(prefix="pusupu-graph-")))
        options_file = self._tmp / "options.json"
        options_file.write_text(replace(self.options, out=str(self.run_dir)).to_json(), encoding="utf-8")
        env = dict(os.environ, ROS_DOMAIN_ID=str(self.domain_id), PYTHONUNBUFFERED="1",
                   ROS_AUTOMATIC_DISCOVERY_RANGE=os.environ.get("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST"))
        self._log = self._stack.enter_context(open(self._tmp / "driver.log", "wb"))
        self.proc = subprocess.Popen([sys.executable, "-m", "pusupu_bringup.driver", str(options_file),
                                      str(self._tmp / "error.json")], env=env, stdout=self._log,
                                     stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL, start_new_session=True)
        return self

    def __enter__(self) -> "LiveGraph":
        try:
            return self.start()
        except BaseException:
            self.close()
            raise

    def __exit__(self, *exc) -> None:
        self.close()

    @property
    def running(self) -> bool:
        return self.proc is not None and self.proc.poll() is None

    def stop(self, timeout_s: float = 120.0) -> RunResult:
        """Stop the run as Ctrl-C does (SIGINT: the nodes stop, the bag is closed, the summary
        written; exit code 130); SIGTERM after ``timeout_s``, then SIGKILL of it and its
        nodes, by process id. Returns :meth:`result`."""
        if self.proc is None:
            raise RuntimeError("this LiveGraph was not started")
        nodes = child_processes(self.proc.pid)
        for sig, wait_s in ((signal.SIGINT, timeout_s), (signal.SIGTERM, 30.0)):
            if self.proc.poll() is not None:
                break
            with contextlib.suppress(ProcessLookupError):
                os.kill(self.proc.pid, sig)
            with contextlib.suppress(subprocess.TimeoutExpired):
                self.proc.wait(timeout=wait_s)
        if self.proc.poll() is None:
            with contextlib.suppress(ProcessLookupError):
                os.kill(self.proc.pid, signal.SIGKILL)
            self.proc.wait()
        for pid, started in nodes.items():      # they end with the orchestrator; any left, by pid
            fields = _stat(pid)
            if fields is not None and fields[19] == started and fields[0] != "Z":
                with contextlib.suppress(ProcessLookupError):
                    os.kill(pid, signal.SIGKILL)
        return self.result()

    def wait(self, timeout_s: float | None = None) -> RunResult:
        """Wait for the run's end (at most ``timeout_s``, then :meth:`stop`); :meth:`result`."""
        if self.proc is None:
            raise RuntimeError("this LiveGraph was not started")
        end = None if timeout_s is None else time.monotonic() + timeout_s
        while self.proc.poll() is None:
            if end is not None and time.monotonic() > end:
                return self.stop()
            if self._ros is not None:
                self._spin(0.05)          # keep this node's subscriptions drained meanwhile
            else:
                with contextlib.suppress(subprocess.TimeoutExpired):
                    self.proc.wait(timeout=0.2)
        return self.result()

    def result(self) -> RunResult:
        """The ended run's :class:`RunResult`, from its run folder's ``summary.json`` and the
        exit code (InputError when the driver refused its input: a domain another run holds)."""
        if self.proc is None or self.proc.poll() is None:
            raise RuntimeError("the run has not ended: wait() or stop() first")
        if self._result is None and self._error is None:
            self._read_outcome()
        if self._error is not None:
            raise self._error
        return self._result

    def _read_outcome(self) -> None:
        error_file = self._tmp / "error.json"
        error = json.loads(error_file.read_text(encoding="utf-8")) if error_file.is_file() else None
        if error is not None and error["kind"] == "input":
            with contextlib.suppress(OSError):       # the folder this handle made, still empty
                self.run_dir.rmdir()
            self._error = InputError(error["quantity"], error["value"], error["allowed"], error["where"])
            return
        problems = [error["message"]] if error is not None else []
        if not (self.run_dir / "summary.json").is_file():
            log = (self._tmp / "driver.log").read_bytes().decode("utf-8", errors="replace")
            problems.append(f"the run ended (exit code {self.proc.returncode}) without a summary: {log[-2000:]}")
        self._result = run_result(self.run_dir, self.proc.returncode, problems)

    def close(self) -> None:
        """Stop the run if it still runs, close the rclpy node, release the domain."""
        try:
            if self.running:
                self.stop()
        finally:
            if self._ros is not None:
                self._ros.close()
                self._ros = None
            if self._lease is not None:
                self._lease.release()
                self._lease = None
            if self.proc is not None and self.proc.poll() is not None and self._tmp is not None:
                if self._result is None and self._error is None:
                    self._read_outcome()                 # before its files go with the stack
                if (self.run_dir / "logs").is_dir():
                    with contextlib.suppress(OSError):   # the driver's own output, kept with the run
                        shutil.copyfile(self._tmp / "driver.log", self.run_dir / "logs" / "driver.log")
            self._stack.close()

    # -- rclpy
    def _node(self):
        if self.proc is None:
            raise RuntimeError("this LiveGraph was not started (use it in a with block, or start())")
        if self._ros is None:
            self._ros = LifecycleClient(self.domain_id, node_name="pusupu_api")
            self._ros.node.create_subscription(Clock, contract.TOPIC_CLOCK, self._on_clock, CLOCK_QOS)
        return self._ros.node

    def _on_clock(self, msg) -> None:
        self._events += 1
        self._clock_ns = max(self._clock_ns, ls.stamp_ns(msg.clock))

    def _spin(self, seconds: float) -> None:
        self._ros.executor.spin_once(timeout_sec=seconds)

    def _drain(self) -> None:
        """Run every callback that is ready now."""
        for _ in range(10_000):
            before = self._events
            self._ros.executor.spin_once(timeout_sec=0.0)
            if self._events == before:
                return

    def _ended(self, what: str) -> RunEnded:
        return RunEnded(f"the run ended (exit code {self.proc.returncode}) at sim time {self.sim_time_s:.3f} s, "
                        f"before {what}")

    def _await_future(self, future, timeout_s: float, what: str):
        end = time.monotonic() + timeout_s
        while not future.done():
            if time.monotonic() > end:
                raise TimeoutError(f"no answer to {what} within {timeout_s:g} s")
            self._ros.executor.spin_once(timeout_sec=0.05)
        return future.result()

    @property
    def sim_time_s(self) -> float:
        """The latest sim time seen on ``/clock`` [s] (-1 before the first; /clock comes every
        ``clock_every_n_steps``-th step, 10 ms at 1 kHz by default)."""
        return self._clock_ns * 1e-9 if self._clock_ns >= 0 else -1.0

    def check_sim_time(self, sim_time_s: float) -> float:
        """``sim_time_s`` [s] if this run reaches it (in [0, its last step's sim time]), else InputError."""
        return in_range("sim_time_s", sim_time_s, 0.0, self.end_time_s, f"{self.scenario_name} (its last step)")

    def wait_until(self, sim_time_s: float, timeout_s: float = 600.0) -> float:
        """Wait until ``/clock`` reaches ``sim_time_s`` [s] (in [0, the run's last step]);
        returns the sim time seen. :class:`RunEnded` if the run ends first."""
        self.check_sim_time(sim_time_s)
        self._node()
        end = time.monotonic() + timeout_s
        while self._clock_ns < round(sim_time_s * 1e9):
            if self.proc.poll() is not None:
                self._drain()
                if self._clock_ns >= round(sim_time_s * 1e9):
                    break
                raise self._ended(f"sim time {sim_time_s:g} s")
            if time.monotonic() > end:
                raise TimeoutError(f"sim time {sim_time_s:g} s not reached within {timeout_s:g} s of wall time "
                                   f"(at {self.sim_time_s:.3f} s)")
            self._spin(0.05)
        return self.sim_time_s

    def _param_client(self, node: str, timeout_s: float):
        node = node.lstrip("/")
        if node not in self._params:
            self._params[node] = AsyncParameterClient(self._node(), node)
        client = self._params[node]
        end = time.monotonic() + timeout_s
        while not client.services_are_ready():
            if self.proc.poll() is not None:
                raise self._ended(f"node /{node}'s parameter services answered")
            if time.monotonic() > end:
                raise TimeoutError(f"node /{node} offers no parameter services after {timeout_s:g} s "
                                   f"(nodes of this run: {', '.join(self._ros.node_names())})")
            self._spin(0.05)
        return client

    def get_parameter(self, node: str, name: str, timeout_s: float = 60.0) -> Any:
        """The value of parameter ``name`` of ``node`` (``plant``, ``dsp``, ...), through its
        ``get_parameters`` service; InputError when the node does not declare it."""
        client = self._param_client(node, timeout_s)
        values = self._await_future(client.get_parameters([name]), timeout_s, f"get {node}.{name}").values
        if len(values) != 1 or values[0].type == ParameterType.PARAMETER_NOT_SET:     # not declared
            names = self._await_future(client.list_parameters(), timeout_s, f"list {node}").result.names
            raise InputError(f"parameter of node {node}", name, "one it declares: " + ", ".join(sorted(names)))
        return parameter_value_to_python(values[0])

    def set_parameter(self, node: str, name: str, value: Any, timeout_s: float = 60.0) -> SetResult:
        """Set parameter ``name`` of ``node`` through its ``set_parameters`` service (as
        ``ros2 param set`` does). The node decides: a read-only parameter or a value out of
        range is refused, and the :class:`SetResult` (false) carries the node's reason. A
        whole number for a double parameter (by the node's schema) is sent as a double."""

        schema = run_params.SCHEMAS.get(node.lstrip("/"))
        if (schema is not None and name in schema and schema[name].type == "double"
                and isinstance(value, int) and not isinstance(value, bool)):
            value = float(value)
        client = self._param_client(node, timeout_s)
        self._drain()
        asked = self.sim_time_s
        (res,) = self._await_future(client.set_parameters([Parameter(name, value=value)]), timeout_s,
                                    f"set {node}.{name}").results
        return SetResult(node.lstrip("/"), name, value, bool(res.successful), res.reason, asked)

    def latest(self, topic: str, timeout_s: float = 60.0):
        """The newest message received on ``topic`` (deserialized, its ROS type). The first
        call subscribes (the graph contract's QoS; raw bytes, deserialized only here) and
        waits for a message; later calls take what arrived since."""

        node = self._node()
        if topic not in self._latest:
            type_name = contract.TOPIC_TYPES.get(topic) or dict(node.get_topic_names_and_types()).get(topic, [None])[0]
            if type_name is None:
                raise InputError("topic", topic, "one of " + ", ".join(contract.TOPIC_TYPES) + " or another topic of "
                                 "the graph")
            pkg, _, cls_name = type_name.split("/")
            cls = getattr(importlib.import_module(f"{pkg}.msg"), cls_name)
            qos = topic_qos(topic)
            self._latest[topic] = (b"", cls)

            def keep(data: bytes, topic=topic, cls=cls) -> None:
                self._events += 1
                self._latest[topic] = (data, cls)
            node.create_subscription(cls, topic, keep, qos, raw=True)
        end = time.monotonic() + timeout_s
        self._drain()
        while not self._latest[topic][0]:
            if self.proc.poll() is not None:
                raise self._ended(f"a message on {topic}")
            if time.monotonic() > end:
                raise TimeoutError(f"no message on {topic} within {timeout_s:g} s")
            self._spin(0.05)
        data, cls = self._latest[topic]
        return deserialize_message(data, cls)
