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

from dataclasses import dataclass

from builtin_interfaces.msg import Time
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

from pusupu_common.params import RECORD_QUEUE_DEPTH
from pusupu_common.validation import InputError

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

# Every lockstep topic: reliable. The in-loop readers (pmac, dsp, plant) never fall
# behind by construction (the plant publishes step k+1 only after both commands of step k
# arrived; the setpoints travel in blocks on RECORD_QOS), so a short keep-last writer
# history loses nothing for them, and, unlike KEEP_ALL, an observer
# that reads slowly (``ros2 topic echo``, a plotting tool) cannot stall the writer: it
# just misses samples. The recorder does not read these topics: it gets every message
# from the record blocks (RECORD_QOS below), so "nothing lost" no longer depends on them.
DATA_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=10,
                      reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.VOLATILE)
# /clock as ROS 2 publishes it elsewhere is best effort; ours is reliable like the data.
CLOCK_QOS = DATA_QOS
# The record blocks: reliable and KEEP_ALL (the recorder must get every block; a block
# carries many messages, so this stream is a few messages per second per node).
RECORD_QOS = QoSProfile(history=HistoryPolicy.KEEP_ALL, depth=RECORD_QUEUE_DEPTH,
                        reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.VOLATILE)

# /diagnostics: statuses are few but each one matters (a fault, the final counts), and a
# node reports as soon as it configures, possibly before DDS has matched its writer with
# the recorder's new reader. Transient-local keeps the last statuses for a reader that
# matches late, so none is lost; volatile readers (ros2 topic echo) still match.
DIAGNOSTICS_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=100,
                             reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL)

TOPIC_RECORD = f"{NAMESPACE}/record"
TOPIC_SETPOINTS = f"{NAMESPACE}/setpoints"

# The orchestrator's pause / resume / step of a lockstep run, to the plant
# (std_msgs/msg/Int64: RUN_RESUME, RUN_PAUSE, or N > 0 steps while paused). A control
# channel, not data: outside TOPICS and not in the bag; the plant's statuses on
# /diagnostics (STATUS_PAUSED, KEY_PAUSED) say what it did, and those are recorded.
# Transient-local: a request sent before the plant has subscribed (a pause while the run
# starts up) reaches it when it does, in order with the later ones.
TOPIC_RUN_CONTROL = f"{NAMESPACE}/run_control"
RUN_CONTROL_TYPE = "std_msgs/msg/Int64"
RUN_CONTROL_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=100,
                             reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL)
RUN_RESUME = -1
RUN_PAUSE = 0


@dataclass(frozen=True)
class Topic:
    """One row of the graph contract (:data:`TOPICS`)."""
    name: str
    type: str                        # "pkg/msg/Type"
    qos: str                         # "data", "record" or "diagnostics" (:data:`QOS`)
    publisher: str                   # the node that publishes it ("every node" for /diagnostics)
    subscribers: tuple               # the graph's nodes that read it (the orchestrator waits for them)
    rate: str                        # for the README and docs/design.md
    fields: tuple = ()               # the numeric fields its readers take in place (fast layout),
                                     # after the stamp; () if no node reads it in place
    recorded: str = "block"          # "block": in its publisher's record blocks; "direct": subscribed
    carrier: str = "own"             # how its in-graph readers get it: "own" topic, or "setpoints": inside
                                     # the planner's setpoint blocks (its own topic is for observers)


QOS = {"data": DATA_QOS, "record": RECORD_QOS, "diagnostics": DIAGNOSTICS_QOS}

