"""The graph's shared conventions: topic names, QoS, and the lockstep clock.

A ROS module (it imports rclpy's QoS types and message classes). Every node
and the orchestrator take topic names and QoS from here, so they cannot drift
apart.

Time: step k of a run is at t_k = k * dt exactly, with dt a whole number of
nanoseconds (``timebase``); every message of step k carries the stamp t_k, and a node that
receives a stamp recovers k = stamp_ns / dt_ns exactly (no rounding drift
over long runs).
"""

from __future__ import annotations

from builtin_interfaces.msg import Time
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

from .timebase import control_period_ns  # noqa: F401 (re-exported for nodes)
from .validation import InputError

NAMESPACE = "/pusupu"
AXIS_NAMES = [f"axis_{i}" for i in range(1, 7)]
POSITION_AXIS_NAMES = AXIS_NAMES[:5]
FORCE_AXIS_NAME = AXIS_NAMES[5]

TOPIC_CLOCK = "/clock"
TOPIC_DIAGNOSTICS = "/diagnostics"
TOPIC_JOINT_STATES = f"{NAMESPACE}/joint_states"
TOPIC_LOAD_CELL = f"{NAMESPACE}/load_cell"
TOPIC_PLATFORM_POSE = f"{NAMESPACE}/platform_pose"
TOPIC_SLIDER_REFERENCE = f"{NAMESPACE}/slider_reference"
TOPIC_FORCE_SETPOINT = f"{NAMESPACE}/force_setpoint"
TOPIC_PMAC_COMMAND = f"{NAMESPACE}/pmac/command"
TOPIC_DSP_COMMAND = f"{NAMESPACE}/dsp/command"
TOPIC_PMAC_STATE = f"{NAMESPACE}/pmac/state"
TOPIC_DSP_STATE = f"{NAMESPACE}/dsp/state"

# Every data topic: reliable and KEEP_ALL, so a slow subscriber (the recorder)
# slows the publisher down instead of losing samples ("nothing lost"). The
# depth bounds the resource limits of KEEP_ALL in Fast DDS.
DATA_QOS = QoSProfile(history=HistoryPolicy.KEEP_ALL, depth=1000,
                      reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.VOLATILE)
# /clock as ROS 2 publishes it elsewhere is best effort; ours must not drop a
# tick (the recorder keeps every one), so it is reliable like the data.
CLOCK_QOS = DATA_QOS

# type strings of every recorded topic (name -> "pkg/msg/Type")
TOPIC_TYPES = {
    TOPIC_CLOCK: "rosgraph_msgs/msg/Clock",
    TOPIC_JOINT_STATES: "sensor_msgs/msg/JointState",
    TOPIC_LOAD_CELL: "geometry_msgs/msg/WrenchStamped",
    TOPIC_PLATFORM_POSE: "geometry_msgs/msg/PoseStamped",
    TOPIC_SLIDER_REFERENCE: "sensor_msgs/msg/JointState",
    TOPIC_FORCE_SETPOINT: "pusupu_msgs/msg/ForceDistribution",
    TOPIC_PMAC_COMMAND: "pusupu_msgs/msg/AxisCommand",
    TOPIC_DSP_COMMAND: "pusupu_msgs/msg/AxisCommand",
    TOPIC_PMAC_STATE: "pusupu_msgs/msg/ControllerState",
    TOPIC_DSP_STATE: "pusupu_msgs/msg/ControllerState",
    TOPIC_DIAGNOSTICS: "diagnostic_msgs/msg/DiagnosticArray",
}


# The graph's expected wiring: topic -> (publishing node, subscribing nodes). The
# orchestrator waits until every one of these pairs is in the graph before the plant
# starts, and the README's topic table is this dict.
GRAPH = {
    TOPIC_CLOCK: ("plant", ("planner", "recorder")),
    TOPIC_JOINT_STATES: ("plant", ("pmac", "recorder")),
    TOPIC_LOAD_CELL: ("plant", ("dsp", "recorder")),
    TOPIC_PLATFORM_POSE: ("plant", ("recorder",)),
    TOPIC_SLIDER_REFERENCE: ("planner", ("pmac", "recorder")),
    TOPIC_FORCE_SETPOINT: ("planner", ("dsp", "recorder")),
    TOPIC_PMAC_COMMAND: ("pmac", ("plant", "recorder")),
    TOPIC_DSP_COMMAND: ("dsp", ("plant", "recorder")),
    TOPIC_PMAC_STATE: ("pmac", ("recorder",)),
    TOPIC_DSP_STATE: ("dsp", ("recorder",)),
}

COUNT_PREFIX = "published "


class CountedDiagnostics:
    """Mixin for a ManagedNode that counts what it publishes, per topic, in
    ``self.published`` (``/diagnostics`` included). ``diagnose(..., with_counts=True)``
    adds the counts as key-values ``"published TOPIC": n`` (this message included), which
    is how the orchestrator learns the published counts (the node's final status, sent
    on deactivate)."""

    def count(self, topic: str) -> None:
        pub = self.__dict__.setdefault("published", {})
        pub[topic] = pub.get(topic, 0) + 1

    def diagnose(self, level, message, values=None, name=None, with_counts: bool = False):
        self.count(TOPIC_DIAGNOSTICS)
        if with_counts:
            values = {**(values or {}), **{COUNT_PREFIX + t: n for t, n in sorted(self.published.items())}}
        return super().diagnose(level, message, values, name)


def counts_of(status) -> dict[str, int]:
    """The ``published TOPIC`` counts carried by a DiagnosticStatus (empty if none)."""
    return {kv.key[len(COUNT_PREFIX):]: int(kv.value) for kv in status.values if kv.key.startswith(COUNT_PREFIX)}


def stamp_of(step: int, dt_ns: int) -> Time:
    ns = int(step) * int(dt_ns)
    return Time(sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000)


def stamp_ns(stamp: Time) -> int:
    return int(stamp.sec) * 1_000_000_000 + int(stamp.nanosec)


def step_of(stamp: Time, dt_ns: int) -> int:
    """The step index of a stamp; refuses a stamp that is not on the step grid."""
    ns = stamp_ns(stamp)
    k, rest = divmod(ns, int(dt_ns))
    if rest:
        raise InputError("message stamp [ns]", ns, f"a multiple of the control period {dt_ns} ns")
    return int(k)


class StepJoiner:
    """Collects messages of one step from several sources; hands over the set
    when all have arrived. Used by every lockstep node, so a node computes step
    k only from inputs stamped k, whatever order they arrive in."""

    def __init__(self, sources: tuple[str, ...], max_pending: int = 100_000):
        self.sources = tuple(sources)
        self.max_pending = max_pending
        self._pending: dict[int, dict[str, object]] = {}

    def put(self, source: str, step: int, msg) -> dict[str, object] | None:
        if source not in self.sources:
            raise InputError("lockstep source", source, "one of " + ", ".join(self.sources))
        slot = self._pending.setdefault(step, {})
        slot[source] = msg
        if len(slot) == len(self.sources):
            del self._pending[step]
            return slot
        if len(self._pending) > self.max_pending:
            oldest = min(self._pending)
            raise InputError("pending lockstep steps", len(self._pending),
                             f"at most {self.max_pending}: step {oldest} never completed "
                             f"(has {sorted(self._pending[oldest])})")
        return None

    def missing(self, step: int) -> list[str]:
        return [s for s in self.sources if s not in self._pending.get(step, {})]
