"""The lockstep topics' bytes: CDR templates (serialize once, patch the numbers) and the
record blocks every node sends the recorder.

Converting a Python message to its C struct and serializing it costs ~14 us per
publish from rclpy, and taking a message as a Python object (deserialize + build the
nested message objects) ~18 us more than taking its bytes (measured with two
processes on this machine). Every lockstep topic has a fixed layout per run (the
same strings and array lengths every step: :data:`pusupu_common.contract.LAYOUTS`), so a
node can serialize once and patch only the numbers: :class:`CdrTemplate`. The bytes are
the CDR message rclpy would publish (checked at construction against
``serialize_message`` with random numbers, and by the tests, rosbags included); a
message whose layout differs from the template is refused (:func:`decode_strict`).
The byte offsets come from :func:`pusupu_common.cdr_layout.cdr_layout`, the walk the
ROS-free bag readers use too.
"""

from __future__ import annotations

import copy
import importlib
import random as _random
import struct as _struct
from collections import namedtuple as _namedtuple

from rclpy.duration import Duration
from rclpy.serialization import serialize_message

from pusupu_common import contract
from pusupu_common.cdr_layout import cdr_layout
from pusupu_common.validation import InputError


def _rclpy_fields(msg):
    """An rclpy message's fields for :func:`cdr_layout`: (name, IDL type, value)."""
    for name, t in msg.get_fields_and_field_types().items():
        yield name, t, getattr(msg, name)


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
        self._type = type(template)
        self._serialize = serialize_message
        raw = bytes(serialize_message(template))
        size, numbers, fixed = cdr_layout(template, _rclpy_fields)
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
        if any(raw[a:b] != ref for a, b, ref in fixed):
            raise InputError("CDR template", self._type.__name__, "strings and lengths where cdr_layout puts them")
        self._significant = [(0, 4)] + [(a, b) for a, b, _ in fixed] + [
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
        self._fixed = list(fixed)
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


# The layout each lockstep publisher gives its topic (strings and array lengths,
# contract.LAYOUTS), used by the publisher to encode and by the subscribers to decode
# (one source for both sides, and for the ROS-free bag readers).
def message_class(type_name: str):
    """The rclpy message class of ``pkg/msg/Type``."""
    pkg, _, name = type_name.split("/")
    return getattr(importlib.import_module(f"{pkg}.msg"), name)


def layout_of(topic: str, **kw):
    """A template message of ``topic`` as its lockstep publisher fills it (numbers zero):
    the strings and array lengths of :data:`pusupu_common.contract.LAYOUTS`.
    ``/pusupu/*/state`` take ``controller=NAME`` (a keyword the type has no field of is
    ignored)."""
    if topic not in contract.LAYOUTS:
        raise InputError("lockstep topic", topic, "one of " + ", ".join(contract.LAYOUTS))
    msg = message_class(contract.TOPIC[topic].type)()
    fields = msg.get_fields_and_field_types()
    values = {**contract.LAYOUTS[topic], **{k: v for k, v in kw.items() if k in fields}}
    for path, v in values.items():
        _set_path(msg, path, [0.0] * v if isinstance(v, int) else (v if isinstance(v, str) else list(v)))
    return msg


def template_of(topic: str, **kw) -> CdrTemplate:
    """The fast layout of ``topic`` (:data:`pusupu_common.contract.TOPICS`): its stamp
    fields, then its ``fields``; the publisher encodes with it and every in-loop
    subscriber decodes."""
    stamp = () if topic == contract.TOPIC_CLOCK else contract.STAMP_FIELDS
    return CdrTemplate(layout_of(topic, **kw), [*stamp, *contract.TOPIC[topic].fields])


class LayoutError(InputError):
    """A lockstep message whose bytes are not its topic's fast layout: the publisher and
    the subscriber disagree on the contract. Refused loudly (a fault), never decoded by a
    slower fallback that would hide the drift."""


def decode_strict(tpl: CdrTemplate, topic: str, data: bytes):
    """``tpl.decode(data)``, or :class:`LayoutError` naming the topic."""
    v = tpl.decode(data)
    if v is None:
        raise LayoutError(f"message on {topic}", f"{len(data)} bytes",
                          f"the fast layout of contract.TOPICS ({tpl._length} bytes, the template's strings "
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

    @property
    def publisher(self):
        """The record-block publisher the blocks go out on."""
        return self._pub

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
        self.flush()
        try:
            self._pub.wait_for_all_acked(Duration(nanoseconds=int(timeout_s * 1e9)))
        except Exception:  # noqa: BLE001 - a context that is going down: nothing more to do
            pass