# The graph contract: every topic, once. The nodes take names, QoS and fast layouts from
# here; the orchestrator waits for these pairs and tells the recorder what to record; the
# README's and docs/design.md's topic tables are this table (test/test_docs.py, test_graph_run.py).
TOPICS = (
    Topic(TOPIC_CLOCK, "rosgraph_msgs/msg/Clock", "data", "plant", ("planner",),
          "every `clock_every_n_steps`-th step: 10 (100 Hz) by default", ("clock.sec", "clock.nanosec")),
    Topic(TOPIC_JOINT_STATES, "sensor_msgs/msg/JointState", "data", "plant", ("pmac",), "per step",
          ("position", "velocity", "effort")),
    Topic(TOPIC_LOAD_CELL, "geometry_msgs/msg/WrenchStamped", "data", "plant", ("dsp",), "per step",
          ("wrench.force.z",)),
    Topic(TOPIC_PLATFORM_POSE, "geometry_msgs/msg/PoseStamped", "data", "plant", (), "per step",
          ("pose.position.x", "pose.position.y", "pose.position.z", "pose.orientation.x", "pose.orientation.y",
           "pose.orientation.z", "pose.orientation.w")),
    Topic(TOPIC_SLIDER_REFERENCE, "sensor_msgs/msg/JointState", "data", "planner", ("pmac",),
          "per step, 41-100 steps ahead; pmac takes it from the setpoint blocks", ("position", "velocity"),
          carrier="setpoints"),
    Topic(TOPIC_FORCE_SETPOINT, "pusupu_msgs/msg/ForceDistribution", "data", "planner", ("dsp",),
          "per step, 41-100 steps ahead; dsp takes it from the setpoint blocks",
          ("step", "method", "branch_force", "constraint_torque", "generalized_force", "condition_number",
           "residual"), carrier="setpoints"),
    Topic(TOPIC_PMAC_COMMAND, "pusupu_msgs/msg/AxisCommand", "data", "pmac", ("plant",), "per step",
          ("step", "mode", "command")),
    Topic(TOPIC_DSP_COMMAND, "pusupu_msgs/msg/AxisCommand", "data", "dsp", ("plant",), "per step",
          ("step", "mode", "command")),
    Topic(TOPIC_PMAC_STATE, "pusupu_msgs/msg/ControllerState", "data", "pmac", (),
          "every `state_every_n_steps`-th step: 10 (100 Hz) by default",
          ("step", "reference", "measured", "error", "output", "saturated")),
    Topic(TOPIC_DSP_STATE, "pusupu_msgs/msg/ControllerState", "data", "dsp", (),
          "every `state_every_n_steps`-th step: 10 (100 Hz) by default",
          ("step", "reference", "measured", "error", "output", "saturated")),
    Topic(TOPIC_DIAGNOSTICS, "diagnostic_msgs/msg/DiagnosticArray", "diagnostics", "every node", ("recorder",),
          "on events; plant every 0.25 s wall, recorder every 1 s wall", recorded="direct"),
    Topic(TOPIC_SETPOINTS, "pusupu_msgs/msg/RecordBlock", "record", "planner", ("pmac", "dsp", "recorder"),
          "one block per `record_block_steps` steps (50), 41-100 steps ahead", recorded="no"),
    Topic(TOPIC_RECORD, "pusupu_msgs/msg/RecordBlock", "record", "plant, pmac, dsp", ("recorder",),
          "one block per `record_block_steps` steps (50) per node, and at the end", recorded="no"),
)
TOPIC = {t.name: t for t in TOPICS}

# type strings of every recorded topic (name -> "pkg/msg/Type"), in the table's order
TOPIC_TYPES = {t.name: t.type for t in TOPICS if t.recorded != "no"}
# the topics the recorder gets from the record blocks / subscribes to directly
BLOCK_TOPICS = [t.name for t in TOPICS if t.recorded == "block"]
# the topics whose messages travel inside the planner's setpoint blocks (no DDS topic of their own)
SETPOINT_TOPICS = [t.name for t in TOPICS if t.carrier == "setpoints"]
# where the recorder takes record blocks from
BLOCK_SOURCES = (TOPIC_RECORD, TOPIC_SETPOINTS)
DIRECT_TOPICS = [t.name for t in TOPICS if t.recorded == "direct"]

