"""Test helper: subscribe (raw bytes, reliable, keep-all) to topics until SIGINT, then
take what is still queued and write everything, per topic in arrival order.

    python -m pusupu_testing.replay_listener OUT_JSON TOPIC:TYPE[:transient_local] ...

OUT_JSON: ``{"messages": {topic: [hex, ...]}}``, written to a temporary name and renamed,
so a reader never sees half of it. Stop it (SIGINT) only after the publisher saw every
message acknowledged: those are then in this reader's queue and the drain takes them.
"""
import importlib
import json
import os
import signal
import sys

import rclpy
from rclpy.executors import SingleThreadedExecutor
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.signals import SignalHandlerOptions

STOP = []


def main() -> int:
    out = sys.argv[1]
    signal.signal(signal.SIGINT, lambda *a: STOP.append(1))
    rclpy.init(signal_handler_options=SignalHandlerOptions.NO)
    node = rclpy.create_node("replay_listener")
    got: dict[str, list[str]] = {}
    subs = []
    for a in sys.argv[2:]:
        topic, tname, *rest = a.split(":")
        got[topic] = []
        pkg, _, name = tname.split("/")
        cls = getattr(importlib.import_module(f"{pkg}.msg"), name)
        latched = rest == ["transient_local"]
        qos = QoSProfile(history=HistoryPolicy.KEEP_ALL, depth=1000, reliability=ReliabilityPolicy.RELIABLE,
                         durability=DurabilityPolicy.TRANSIENT_LOCAL if latched else DurabilityPolicy.VOLATILE)
        subs.append(node.create_subscription(cls, topic, lambda d, t=topic: got[t].append(bytes(d).hex()),
                                             qos, raw=True))
    ex = SingleThreadedExecutor()
    ex.add_node(node)
    print("listening", flush=True)
    while not STOP:
        ex.spin_once(timeout_sec=0.2)
    # drain: whatever is queued is ready now; stop when a pass takes nothing
    idle = 0
    while idle < 3:
        before = sum(map(len, got.values()))
        ex.spin_once(timeout_sec=0.0)
        idle = idle + 1 if sum(map(len, got.values())) == before else 0
    tmp = out + ".tmp"
    with open(tmp, "w") as f:
        json.dump({"messages": got}, f)
    os.replace(tmp, out)
    ex.shutdown()
    node.destroy_node()
    rclpy.try_shutdown()
    return 0


if __name__ == "__main__":
    sys.exit(main())
