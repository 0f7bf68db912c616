"""Pause, resume and step a lockstep graph run: the orchestrator's services.

Like the player's (:mod:`pusupu_bag_transport.player_node`), all ``std_srvs/srv/Trigger`` on
the orchestrator's node (``/pusupu_orchestrator``); ``success`` says whether the request
was taken, ``message`` what and the run's state:

* ``~/pause``: the plant holds before its next step (sim time stands still; pmac, dsp,
  the planner and the recorder wait for it as they wait for any step);
* ``~/resume``: the lockstep goes on (paced by ``--rate`` from there);
* ``~/step``: paused only: ``step_size`` more steps (the orchestrator's parameter, an
  integer >= 1, default 1: ``ros2 param set /pusupu_orchestrator step_size 100``), then
  held again;
* ``~/is_paused``: success = paused; message = where the plant holds (its step and sim
  time, from its last status).

The requests go to the plant on ``lockstep.TOPIC_RUN_CONTROL``; the plant reports each
hold and resume on ``/diagnostics`` (``lockstep.STATUS_PAUSED``, ``STATUS_RESUMED``),
which the bag records. While paused (or stepping) the orchestrator's stall watchdog does
not count (docs/design.md §3.5). A real-time run refuses all but ``is_paused``: its servo
loop runs on wall-clock ticks.
"""

from __future__ import annotations

from rcl_interfaces.msg import IntegerRange, ParameterDescriptor
from std_msgs.msg import Int64
from std_srvs.srv import Trigger

from pusupu_common import contract
from pusupu_ros import qos

SERVICES = ("pause", "resume", "step", "is_paused")
STEP_SIZE_PARAM = "step_size"


class RunControl:
    """The services on ``node`` (an rclpy node the orchestrator spins), for a run in
    real time or not (``realtime``)."""

    def __init__(self, node, realtime: bool):
        self.node, self.realtime = node, bool(realtime)
        self._int64 = Int64
        self.paused = False                      # asked for (the plant confirms in its statuses)
        self.held_step: int | None = None        # where the plant said it holds
        self.held_t_s: str | None = None
        self.pub = node.create_publisher(Int64, contract.TOPIC_RUN_CONTROL, qos.RUN_CONTROL_QOS)
        node.declare_parameter(STEP_SIZE_PARAM, 1, ParameterDescriptor(
            description="steps one call of ~/step advances a paused lockstep run",
            integer_range=[IntegerRange(from_value=1, to_value=100_000_000, step=0)]))
        for name in SERVICES:
            node.create_service(Trigger, f"~/{name}", getattr(self, f"_srv_{name}"))

    # -- what the plant said (graph_monitor passes every plant status)
    def on_plant_status(self, message: str, values: dict) -> None:
        if values.get(contract.KEY_PAUSED) == "true":
            self.held_step, self.held_t_s = int(values[contract.KEY_STEP]), values.get(contract.KEY_T_S)
        elif message == contract.STATUS_RESUMED or values.get(contract.KEY_PAUSED) == "false":
            self.held_step = self.held_t_s = None

    def holding(self) -> bool:
        """Paused or stepping: the stall watchdog does not count."""
        return self.paused

    def _send(self, value: int) -> None:
        self.pub.publish(self._int64(data=int(value)))

    def _state(self) -> str:
        if not self.paused:
            return "running"
        if self.held_step is None:
            return "pausing (the plant holds before its next step)"
        return f"paused at step {self.held_step} (sim time {self.held_t_s} s)"

    def _refused_in_realtime(self, resp):
        resp.success = False
        resp.message = "a real-time run cannot be paused or stepped (its servo loop runs on wall-clock ticks)"
        return resp

    # -- services
    def _srv_pause(self, req, resp):
        if self.realtime:
            return self._refused_in_realtime(resp)
        resp.success = not self.paused
        self.paused = True
        self._send(contract.RUN_PAUSE)
        resp.message = self._state() if resp.success else f"already {self._state()}"
        return resp

    def _srv_resume(self, req, resp):
        if self.realtime:
            return self._refused_in_realtime(resp)
        resp.success = self.paused
        self.paused = False
        self.held_step = self.held_t_s = None
        self._send(contract.RUN_RESUME)
        resp.message = "running" if resp.success else "not paused: running"
        return resp

    def _srv_step(self, req, resp):
        if self.realtime:
            return self._refused_in_realtime(resp)
        if not self.paused:
            resp.success, resp.message = False, "not paused: call ~/pause first"
            return resp
        n = int(self.node.get_parameter(STEP_SIZE_PARAM).value)
        self._send(n)
        resp.success = True
        resp.message = f"{n} step(s) from {self._state()}"
        self.held_step = self.held_t_s = None     # until the plant holds again
        return resp

    def _srv_is_paused(self, req, resp):
        resp.success = self.paused and self.held_step is not None
        resp.message = self._state()
        return resp