# The graph's expected wiring: topic -> (publishing node, subscribing nodes). The
# orchestrator waits until every one of these pairs is in the graph before the plant
# starts. The record topic has four publishers; it is listed once per publisher there.
GRAPH = {t.name: (t.publisher, t.subscribers) for t in TOPICS
         if t.subscribers and t.carrier == "own" and t.name not in (TOPIC_DIAGNOSTICS, TOPIC_RECORD)}
RECORD_PUBLISHERS = ("plant", "pmac", "dsp")

# /diagnostics: the statuses and keys the orchestrator and the analysis read (one
# definition for the nodes that write them and the code that reads them)
STATUS_CONFIGURED = "configured"
STATUS_RUN_COMPLETE = "run complete"
STATUS_COUNTS_NAME = "counts"          # the recorder's counts status: name "recorder: counts"
KEY_STEP = "step"
KEY_T_S = "t_s"
# the plant held at KEY_STEP by a pause ("true"/"false"), in every status; STATUS_PAUSED
# when a hold starts, STATUS_RESUMED when a resume ends it
KEY_PAUSED = "paused"
STATUS_PAUSED = "paused"
STATUS_RESUMED = "resumed"
KEY_SUBSTEPS = "substeps"
# the plant's configured status: the load-cell noise it starts with, 1 sigma [N] (a bag
# alone then tells the noise its summary reports)
KEY_LOAD_CELL_NOISE = "load_cell_noise_std_N"
KEY_LOAD_CELL_CLIPPED = "load_cell_clipped"   # the plant's load-cell readings beyond its range so far
# plant's, pmac's and dsp's configured status: the scheduling the process runs under
# (pusupu_common.realtime.apply_priority)
KEY_SCHEDULING = "scheduling"
RECORDED_PREFIX = "recorded "
# an ERROR status's cause, as a key-value (never read from the message text): the plant's
# command timeout makes the orchestrator look for the node that stalled the lockstep
KEY_FAULT = "fault"
FAULT_COMMAND_TIMEOUT = "command_timeout"
# the plant's timing keys (pusupu_common.realtime.TickTiming; docs/design.md §3.6): real
# time's servo loop (late ticks, lateness against each tick's deadline, lag behind the
# schedule) and lockstep's, where nothing can be late (the steps, each one's round trip)
TIMING_KEYS_REALTIME = ("ticks", "late_ticks", "late_pmac", "late_dsp", "max_consecutive_late",
                        "lateness_median_us", "lateness_p99_us", "lateness_max_us", "lag_s", "lag_max_s")
TIMING_KEYS_LOCKSTEP = ("ticks", "round_trip_median_us", "round_trip_p99_us", "round_trip_max_us")


def timing_keys(realtime: bool) -> tuple[str, ...]:
    """The plant's timing keys in real time or in lockstep."""
    return TIMING_KEYS_REALTIME if realtime else TIMING_KEYS_LOCKSTEP


COUNT_PREFIX = "published "
# the stamp of a message with a std_msgs/Header, as CdrTemplate field paths
STAMP_FIELDS = ("header.stamp.sec", "header.stamp.nanosec")


class CountedDiagnostics:
    """Mixin for a ManagedNode that counts what it publishes, per topic, in
    ``self.published`` (``/diagnostics`` included). ``diagnose(..., with_counts=True)``
    adds the counts as key-values ``"published TOPIC": n`` (this message included), which
    is how the orchestrator learns the published counts (the node's final status, sent
    on deactivate)."""

    def __init__(self, *args, **kwargs):
        self.published: dict[str, int] = {}
        super().__init__(*args, **kwargs)

    def count(self, topic: str) -> None:
        pub = self.published
        pub[topic] = pub.get(topic, 0) + 1

    def diagnose(self, level, message, values=None, name=None, with_counts: bool = False):
        self.count(TOPIC_DIAGNOSTICS)
        if with_counts:
            values = {**(values or {}), **{COUNT_PREFIX + t: n for t, n in sorted(self.published.items())}}
        return super().diagnose(level, message, values, name)


