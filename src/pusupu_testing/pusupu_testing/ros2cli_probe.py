"""What the ros2 command line (Jazzy) does for one call, for machines without ros2cli
(it is not on PyPI): each call is a NEW process that creates a NEW rclpy node on the
domain of its environment (ROS_DOMAIN_ID), as ``ros2 ... --no-daemon`` does, with the
CLI's default timeouts, read from ros2cli's jazzy branch:

* discovery (ros2cli.node.direct.DirectNode): a hidden node ``_ros2cli_<pid>`` without
  parameter services spins ``--spin-time`` = 0.5 s, then reads the graph;
* ``ros2 node list``: the node names after that spin;
* ``ros2 param list NODE``: the names after the spin ("Node not found" when NODE is not
  among them), then a second DirectNode (another 0.5 s spin), ``wait_for_services``
  5 s, ``list_parameters`` and a spin until the answer (ros2param.api.call_list_parameters);
* ``ros2 param get NODE NAME``: ``wait_for_node`` with ``--timeout`` 1 s after the spin,
  a second DirectNode, ``wait_for_services`` 5 s, ``get_parameters``;
* ``ros2 lifecycle get NODE``: the nodes that offer ``NODE/get_state`` after the spin,
  a second DirectNode, a ``get_state`` client polled for readiness (``spin_once`` 1 s
  between polls), a spin until the answer (ros2lifecycle.api.call_get_states);
* ``ros2 topic echo --once TOPIC``: the QoS from the publishers' (reliable when all
  are, ``sensor_data`` otherwise), the type from the graph, one subscription, a spin
  until the first message.

Where the CLI waits without a limit (a service's answer, the first message, a service
becoming ready) this probe waits at most ``--answer-timeout`` seconds (default 5, the
CLI's own wait for parameter services) and reports a timeout. Every call prints one
JSON line: ``{"call", "ok", "result" or "error", "elapsed_s"}``; exit 0 when ok.

Usage: python -m pusupu_testing.ros2cli_probe [--answer-timeout S] node_list
       python -m pusupu_testing.ros2cli_probe param_list NODE | param_get NODE NAME | lifecycle_get NODE
       python -m pusupu_testing.ros2cli_probe echo_once TOPIC
"""
from __future__ import annotations

import argparse
import importlib
import json
import os
import sys
import time

SPIN_TIME_S = 0.5          # ros2cli.node.direct.DEFAULT_TIMEOUT (--spin-time)
SERVICE_WAIT_S = 5.0       # ros2param.api: client.wait_for_services(timeout_sec=5.0)
NODE_WAIT_S = 1.0          # ros2 param get --timeout (default 1)
READY_POLL_S = 1.0         # ros2lifecycle.api.call_get_states: rclpy.spin_once(node, timeout_sec=1.0)
HIDDEN_PREFIX = "_"        # ros2node.api.HIDDEN_NODE_PREFIX


class CallFailed(Exception):
    pass


#: how long each phase of the call took [s] (wall), printed with the result
PHASES: dict[str, float] = {}


def phase(name: str, t0: float) -> None:
    PHASES[name] = round(PHASES.get(name, 0.0) + time.monotonic() - t0, 3)


class DirectNode:
    """ros2cli's DirectNode: rclpy.init, a hidden node, a ``--spin-time`` spin for
    discovery; rclpy shut down again on exit (the CLI's next DirectNode is a new init)."""

    spin_time_s = SPIN_TIME_S

    def __init__(self):
        t0 = time.monotonic()
        import rclpy
        from rclpy.parameter import Parameter
        self.rclpy = rclpy
        rclpy.init(args=[])
        self.node = rclpy.create_node(
            f"_ros2cli_{os.getpid()}", start_parameter_services=False,
            parameter_overrides=[Parameter("use_sim_time", value=False),
                                 Parameter("start_type_description_service", value=True)],
            automatically_declare_parameters_from_overrides=True)
        phase("node_created_s", t0)
        reached = []
        timer = self.node.create_timer(self.spin_time_s, lambda: reached.append(True))
        t0 = time.monotonic()
        while not reached:
            rclpy.spin_once(self.node)
        phase("discovery_spin_s", t0)
        self.node.destroy_timer(timer)

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.node.destroy_node()
        self.rclpy.try_shutdown()

    def node_names(self) -> list[str]:
        """ros2node.api.get_node_names without hidden nodes: full names."""
        return sorted(ns + ("" if ns.endswith("/") else "/") + n
                      for n, ns in self.node.get_node_names_and_namespaces()
                      if n and not n.startswith(HIDDEN_PREFIX))

    def wait_future(self, future, timeout_s: float, what: str):
        """rclpy.spin_until_future_complete, bounded (the CLI waits for ever)."""
        t0 = time.monotonic()
        self.rclpy.spin_until_future_complete(self.node, future, timeout_sec=timeout_s)
        phase("answer_s", t0)
        if not future.done():
            raise CallFailed(f"no answer to {what} within {timeout_s} s")
        if future.result() is None:
            raise CallFailed(f"exception while calling {what}: {future.exception()}")
        return future.result()


def absolute(name: str) -> str:
    return name if name.startswith("/") else "/" + name


def node_list(args) -> list[str]:
    with DirectNode() as d:
        return d.node_names()


