"""Reading bags back, decoded: ``{topic: [(log_time_ns, message), ...]}`` with mcap's
ROS 2 decoder (``mcap_ros2.decoder.DecoderFactory``) for the messages, and numpy arrays
of decoded message streams by header stamp.

A bag is a directory (``metadata.yaml`` + ``*.mcap``) or a single ``.mcap`` file
(:func:`pusupu_bag.metadata.mcap_files`). Reading is linear, so it needs no summary.
The records come from :func:`pusupu_bag.fast_mcap_reader.scan_mcap`: a damaged file (cut
short by a crash or a copy, a record that does not parse, a chunk whose CRC does not
match) raises :class:`~pusupu_bag.fast_mcap_reader.BagDamagedError`, which names the
file, the byte offset and the record; with ``recover=True`` the reader returns every
message of every intact chunk before the damage instead and reports it in
:attr:`BagContents.truncated` / ``.damage``. ``pusupu bag repair``
(:mod:`pusupu_bag.repair`) writes a complete bag from it. Numeric columns of a long
bag, without a decoded message per sample: :mod:`pusupu_bag.columns`.
"""

from __future__ import annotations

import struct
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Iterable, Iterator

import numpy as np
from mcap.exceptions import McapError
from mcap.reader import make_reader
from mcap.records import Channel, Message, Schema
from mcap_ros2.decoder import DecoderFactory

from pusupu_common.validation import InputError

from pusupu_bag.fast_mcap_reader import BagDamagedError, ScanReport, scan_mcap
from pusupu_bag.metadata import mcap_files

# --------------------------------------------------------------------------- decoded reading

@dataclass
class BagContents:
    """Decoded messages of a bag, per topic in log-time order."""
    messages: dict[str, list[tuple[int, Any]]] = field(default_factory=dict)
    types: dict[str, str] = field(default_factory=dict)   # topic -> schema name
    truncated: bool = False      # True when a file was damaged (read with recover=True)
    error: str = ""              # what the damage was, when truncated
    damage: list[BagDamagedError] = field(default_factory=list)

    def counts(self) -> dict[str, int]:
        return {t: len(m) for t, m in self.messages.items()}


_DECODERS: dict[tuple, Any] = {}


def decoder_for(message_encoding: str, schema: Schema | None):
    """mcap_ros2's decoder for a schema, built once per definition text (building one
    parses the definitions; mcap_ros2 caches per schema id, which is per file)."""
    if schema is None:
        return None
    key = (message_encoding, schema.encoding, schema.name, bytes(schema.data))
    dec = _DECODERS.get(key)
    if dec is None:
        try:
            dec = DecoderFactory().decoder_for(message_encoding, schema)
        except Exception as exc:        # noqa: BLE001 - its parser's own classes (InvalidSpecification,
            # InvalidValue) derive from Exception only, besides the builtins it lets through
            raise InputError(f"schema {schema.name!r}", f"{type(exc).__name__}: {exc}"[:200],
                             "a ros2msg definition the mcap ROS 2 decoder parses") from None
        if dec is None:
            return None
        dec = _DECODERS[key] = _checked_decoder(dec, schema.name)
    return dec


def _checked_decoder(dec, type_name: str):
    """A decoder that raises InputError, naming the type, for bytes its schema does not
    describe (mcap_ros2 raises whatever its reader met: struct.error, IndexError, ...)."""
    def decode(data):
        try:
            return dec(data)
        except (McapError, struct.error, ValueError, KeyError, IndexError, TypeError, OverflowError,
                MemoryError, EOFError, RecursionError) as exc:
            raise InputError(f"message of type {type_name}", f"{len(data)} bytes",
                             f"CDR bytes its schema describes ({type(exc).__name__}: {exc})"[:300]) from None
    return decode