def counts_of(status) -> dict[str, int]:
    """The ``published TOPIC`` counts carried by a DiagnosticStatus (empty if none)."""
    return {kv.key[len(COUNT_PREFIX):]: int(kv.value) for kv in status.values if kv.key.startswith(COUNT_PREFIX)}


def step_of_ns(ns: int, dt_ns: int) -> int:
    """The step index of a time [ns]; refuses a time that is not on the step grid."""
    k, rest = divmod(ns, int(dt_ns))
    if rest:
        raise InputError("message stamp [ns]", ns, f"a multiple of the control period {dt_ns} ns")
    return int(k)


def stamp_ns(stamp: Time) -> int:
    return int(stamp.sec) * 1_000_000_000 + int(stamp.nanosec)


def step_of(stamp: Time, dt_ns: int) -> int:
    """The step index of a stamp; refuses a stamp that is not on the step grid."""
    return step_of_ns(stamp_ns(stamp), dt_ns)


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


# --------------------------------------------------------------------------- CDR fast path
#
# Converting a Python message to its C struct and serializing it costs ~14 us per
# publish from rclpy, and taking a message as a Python object (deserialize + build the
# nested message objects) ~18 us more than taking its bytes (measured with two
# processes on this machine). Every lockstep topic has a fixed layout per run (the
# same strings and array lengths every step), so a node can serialize once and patch
# only the numbers: :class:`CdrTemplate`. The bytes are the CDR message rclpy would
# publish (checked at construction against ``serialize_message`` with random numbers,
# and by the tests, rosbags included); a message whose layout differs from the template
# is decoded the normal way.

import random as _random
from collections import namedtuple as _namedtuple
import struct as _struct

_PRIMITIVES = {"boolean": "?", "octet": "B", "uint8": "B", "int8": "b", "char": "B", "int16": "h",
               "uint16": "H", "int32": "i", "uint32": "I", "int64": "q", "uint64": "Q",
               "float": "f", "double": "d"}


def _align(pos: int, n: int) -> int:
    return pos + (-pos) % n


def _cdr_layout(msg, prefix: str, pos: int, numbers: dict, fixed: list) -> int:
    """Walk ``msg``'s fields in CDR (XCDR1) order from ``pos`` (relative to the end of
    the 4-byte encapsulation): ``numbers[path] = (offset, code, count)`` for every
    primitive or primitive array, ``fixed`` gets the (start, end) byte ranges of the
    string and sequence-length parts (constant for a template)."""
    for name, t in msg.get_fields_and_field_types().items():
        v = getattr(msg, name)
        path = prefix + name
        if t in _PRIMITIVES:
            size = _struct.calcsize(_PRIMITIVES[t])
            pos = _align(pos, size)
            numbers[path] = (pos + 4, _PRIMITIVES[t], 0)
            pos += size
        elif t == "string":
            pos = _align(pos, 4)
            end = pos + 4 + len(v.encode()) + 1
            fixed.append((pos + 4, end + 4))
            pos = end
        elif t.startswith("sequence<") or t.endswith("]"):
            if t.startswith("sequence<"):
                inner = t[len("sequence<"):-1].split(",")[0].strip()
                pos = _align(pos, 4)
                fixed.append((pos + 4, pos + 8))
                pos += 4
            else:
                inner = t[:t.index("[")]
            n = len(v)
            if inner == "string":
                for s in v:
                    pos = _align(pos, 4)
                    end = pos + 4 + len(s.encode()) + 1
                    fixed.append((pos + 4, end + 4))
                    pos = end
            elif inner in _PRIMITIVES:
                size = _struct.calcsize(_PRIMITIVES[inner])
                if n:           # no alignment for zero elements (CDR); an empty array has
                    pos = _align(pos, size)      # no numbers (count 0 would read as a scalar)
                    numbers[path] = (pos + 4, _PRIMITIVES[inner], n)
                pos += size * n
            else:
                raise InputError("CDR template field", path, "primitive, string or arrays of them")
        elif "/" in t:
            pos = _cdr_layout(v, path + ".", pos, numbers, fixed)
        else:
            raise InputError("CDR template field", f"{path}: {t}", "a known ROS 2 field type")
    return pos