def _param_client(d: DirectNode, node: str):
    from rclpy.parameter_client import AsyncParameterClient
    client = AsyncParameterClient(d.node, node)
    t0 = time.monotonic()
    ready = client.wait_for_services(timeout_sec=SERVICE_WAIT_S)
    phase("service_wait_s", t0)
    if not ready:
        raise CallFailed(f"Wait for service timed out waiting for parameter services for node {node}")
    return client


def param_list(args) -> list[str]:
    node = absolute(args.node)
    with DirectNode() as d:
        if node not in d.node_names():
            raise CallFailed("Node not found")
    with DirectNode() as d:
        client = _param_client(d, node)
        return sorted(d.wait_future(client.list_parameters(), args.answer_timeout, f"{node}/list_parameters")
                      .result.names)


def param_get(args):
    from rclpy.parameter import parameter_value_to_python
    node = absolute(args.node)
    with DirectNode() as d:
        end = time.monotonic() + NODE_WAIT_S     # ros2node.api.wait_for_node (ros2cli.helpers.wait_for)
        while node not in d.node_names():
            if time.monotonic() > end:
                raise CallFailed("Node not found")
            time.sleep(0.1)
    with DirectNode() as d:
        client = _param_client(d, node)
        values = d.wait_future(client.get_parameters([args.name]), args.answer_timeout,
                               f"{node}/get_parameters").values
        if not values:
            raise CallFailed("Parameter not set")
        v = parameter_value_to_python(values[0])
        return v if isinstance(v, (bool, int, float, str)) else list(v)


def lifecycle_get(args) -> str:
    from lifecycle_msgs.srv import GetState
    node = absolute(args.node)
    with DirectNode() as d:
        services = dict(d.node.get_service_names_and_types())
        lifecycle = {n for n in d.node_names() if "lifecycle_msgs/srv/GetState" in services.get(f"{n}/get_state", [])}
        if node not in lifecycle:
            raise CallFailed("Node not found")
    with DirectNode() as d:
        client = d.node.create_client(GetState, f"{node}/get_state")
        t0 = time.monotonic()
        end = t0 + args.answer_timeout
        while not client.service_is_ready():
            if time.monotonic() > end:
                raise CallFailed(f"{node}/get_state not ready within {args.answer_timeout} s")
            d.rclpy.spin_once(d.node, timeout_sec=READY_POLL_S)
        phase("service_wait_s", t0)
        state = d.wait_future(client.call_async(GetState.Request()), max(0.0, end - time.monotonic()),
                              f"{node}/get_state").current_state
        return f"{state.label} [{state.id}]"


def echo_once(args) -> dict:
    from rclpy.qos import QoSDurabilityPolicy, QoSPresetProfiles, QoSReliabilityPolicy
    from rclpy.task import Future
    with DirectNode() as d:
        infos = d.node.get_publishers_info_by_topic(args.topic)
        qos = QoSPresetProfiles.get_from_short_key("sensor_data")
        if infos:            # ros2topic.verb.echo.EchoVerb.choose_qos
            qos.reliability = (QoSReliabilityPolicy.RELIABLE
                               if all(i.qos_profile.reliability == QoSReliabilityPolicy.RELIABLE for i in infos)
                               else QoSReliabilityPolicy.BEST_EFFORT)
            qos.durability = (QoSDurabilityPolicy.TRANSIENT_LOCAL
                              if all(i.qos_profile.durability == QoSDurabilityPolicy.TRANSIENT_LOCAL for i in infos)
                              else QoSDurabilityPolicy.VOLATILE)
        types = dict(d.node.get_topic_names_and_types()).get(args.topic)
        if not types:
            raise CallFailed("Could not determine the type for the passed topic")
        future = Future()
        pkg, kind, name = types[0].split("/")     # rosidl_runtime_py.utilities.get_message
        msg_type = getattr(importlib.import_module(f"{pkg}.{kind}"), name)
        d.node.create_subscription(msg_type, args.topic,
                                   lambda m: future.done() or future.set_result(m), qos)
        msg = d.wait_future(future, args.answer_timeout, f"the first message on {args.topic}")
        stamp = getattr(getattr(msg, "header", None), "stamp", None)
        return {"type": types[0], "stamp_ns": None if stamp is None else stamp.sec * 1_000_000_000 + stamp.nanosec}


CALLS = {"node_list": node_list, "param_list": param_list, "param_get": param_get,
         "lifecycle_get": lifecycle_get, "echo_once": echo_once}


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--answer-timeout", type=float, default=SERVICE_WAIT_S)
    p.add_argument("--spin-time", type=float, default=SPIN_TIME_S)
    sub = p.add_subparsers(dest="call", required=True)
    sub.add_parser("node_list")
    for name in ("param_list", "lifecycle_get"):
        sub.add_parser(name).add_argument("node")
    g = sub.add_parser("param_get")
    g.add_argument("node")
    g.add_argument("name")
    sub.add_parser("echo_once").add_argument("topic")
    args = p.parse_args(argv)
    DirectNode.spin_time_s = args.spin_time
    t0 = time.monotonic()
    try:
        out = {"ok": True, "result": CALLS[args.call](args)}
    except CallFailed as exc:
        out = {"ok": False, "error": str(exc)}
    out.update(call=args.call, elapsed_s=round(time.monotonic() - t0, 3), phases=PHASES)
    print(json.dumps(out), flush=True)
    return 0 if out["ok"] else 1


if __name__ == "__main__":
    sys.exit(main())
