"""Test helper: a throwaway managed node ``talker`` standing in for the plant
(``python -m pusupu_testing.talker [--params-file FILE]``).

On activate it publishes, at ``rate_hz`` wall-clock, ``count`` ticks: ``/clock`` = t_k
then ``/joint_states`` stamped t_k (t_k = t0 + k / rate_hz), waiting first until both
topics have a subscriber and then ``settle_s`` more, as ``pusupu run`` lets every pair
match (graph.yaml ``settle_s``): the writer sees a reader match before the reader has
matched the writer, and a volatile reader misses what came before its side matched
(the first tick of each topic, seen once in a loaded full run). When done it writes
``{"published": {...}}`` to ``out_path``.
Its parameters exercise node_base: ranges, read_only, choices and a refusing hook.
"""
import json
import os
import sys
import time

from rclpy.clock import Clock, ClockType
from rosgraph_msgs.msg import Clock as ClockMsg
from sensor_msgs.msg import JointState

from pusupu_ros.node_base import ManagedNode, TransitionCallbackReturn, main

SPEC = {
    "rate_hz": {"default": 1000.0, "description": "tick rate [Hz]", "range": (1.0, 5000.0)},
    "count": {"default": 1000, "description": "ticks to publish", "range": (0, 1_000_000), "read_only": True},
    "t0_s": {"default": 1.0, "description": "sim time of the first tick [s]", "range": (0.0, 1e6)},
    "out_path": {"default": "", "description": "where the published counts go", "read_only": True},
    "mode": {"default": "ramp", "description": "signal shape", "choices": ["ramp", "zero"]},
    "gain": {"default": 1.0, "description": "scale of the positions [-]", "range": (-10.0, 10.0)},
    "settle_s": {"default": 1.0, "description": "wall time between both subscribers seen and the first tick [s]",
                 "range": (0.0, 60.0), "read_only": True},
}


class Talker(ManagedNode):
    def __init__(self, **kw):
        super().__init__("talker", SPEC, use_sim_time=False, **kw)
        self.clock_pub = self.create_publisher(ClockMsg, "/clock", 100)
        self.js_pub = self.create_publisher(JointState, "/joint_states", 100)
        self.k = 0
        self.timer = None
        self.matched_at = None
        self.gain = self.param("gain")

    def check_parameter(self, name, value):
        if name == "gain" and value == 0.0:
            return "gain 0 would hide the signal; refused"
        return None

    def on_parameters_changed(self, changed):
        self.gain = changed.get("gain", self.gain)

    def on_activate(self, state):
        self.timer = self.create_timer(1.0 / self.param("rate_hz"), self.tick,
                                       clock=Clock(clock_type=ClockType.STEADY_TIME))
        self.diagnose("OK", "talking", {"count": self.param("count")})
        return TransitionCallbackReturn.SUCCESS

    def on_deactivate(self, state):
        if self.timer is not None:
            self.destroy_timer(self.timer)
            self.timer = None
        return TransitionCallbackReturn.SUCCESS

    def tick(self):
        if self.k >= self.param("count"):
            return
        if self.clock_pub.get_subscription_count() < 1 or self.js_pub.get_subscription_count() < 1:
            return
        if self.k == 0:
            now = time.monotonic()
            if self.matched_at is None:
                self.matched_at = now
            if now - self.matched_at < self.param("settle_s"):
                return
        t_ns = int(round(self.param("t0_s") * 1e9)) + self.k * int(round(1e9 / self.param("rate_hz")))
        c = ClockMsg()
        c.clock.sec, c.clock.nanosec = divmod(t_ns, 1_000_000_000)
        self.clock_pub.publish(c)
        m = JointState()
        m.header.stamp = c.clock
        m.name = ["axis_1", "axis_2", "axis_3"]
        m.position = [self.gain * self.k, 0.0, -1.0]
        m.velocity = [1.0, 2.0, 3.0]
        self.js_pub.publish(m)
        self.k += 1
        if self.k == self.param("count") and self.param("out_path"):
            # atomically: a reader that sees the file sees all of it
            path = self.param("out_path")
            with open(path + ".tmp", "w") as f:
                json.dump({"published": {"/clock": self.k, "/joint_states": self.k}}, f)
            os.replace(path + ".tmp", path)


if __name__ == "__main__":
    # PUSUPU_TEST_EXECUTOR lets a test run the helper on the fallback executor
    sys.exit(main(Talker, executor=os.environ.get("PUSUPU_TEST_EXECUTOR", "events")))
