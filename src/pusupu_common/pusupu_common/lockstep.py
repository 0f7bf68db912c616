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

from .params import DATA_QUEUE_DEPTH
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
DATA_QOS = QoSProfile(history=HistoryPolicy.KEEP_ALL, depth=DATA_QUEUE_DEPTH,
                      reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.VOLATILE)
# /clock as ROS 2 publishes it elsewhere is best effort; ours must not drop a
# tick (the recorder keeps every one), so it is reliable like the data.
CLOCK_QOS = DATA_QOS

# /diagnostics: statuses are few but each one matters (a fault, the final counts), and a
# node reports as soon as it configures, possibly before DDS has matched its writer with
# the recorder's new reader. Transient-local keeps the last statuses for a reader that
# matches late, so none is lost; volatile readers (ros2 topic echo) still match.
DIAGNOSTICS_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=100,
                             reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL)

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
        self._counts = [numbers[f][2] for f in fields]
        self._structs = [(_struct.Struct("<" + (c * n if n else c)), off) for off, c, n in (numbers[f] for f in fields)]
        self._fixed = [(a, b, self._template[a:b]) for a, b in fixed]
        self._length = len(self._template)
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

    def decode(self, data: bytes) -> list | None:
        """The numbers of a serialized message (tuples for arrays), or None when its
        layout (length, strings, sequence lengths) is not the template's."""
        if not self._length <= len(data) <= self._length + 8:   # + trailing padding (see __init__)
            return None
        for a, b, ref in self._fixed:
            if data[a:b] != ref:
                return None
        return [st.unpack_from(data, off) if n else st.unpack_from(data, off)[0]
                for (st, off), n in zip(self._structs, self._counts)]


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