def _set_path(msg, path: str, value) -> None:
    *parents, leaf = path.split(".")
    for p in parents:
        msg = getattr(msg, p)
    setattr(msg, leaf, value)


class CdrTemplate:
    """Serialized bytes of a message whose strings and array lengths are fixed, with
    the numbers patched in per publish (:meth:`encode`) or read back (:meth:`decode`).

    Args:
        template: a message of the type, with its strings and arrays of the lengths
            every message will have (the number values do not matter).
        fields: dotted paths of the numeric fields :meth:`encode` takes / :meth:`decode`
            returns, in that order (``"header.stamp.sec"``, ``"position"``...); an array
            field takes / gives a sequence of its fixed length.
    """

    def __init__(self, template, fields: list[str]):
        from rclpy.serialization import serialize_message
        self._type = type(template)
        self._serialize = serialize_message
        raw = bytes(serialize_message(template))
        numbers: dict = {}
        fixed: list = []
        size = _cdr_layout(template, "", 0, numbers, fixed)
        if raw[:2] != b"\x00\x01" or size + 4 > len(raw):
            raise InputError("CDR template", self._type.__name__, "little-endian CDR of the expected size")
        # The message is the CDR stream's size + 4 bytes. serialize_message can hand back
        # more: rmw_fastrtps sets the length to its size estimate, which aligns an empty
        # float64 sequence to 8 although Fast-CDR (rightly, per the CDR rules) writes no
        # padding for zero elements; the extra bytes are not part of the message, and a
        # strict reader (rosbags) refuses them. So the template is cut to the stream.
        raw = raw[:size + 4]
        # the bytes that carry information: encapsulation, strings, sequence lengths and
        # numbers; the alignment padding between them is left as it is by the serializer
        # (whatever its buffer held), here it is zero
        self._significant = [(0, 4)] + [(a, b) for a, b in fixed] + [
            (off, off + _struct.calcsize("<" + (c * n if n else c))) for off, c, n in numbers.values()]
        buf = bytearray(len(raw))
        for a, b in self._significant:
            buf[a:b] = raw[a:b]
        self._template = bytes(buf)
        self._buf = buf
        missing = [f for f in fields if f not in numbers]
        if missing:
            raise InputError("CDR template fields", missing, "numeric fields of " + self._type.__name__)
        self.fields = list(fields)
        # decode gives a named tuple: values.position, values.wrench_force_z, ...
        self._named = _namedtuple(f"{self._type.__name__}Values", [f.replace(".", "_") for f in fields])
        self._counts = [numbers[f][2] for f in fields]
        self._structs = [(_struct.Struct("<" + (c * n if n else c)), off) for off, c, n in (numbers[f] for f in fields)]
        self._fixed = [(a, b, self._template[a:b]) for a, b in fixed]
        self._length = len(self._template)
        # the byte layout, for readers that take many messages at once (numpy gathers,
        # pusupu_bag.reader.read_columns): the message's length, the (start, end, bytes)
        # ranges every message of the layout has unchanged, and where each numeric field
        # is: path -> (byte offset, struct code, element count; 0 for a scalar)
        self.length = self._length
        self.fixed_bytes = tuple(self._fixed)
        self.field_offsets = dict(numbers)
        self._self_check(template)

    def _self_check(self, template) -> None:
        """Random numbers through :meth:`encode` must give serialize_message's bytes,
        and :meth:`decode` must give them back."""
        import copy
        rnd = _random.Random(12345)
        msg = copy.deepcopy(template)
        values = []
        for f, (st, _), n in zip(self.fields, self._structs, self._counts):
            code = st.format[-1]
            def one():
                if code == "d" or code == "f":
                    return rnd.uniform(-1e3, 1e3) if code == "d" else float(_struct.unpack("<f", _struct.pack("<f", rnd.uniform(-10, 10)))[0])
                if code == "?":
                    return rnd.random() < 0.5
                return rnd.randrange(0, 120)
            v = [one() for _ in range(n)] if n else one()
            values.append(v)
            _set_path(msg, f, v)
        mine, theirs = self.encode(*values), bytes(self._serialize(msg))
        if len(mine) > len(theirs) or any(mine[a:b] != theirs[a:b] for a, b in self._significant):
            raise RuntimeError(f"CDR template of {self._type.__name__}: encoding differs from serialize_message")
        back = self.decode(self.encode(*values))
        if back is None or [list(b) if n else b for b, n in zip(back, self._counts)] != values:
            raise RuntimeError(f"CDR template of {self._type.__name__}: decoding differs")

    def encode(self, *values) -> bytes:
        """The serialized message with these numbers (one per field, in order)."""
        buf = self._buf
        for (st, off), n, v in zip(self._structs, self._counts, values):
            if n:
                st.pack_into(buf, off, *v)
            else:
                st.pack_into(buf, off, v)
        return bytes(buf)

    def decode(self, data: bytes):
        """The numbers of a serialized message (a named tuple of the fields, dots as
        underscores; tuples for arrays), or None when its
        layout (length, strings, sequence lengths) is not the template's."""
        if not self._length <= len(data) <= self._length + 8:   # + trailing padding (see __init__)
            return None
        for a, b, ref in self._fixed:
            if data[a:b] != ref:
                return None
        return self._named._make([st.unpack_from(data, off) if n else st.unpack_from(data, off)[0]
                                  for (st, off), n in zip(self._structs, self._counts)])