def iter_bag(path: str | Path, topics: Iterable[str] | None = None,
             contents: BagContents | None = None, recover: bool = False) -> Iterator[tuple[str, int, Any]]:
    """Yield ``(topic, log_time_ns, decoded_msg)`` in file order. A damaged file raises
    :class:`BagDamagedError` (after the messages before the damage were yielded); with
    ``recover=True`` the intact messages are yielded and the damage recorded in
    ``contents`` when given."""
    wanted = None if topics is None else set(topics)
    for f in mcap_files(path):
        report = ScanReport(f)
        schemas: dict[int, Schema] = {}
        channels: dict[int, Channel] = {}
        decoders: dict[int, Any] = {}
        for rec in scan_mcap(f, report, recover=recover):
            if isinstance(rec, Schema):
                schemas[rec.id] = rec
            elif isinstance(rec, Channel):
                channels[rec.id] = rec
            elif isinstance(rec, Message):
                channel = channels.get(rec.channel_id)
                if channel is None:
                    raise BagDamagedError(f, -1, "message record", f"channel {rec.channel_id} is never defined")
                if wanted is not None and channel.topic not in wanted:
                    continue
                dec = decoders.get(channel.id)
                if dec is None:
                    schema = schemas.get(channel.schema_id)
                    dec = decoder_for(channel.message_encoding, schema)
                    if dec is None:
                        raise InputError(f"encoding of topic {channel.topic}", channel.message_encoding,
                                         "cdr with a ros2msg schema")
                    decoders[channel.id] = dec
                    if contents is not None:
                        contents.types[channel.topic] = schema.name if schema else ""
                yield channel.topic, rec.log_time, dec(rec.data)
        if report.damage is not None and contents is not None:
            contents.truncated = True
            contents.damage.append(report.damage)
            contents.error = "; ".join(str(d) for d in contents.damage)


def read_bag_contents(path: str | Path, topics: Iterable[str] | None = None,
                      recover: bool = False) -> BagContents:
    """All (or the chosen) topics of a bag, decoded, each sorted by log time; a damaged
    bag raises :class:`BagDamagedError` unless ``recover=True``."""
    contents = BagContents()
    for topic, t, msg in iter_bag(path, topics, contents, recover=recover):
        contents.messages.setdefault(topic, []).append((t, msg))
    for msgs in contents.messages.values():
        msgs.sort(key=lambda tm: tm[0])
    return contents


def read_bag(path: str | Path, topics: Iterable[str] | None = None,
             recover: bool = False) -> dict[str, list[tuple[int, Any]]]:
    """``{topic: [(log_time_ns, decoded_msg), ...]}`` in log-time order."""
    return read_bag_contents(path, topics, recover=recover).messages


def has_summary(mcap_path: str | Path) -> bool:
    """True when an MCAP file was closed properly (footer and summary present)."""
    with open(mcap_path, "rb") as stream:
        try:
            return make_reader(stream).get_summary() is not None
        except McapError:
            return False


# --------------------------------------------------------------------------- arrays

def stamp_ns(msg: Any) -> int:
    """``header.stamp`` of a decoded message in nanoseconds."""
    s = msg.header.stamp
    return int(s.sec) * 1_000_000_000 + int(s.nanosec)


def _stamps_s(msgs: list[tuple[int, Any]]) -> np.ndarray:
    return np.array([stamp_ns(m) for _, m in msgs], dtype=np.int64) / 1e9


def _rows(msgs, getter, width: int | None = None) -> np.ndarray:
    rows = [np.asarray(getter(m), dtype=float) for _, m in msgs]
    if not rows:
        return np.zeros((0, width or 0))
    lengths = {r.shape for r in rows}
    if len(lengths) != 1:
        raise InputError("array length per message", sorted(lengths), "the same length in every message")
    return np.vstack(rows)


def joint_states_to_arrays(msgs: list[tuple[int, Any]]) -> dict[str, np.ndarray]:
    """JointState stream -> ``t_s`` (N,), ``names`` (list), ``position``, ``velocity``,
    ``effort`` (N, n_joints; a field empty in the messages gives shape (N, 0))."""
    names = list(msgs[0][1].name) if msgs else []
    for _, m in msgs:
        if list(m.name) != names:
            raise InputError("JointState names", list(m.name), f"the same names in every message: {names}")
    return {
        "t_s": _stamps_s(msgs), "names": names,
        "position": _rows(msgs, lambda m: m.position, len(names)),
        "velocity": _rows(msgs, lambda m: m.velocity, len(names)),
        "effort": _rows(msgs, lambda m: m.effort, len(names)),
    }


def wrenches_to_arrays(msgs: list[tuple[int, Any]]) -> dict[str, np.ndarray]:
    """WrenchStamped stream -> ``t_s`` (N,), ``force_N`` (N, 3), ``torque_Nm`` (N, 3)."""
    return {
        "t_s": _stamps_s(msgs),
        "force_N": _rows(msgs, lambda m: (m.wrench.force.x, m.wrench.force.y, m.wrench.force.z), 3),
        "torque_Nm": _rows(msgs, lambda m: (m.wrench.torque.x, m.wrench.torque.y, m.wrench.torque.z), 3),
    }