# The layout each lockstep publisher gives its topic (strings and array lengths), used by
# the publisher to encode and by the subscribers to decode (one source for both sides).
def layout_of(topic: str, **kw):
    """A template message of ``topic`` as its lockstep publisher fills it (numbers zero).
    ``/pusupu/*/state`` take ``controller=NAME``."""
    from geometry_msgs.msg import PoseStamped, WrenchStamped
    from rosgraph_msgs.msg import Clock
    from sensor_msgs.msg import JointState
    from pusupu_msgs.msg import AxisCommand, ControllerState, ForceDistribution
    n6 = [0.0] * 6
    if topic == TOPIC_CLOCK:
        return Clock()
    if topic == TOPIC_JOINT_STATES:
        return JointState(name=list(AXIS_NAMES), position=n6, velocity=n6, effort=n6)
    if topic == TOPIC_SLIDER_REFERENCE:
        return JointState(name=list(AXIS_NAMES), position=n6, velocity=n6)
    if topic == TOPIC_LOAD_CELL:
        m = WrenchStamped()
        m.header.frame_id = "branch_6_load_cell"
        return m
    if topic == TOPIC_PLATFORM_POSE:
        m = PoseStamped()
        m.header.frame_id = "base"
        return m
    if topic == TOPIC_FORCE_SETPOINT:
        return ForceDistribution()
    names = {TOPIC_PMAC_COMMAND: POSITION_AXIS_NAMES, TOPIC_PMAC_STATE: POSITION_AXIS_NAMES,
             TOPIC_DSP_COMMAND: [FORCE_AXIS_NAME], TOPIC_DSP_STATE: [FORCE_AXIS_NAME]}[topic]
    z = [0.0] * len(names)
    if topic in (TOPIC_PMAC_COMMAND, TOPIC_DSP_COMMAND):
        mode = AxisCommand.MODE_SPEED if topic == TOPIC_PMAC_COMMAND else AxisCommand.MODE_TORQUE
        return AxisCommand(mode=mode, axis_names=list(names), command=z)
    return ControllerState(controller=kw["controller"], axis_names=list(names), reference=z, measured=z,
                           error=z, output=z)


def template_of(topic: str, **kw) -> CdrTemplate:
    """The fast layout of ``topic`` (:data:`TOPICS`): its stamp fields, then its
    ``fields``; the publisher encodes with it and every in-loop subscriber decodes."""
    stamp = () if topic == TOPIC_CLOCK else STAMP_FIELDS
    return CdrTemplate(layout_of(topic, **kw), [*stamp, *TOPIC[topic].fields])


class LayoutError(InputError):
    """A lockstep message whose bytes are not its topic's fast layout: the publisher and
    the subscriber disagree on the contract. Refused loudly (a fault), never decoded by a
    slower fallback that would hide the drift."""


def decode_strict(tpl: CdrTemplate, topic: str, data: bytes):
    """``tpl.decode(data)``, or :class:`LayoutError` naming the topic."""
    v = tpl.decode(data)
    if v is None:
        raise LayoutError(f"message on {topic}", f"{len(data)} bytes",
                          f"the fast layout of lockstep.TOPICS ({tpl._length} bytes, the template's strings "
                          "and array lengths)")
    return v


# --------------------------------------------------------------------------- record blocks
#
# Every message a node publishes on a lockstep topic is also appended, as the same bytes,
# to its record block; the block goes to the recorder on TOPIC_RECORD every
# ``record_block_steps`` steps and whenever the node stops (deactivate, fault, exit).
# pusupu_msgs/RecordBlock in XCDR1, encoded and decoded here by hand (one struct call per
# array); test_graph_run checks both against rclpy's serialization.

_U32 = _struct.Struct("<I")


def _cdr_array(out: bytearray, code: str, values) -> None:
    """A sequence of primitives; positions are relative to the end of the encapsulation."""
    out += bytes((-(len(out) - 4)) % 4)
    out += _U32.pack(len(values))
    if values:          # an empty sequence has no element to align (the CDR stream Fast CDR
        # reads; rclpy's serialize_message pads as if aligned: its size estimate, docs/design.md §12)
        out += bytes((-(len(out) - 4)) % _struct.calcsize(code))
        out += _struct.pack(f"<{len(values)}{code}", *values)


def encode_record_block(node: str, topics: list[str], index: list[int], log_time_ns: list[int],
                        sizes: list[int], data: bytes) -> bytes:
    out = bytearray(b"\x00\x01\x00\x00")
    b = node.encode()
    out += _U32.pack(len(b) + 1) + b + b"\x00"
    out += bytes((-(len(out) - 4)) % 4)
    out += _U32.pack(len(topics))
    for t in topics:
        out += bytes((-(len(out) - 4)) % 4)
        b = t.encode()
        out += _U32.pack(len(b) + 1) + b + b"\x00"
    _cdr_array(out, "H", index)
    _cdr_array(out, "q", log_time_ns)
    _cdr_array(out, "I", sizes)
    out += bytes((-(len(out) - 4)) % 4)
    out += _U32.pack(len(data)) + data
    return bytes(out)


def decode_record_block(data) -> tuple[str, list[tuple[str, int, bytes]]]:
    """(node, [(topic, log_time_ns, serialized bytes), ...]) of a RecordBlock's bytes."""
    mv = memoryview(data)
    if bytes(mv[:2]) != b"\x00\x01":
        raise InputError("RecordBlock encapsulation", bytes(mv[:4]), "little-endian CDR")
    pos = 4

    def string():
        nonlocal pos
        pos += (-(pos - 4)) % 4
        n = _U32.unpack_from(mv, pos)[0]
        s = bytes(mv[pos + 4:pos + 3 + n]).decode()
        pos += 4 + n
        return s

    def array(code):
        nonlocal pos
        pos += (-(pos - 4)) % 4
        n = _U32.unpack_from(mv, pos)[0]
        pos += 4
        size = _struct.calcsize(code)
        if n:
            pos += (-(pos - 4)) % size
        v = _struct.unpack_from(f"<{n}{code}", mv, pos)
        pos += n * size
        return v

    node = string()
    pos += (-(pos - 4)) % 4
    n_topics = _U32.unpack_from(mv, pos)[0]
    pos += 4
    topics = [string() for _ in range(n_topics)]
    index, times, sizes = array("H"), array("q"), array("I")
    pos += (-(pos - 4)) % 4
    n = _U32.unpack_from(mv, pos)[0]
    pos += 4
    if not (len(index) == len(times) == len(sizes)) or sum(sizes) != n or pos + n > len(mv):
        raise InputError("RecordBlock", f"{len(index)} messages, {n} bytes", "consistent sizes")
    out, off = [], pos
    for i, t, s in zip(index, times, sizes):
        out.append((topics[i], t, bytes(mv[off:off + s])))
        off += s
    return node, out


class RecordBuffer:
    """A node's record block being filled: :meth:`add` each published message (its bytes
    and sim time), :meth:`flush` publishes the block (if not empty) and starts a new one."""

    def __init__(self, node: str, publisher, block_steps: int):
        self.node, self._pub, self.block_steps = node, publisher, int(block_steps)
        self._topics: list[str] = []
        self._topic_idx: dict[str, int] = {}
        self._clear()
        self.blocks = 0

    def _clear(self):
        self._index, self._times, self._sizes, self._data = [], [], [], bytearray()

    def add(self, topic: str, data: bytes, log_time_ns: int) -> None:
        i = self._topic_idx.get(topic)
        if i is None:
            i = self._topic_idx[topic] = len(self._topics)
            self._topics.append(topic)
        # padded to a multiple of 4 bytes, as DDS delivers a payload to a subscriber: the
        # bag holds what a reader of the topic receives (and a replay of it re-records to
        # the same bytes)
        pad = -len(data) % 4
        self._index.append(i)
        self._times.append(log_time_ns)
        self._sizes.append(len(data) + pad)
        self._data += data
        if pad:
            self._data += bytes(pad)

    def __len__(self) -> int:
        return len(self._index)

    def flush(self) -> None:
        if not self._index:
            return
        self._pub.publish(encode_record_block(self.node, self._topics, self._index, self._times, self._sizes,
                                              bytes(self._data)))
        self.blocks += 1
        self._clear()

    def flush_and_wait(self, timeout_s: float = 2.0) -> None:
        """Flush, then wait (bounded) until the recorder acknowledged it (a node that
        stops right after must not take its last block down with its writer)."""
        from rclpy.duration import Duration
        self.flush()
        try:
            self._pub.wait_for_all_acked(Duration(nanoseconds=int(timeout_s * 1e9)))
        except Exception:  # noqa: BLE001 - a context that is going down: nothing more to do
            pass


def topic_table_markdown() -> str:
    """The README's topic table, from :data:`TOPICS`."""
    def text(q):
        hist = f"keep-last {q.depth}" if q.history == HistoryPolicy.KEEP_LAST else f"keep-all (depth {q.depth})"
        return f"{q.reliability.name.lower().replace('_', ' ')}, {hist}, {q.durability.name.lower().replace('_', '-')}"
    qos_text = {k: text(q) for k, q in QOS.items()}
    rows = ["| topic | type | publisher | subscribers | rate | QoS | recorded |", "|---|---|---|---|---|---|---|"]
    for t in TOPICS:
        rec = {"block": "from its publisher's blocks", "direct": "subscribed", "no": "no (carries the others)"}
        name = f"`{t.name}`" if t.carrier == "own" else f"`{t.name}` (also in `{TOPIC_SETPOINTS}`)"
        rows.append(f"| {name} | {t.type} | {t.publisher} | {', '.join(t.subscribers) or '(observers)'} | "
                    f"{t.rate} | {qos_text[t.qos]} | {rec[t.recorded]} |")
    return "\n".join(rows)
