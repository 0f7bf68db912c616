"""Bag writer: the bag rosbag2 with its MCAP storage plugin writes, from serialized bytes.

No ROS imports: it takes the CDR bytes a ``raw=True`` subscription hands over (or
``rclpy.serialization.serialize_message``) and writes them unchanged, so it can be
unit-tested without DDS and reused by replay tools.

A bag is a directory ``NAME/`` holding

* ``NAME_0.mcap``: profile ``ros2``; one schema per message type, encoding ``ros2msg``,
  whose data is the full ``.msg`` text of the type followed by every type it depends
  on (rosbag2's layout: each dependency after a line of 80 ``=`` and a line
  ``MSG: pkg/Type``); one channel per topic, message encoding ``cdr``, channel metadata
  ``offered_qos_profiles`` and ``topic_type_hash``; message log time (and publish time)
  = the sim time of the message in nanoseconds; a metadata record ``rosbag2``.
* ``metadata.yaml``: rosbag2 metadata, format version 9 (Jazzy).

Decisions (documented here, see also the recorder node):

* Compression: zstd per chunk by default (``compression="zstd"``), the mcap default and
  what rosbag2's ``zstd_fast`` preset produces; every independent reader (mcap Python,
  Foxglove, ``ros2 bag``) decodes it. ``"lz4"`` and ``"none"`` are accepted.
* Chunk size: 768 KiB uncompressed by default (the mcap C++ writer's default, which
  rosbag2 uses). A chunk is also closed every ``flush_period_s`` seconds of wall time
  (default 1 s) when it holds any message, so a crash loses at most that much.
* Crash safety: every closed chunk is written at once together with a summary section
  and footer for everything so far (:class:`_RollingFile`), which the next chunk
  overwrites; ``metadata.yaml`` is rewritten (atomically) after every flush with the
  counts so far. A recorder killed between two writes leaves a finished MCAP file that
  every reader (mcap seeking or not, rosbags, ``ros2 bag``) opens, holding every message
  of every closed chunk; killed during a write, the file ends in a cut chunk, which
  :func:`pusupu_bringup.bag.read_bag` reports (``recover=True`` reads the rest) and
  ``pusupu bag repair`` mends.
* ``close()`` closes the last chunk, writes the ``rosbag2`` metadata record, the summary
  (schemas, channels, statistics, chunk indexes) and the footer, then the final
  ``metadata.yaml``.
"""

from __future__ import annotations

import copy
import io
import json
import os
import re
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Iterable, Mapping

import struct

import yaml
from mcap.data_stream import RecordBuilder
from mcap.opcode import Opcode
from mcap.records import MessageIndex
from mcap.writer import CompressionType, Writer
from mcap import __version__ as _MCAP_VERSION

from pusupu_common.validation import InputError

ROS_DISTRO = "jazzy"
METADATA_VERSION = 9
SERIALIZATION_FORMAT = "cdr"
LIBRARY = f"pusupu recorder (mcap-python {_MCAP_VERSION})"
DEFAULT_CHUNK_SIZE_BYTES = 768 * 1024
DEFAULT_FLUSH_PERIOD_S = 1.0
_COMPRESSIONS = {"zstd": CompressionType.ZSTD, "lz4": CompressionType.LZ4, "none": CompressionType.NONE}
_SEPARATOR = "=" * 80

# rmw's "infinite" duration as rosbag2 writes it (RMW_DURATION_INFINITE).
_INFINITE = {"sec": 9223372036, "nsec": 854775807}

_PRIMITIVES = frozenset({
    "bool", "byte", "char", "float32", "float64", "int8", "uint8", "int16", "uint16",
    "int32", "uint32", "int64", "uint64", "string", "wstring"})


# --------------------------------------------------------------------------- definitions

def _split_type(type_name: str) -> tuple[str, str]:
    """``pkg/msg/Type`` or ``pkg/Type`` -> (pkg, Type); refuse anything else."""
    parts = type_name.split("/")
    if len(parts) == 3 and parts[1] == "msg":
        return parts[0], parts[2]
    if len(parts) == 2:
        return parts[0], parts[1]
    raise InputError("message type", type_name, "a type name 'pkg/msg/Type', e.g. sensor_msgs/msg/JointState")


def share_dirs() -> list[Path]:
    """Where ``share/<pkg>/msg/*.msg`` are looked up: AMENT_PREFIX_PATH entries, then the
    running interpreter's prefix (the venv, where the PyPI wheels install them)."""
    prefixes = [p for p in os.environ.get("AMENT_PREFIX_PATH", "").split(os.pathsep) if p]
    prefixes.append(sys.prefix)
    out: list[Path] = []
    for p in prefixes:
        d = Path(p) / "share"
        if d.is_dir() and d not in out:
            out.append(d)
    return out


def _msg_file(pkg: str, name: str, suffix: str, dirs: Iterable[Path]) -> Path | None:
    for d in dirs:
        f = d / pkg / "msg" / f"{name}{suffix}"
        if f.is_file():
            return f
    return None


def _dependencies(text: str, pkg: str) -> set[str]:
    """Complex field types used by a ``.msg`` text, as ``pkg/Type``."""
    deps = set()
    for line in text.splitlines():
        line = line.split("#", 1)[0].strip()
        if not line:
            continue
        ftype = line.split()[0]
        base = re.sub(r"\[.*\]$", "", ftype)          # arrays: T[], T[3], T[<=3]
        base = re.sub(r"<=\d+$", "", base)             # bounded strings: string<=10
        if base in _PRIMITIVES:
            continue
        if "/" in base:
            dpkg, dname = _split_type(base)
        else:
            dpkg, dname = pkg, base
        deps.add(f"{dpkg}/{dname}")
    return deps


def message_definition(type_name: str, dirs: Iterable[Path] | None = None) -> str:
    """Full ``ros2msg`` definition text of ``type_name`` with all its dependencies.

    The root type's ``.msg`` text, then for each dependency (depth first, each once,
    dependencies of one type in sorted order) a line of 80 ``=``, ``MSG: pkg/Type`` and
    that type's ``.msg`` text: the layout rosbag2 writes and ROS 2 MCAP readers parse.
    """
    dirs = list(share_dirs() if dirs is None else dirs)
    pkg, name = _split_type(type_name)
    seen: set[str] = {f"{pkg}/{name}"}

    def text_of(p: str, n: str) -> str:
        f = _msg_file(p, n, ".msg", dirs)
        if f is None:
            raise InputError("message type", f"{p}/msg/{n}",
                             "a type whose .msg file is installed under share/<pkg>/msg/ in "
                             + ", ".join(str(d) for d in dirs))
        return f.read_text()

    def expand(p: str, n: str) -> str:
        text = text_of(p, n)
        out = text
        for dep in sorted(_dependencies(text, p)):
            if dep in seen:
                continue
            seen.add(dep)
            dp, dn = dep.split("/")
            out += ("" if out.endswith("\n") else "\n") + f"{_SEPARATOR}\nMSG: {dep}\n" + expand(dp, dn)
        return out

    return expand(pkg, name)


def type_hash(type_name: str, dirs: Iterable[Path] | None = None) -> str:
    """The RIHS01 type hash from ``share/<pkg>/msg/<Type>.json`` ('' when not found)."""
    pkg, name = _split_type(type_name)
    f = _msg_file(pkg, name, ".json", list(share_dirs() if dirs is None else dirs))
    if f is None:
        return ""
    full = f"{pkg}/msg/{name}"
    for entry in json.loads(f.read_text()).get("type_hashes", []):
        if entry.get("type_name") == full:
            return entry.get("hash_string", "")
    return ""


def offered_qos(reliability: str = "reliable", durability: str = "volatile",
                history: str = "keep_last", depth: int = 10) -> dict:
    """One offered QoS profile in rosbag2's metadata version 9 form (strings for policies)."""
    return {
        "history": history, "depth": int(depth), "reliability": reliability,
        "durability": durability, "deadline": dict(_INFINITE), "lifespan": dict(_INFINITE),
        "liveliness": "automatic", "liveliness_lease_duration": dict(_INFINITE),
        "avoid_ros_namespace_conventions": False,
    }


# --------------------------------------------------------------------------- the writer

# libyaml's emitter when PyYAML has it: the same YAML as the pure-Python one for these
# plain mappings (pusupu_bringup/test/test_recorder_bag.py), ~20x faster; metadata.yaml is rewritten at
# every flush, and the pure-Python dump took ~40 ms of the recorder's time per flush.
_YAML_DUMPER = getattr(yaml, "CSafeDumper", yaml.SafeDumper)


def _yaml_dump(data) -> str:
    return yaml.dump(data, Dumper=_YAML_DUMPER, sort_keys=False)


# one MCAP Message record header: opcode, record length, channel id, sequence, log time,
# publish time (the layout mcap.records.Message.write produces, field by field)
_MESSAGE_HEAD = struct.Struct("<BQHIQQ")
_MESSAGE_FIXED = 2 + 4 + 8 + 8


class _FastWriter(Writer):
    """``mcap.writer.Writer`` with a faster :meth:`add_message` for the chunked case:
    the same bytes, statistics, chunk and message indexes as mcap 1.6's own
    ``add_message`` (pinned in requirements.txt; test/test_graph_run.py compares the files byte
    for byte), but the record written with one ``struct.pack`` instead of a Message
    dataclass and five field writes (the recorder's main per-message cost)."""

    def add_message(self, channel_id: int, log_time: int, data: bytes, publish_time: int, sequence: int = 0):
        cb = self._Writer__chunk_builder
        if cb is None:
            return super().add_message(channel_id, log_time, data, publish_time, sequence)
        st = self._Writer__statistics
        if st.message_count == 0:
            st.message_start_time = log_time
        elif log_time < st.message_start_time:
            st.message_start_time = log_time
        if log_time > st.message_end_time:
            st.message_end_time = log_time
        st.channel_message_counts[channel_id] += 1
        st.message_count += 1
        # ChunkBuilder.add_message
        if cb.num_messages == 0:
            cb.message_start_time = log_time
        elif log_time < cb.message_start_time:
            cb.message_start_time = log_time
        if log_time > cb.message_end_time:
            cb.message_end_time = log_time
        index = cb.message_indices.get(channel_id)
        if not index:
            index = cb.message_indices[channel_id] = MessageIndex(channel_id=channel_id, records=[])
        buf = cb.record_writer._buffer
        offset = buf.tell()
        index.records.append((log_time, offset))
        cb.num_messages += 1
        buf.write(_MESSAGE_HEAD.pack(Opcode.MESSAGE, _MESSAGE_FIXED + len(data), channel_id, sequence,
                                     log_time, publish_time))
        buf.write(data)
        if buf.tell() > self._Writer__chunk_size:
            self._Writer__finalize_chunk()


class _RollingFile:
    """Output for ``mcap.writer.Writer`` that keeps the file a complete MCAP file after
    every commit: the writer's records collect in memory; :meth:`commit` writes them,
    followed by a summary section and footer for everything written so far (the
    *trailer*), in one ``pwrite`` at the end of the data; the next commit writes over
    that trailer. So a recorder killed between two commits leaves a file that every
    reader opens as a finished one (seeking with its summary, or linearly to the footer);
    only the messages of the chunk in progress are lost. The final commit (``close``) is
    the writer's own last chunk, summary and footer: the file is byte for byte what
    ``mcap.writer.Writer`` writes to a plain stream."""

    def __init__(self, path: Path):
        self._fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o644)
        self._pos = 0                 # bytes of data committed; the trailer follows them
        self._end = 0                 # length of the file
        self._pending = bytearray()

    def write(self, data) -> int:
        self._pending += data
        return len(data)

    def tell(self) -> int:
        return self._pos + len(self._pending)

    def flush(self) -> None:
        pass

    @property
    def pending(self) -> int:
        return len(self._pending)

    def commit(self, trailer: bytes = b"") -> None:
        out = memoryview(bytes(self._pending) + trailer)
        at = self._pos
        while out.nbytes:
            n = os.pwrite(self._fd, out, at)
            out, at = out[n:], at + n
        self._end = max(self._end, at)
        self._pos += len(self._pending)
        self._pending.clear()

    def close(self) -> None:
        self.commit()
        if self._end > self._pos:     # never the case (the end only grows), but be exact
            os.ftruncate(self._fd, self._pos)
        os.close(self._fd)


class _TrailerStream(io.BytesIO):
    """Collects what ``Writer.finish`` writes, at file offsets from ``start``."""

    def __init__(self, start: int):
        super().__init__()
        self._start = start

    def tell(self) -> int:
        return self._start + super().tell()


def _trailer(writer: Writer, start: int) -> bytes:
    """DataEnd, summary section, footer and magic for what ``writer`` has written so far,
    as ``finish`` would write them at offset ``start``, without changing the writer: a
    shallow copy finishes into a scratch stream (no chunk in progress, its own record
    builder and summary-offset list; schemas, channels, statistics and indexes are only
    read)."""
    clone = copy.copy(writer)
    stream = _TrailerStream(start)
    clone._Writer__stream = stream
    clone._Writer__record_builder = RecordBuilder()
    clone._Writer__summary_offsets = []
    clone._Writer__chunk_builder = None
    clone._Writer__should_close = False
    clone.finish()
    return stream.getvalue()


@dataclass
class TopicInfo:
    """What the bag knows about one topic."""
    name: str
    type: str
    channel_id: int
    offered_qos_profiles: list = field(default_factory=list)
    type_description_hash: str = ""
    message_count: int = 0


@dataclass
class BagSummary:
    """What :meth:`BagWriter.close` returns: where the bag is and what it holds."""
    path: Path
    mcap_path: Path
    message_count: int
    counts: dict[str, int]
    starting_time_ns: int
    duration_ns: int


class BagWriter:
    """Writes a rosbag2-compatible MCAP bag from serialized CDR messages.

    Args:
        bag_dir: the bag directory to create (must not exist, or be empty); the MCAP file
            is ``<bag_dir>/<basename>_0.mcap`` as rosbag2 names it.
        compression: ``"zstd"`` (default), ``"lz4"`` or ``"none"``, per chunk.
        chunk_size_bytes: uncompressed size at which a chunk is closed.
        flush_period_s: wall-clock period after which a non-empty chunk is closed and
            written (bounds what a crash can lose); ``0`` closes one per write.
        custom_data: string key-values for ``metadata.yaml``'s ``custom_data``.
        mcap_name: the MCAP file's name (default ``<bag_dir name>_0.mcap``).

    Use: ``add_topic`` once per topic, ``write`` per message, ``close`` at the end (or
    as a context manager).
    """

    def __init__(self, bag_dir: str | Path, *, compression: str = "zstd",
                 chunk_size_bytes: int = DEFAULT_CHUNK_SIZE_BYTES,
                 flush_period_s: float = DEFAULT_FLUSH_PERIOD_S,
                 custom_data: Mapping[str, str] | None = None, mcap_name: str | None = None):
        if compression not in _COMPRESSIONS:
            raise InputError("compression", compression, "one of " + ", ".join(_COMPRESSIONS))
        if isinstance(chunk_size_bytes, bool) or not isinstance(chunk_size_bytes, int) or chunk_size_bytes < 1:
            raise InputError("chunk_size_bytes", chunk_size_bytes, "an integer >= 1")
        if not (isinstance(flush_period_s, (int, float)) and flush_period_s >= 0):
            raise InputError("flush_period_s", flush_period_s, "a number >= 0 [s]")
        self.path = Path(bag_dir)
        if self.path.exists() and (not self.path.is_dir() or any(self.path.iterdir())):
            raise InputError("bag directory", str(self.path), "a path that does not exist yet (or an empty directory)")
        self.path.mkdir(parents=True, exist_ok=True)
        self.compression = compression
        self.mcap_name = mcap_name or f"{self.path.name}_0.mcap"
        if Path(self.mcap_name).name != self.mcap_name or not self.mcap_name.endswith(".mcap"):
            raise InputError("mcap_name", self.mcap_name, "a file name ending in .mcap, no folders")
        self.mcap_path = self.path / self.mcap_name
        self._custom_data = {str(k): str(v) for k, v in (custom_data or {}).items()}
        self._flush_period_s = float(flush_period_s)
        self._stream = _RollingFile(self.mcap_path)
        self._writer = _FastWriter(self._stream, chunk_size=chunk_size_bytes,
                                   compression=_COMPRESSIONS[compression])
        self._writer.start(profile="ros2", library=LIBRARY)
        self._commit()
        self._schemas: dict[str, int] = {}
        self._topics: dict[str, TopicInfo] = {}
        self._t_min: int | None = None
        self._t_max: int | None = None
        self._total = 0
        self._unflushed = 0
        self._last_flush = time.monotonic()
        self._closed = False
        self._write_metadata()

    # -- topics
    def add_topic(self, topic: str, type_name: str, offered_qos_profiles: list | None = None,
                  definition_dirs: Iterable[Path] | None = None, definition: str | None = None,
                  type_description_hash: str | None = None) -> TopicInfo:
        """Register a topic (channel) and, once per type, its schema. Idempotent for the
        same (topic, type); a topic with a second type is refused. ``definition`` and
        ``type_description_hash`` (a copied bag's own) replace the installed ones."""
        self._check_open()
        if topic in self._topics:
            info = self._topics[topic]
            if info.type != type_name:
                raise InputError(f"type of topic {topic}", type_name, f"the type it was added with, {info.type}")
            return info
        pkg, name = _split_type(type_name)
        full = f"{pkg}/msg/{name}"
        if full not in self._schemas:
            text = message_definition(full, definition_dirs) if definition is None else definition
            self._schemas[full] = self._writer.register_schema(full, "ros2msg", text.encode())
        qos = list(offered_qos_profiles) if offered_qos_profiles is not None else [offered_qos()]
        thash = type_hash(full, definition_dirs) if type_description_hash is None else type_description_hash
        channel_id = self._writer.register_channel(
            topic, SERIALIZATION_FORMAT, self._schemas[full],
            metadata={"offered_qos_profiles": _yaml_dump(qos),
                      "topic_type_hash": thash})
        info = TopicInfo(topic, full, channel_id, qos, thash)
        self._topics[topic] = info
        return info

    @property
    def counts(self) -> dict[str, int]:
        """Messages written per topic so far."""
        return {t: i.message_count for t, i in self._topics.items()}

    @property
    def closed(self) -> bool:
        return self._closed

    # -- messages
    def write(self, topic: str, data: bytes, log_time_ns: int, publish_time_ns: int | None = None) -> None:
        """Append one serialized (CDR) message of an added topic, logged at ``log_time_ns``
        (sim time, ns). Closes and writes the chunk when it is full or ``flush_period_s``
        has passed."""
        self._check_open()
        info = self._topics.get(topic)
        if info is None:
            raise InputError("topic", topic, "a topic added with add_topic: " + ", ".join(self._topics))
        log_time_ns = int(log_time_ns)
        if log_time_ns < 0:
            raise InputError("log_time_ns", log_time_ns, "a time >= 0 [ns]")
        seq = info.message_count          # sequence = messages written before on the topic
        self._writer.add_message(info.channel_id, log_time_ns, data if type(data) is bytes else bytes(data),
                                 log_time_ns if publish_time_ns is None else int(publish_time_ns), seq)
        info.message_count += 1
        self._total += 1
        self._unflushed += 1
        if self._t_min is None:
            self._t_min = self._t_max = log_time_ns
        elif log_time_ns < self._t_min:
            self._t_min = log_time_ns
        elif log_time_ns > self._t_max:
            self._t_max = log_time_ns
        if self._stream.pending:          # the chunk was full and is closed: to the file
            self._commit()
            self._write_metadata()        # the counts of the file as it now is
        if time.monotonic() - self._last_flush >= self._flush_period_s:
            self.flush()

    def _commit(self) -> None:
        """Write the closed chunks with a fresh trailer (see :class:`_RollingFile`)."""
        self._stream.commit(_trailer(self._writer, self._stream.tell()))

    def maybe_flush(self) -> bool:
        """Flush when ``flush_period_s`` of wall time has passed with messages pending."""
        if self._closed or not self._unflushed:
            return False
        if time.monotonic() - self._last_flush >= self._flush_period_s:
            self.flush()
            return True
        return False

    def flush(self) -> None:
        """Close the chunk in progress, hand it to the OS, rewrite ``metadata.yaml``."""
        self._check_open()
        self._writer.flush()
        if self._stream.pending:
            self._commit()
        self._unflushed = 0
        self._last_flush = time.monotonic()
        self._write_metadata()

    def close(self) -> BagSummary:
        """Finish the MCAP file (last chunk, metadata record, summary, footer) and write
        the final ``metadata.yaml``. Safe to call twice."""
        if not self._closed:
            meta = self._metadata()
            self._writer.add_metadata("rosbag2", {
                "serialized_metadata": _yaml_dump(meta),
                "ROS_DISTRO": ROS_DISTRO,
                "serialization_format": SERIALIZATION_FORMAT,
                "library": LIBRARY,
            })
            self._writer.finish()
            self._stream.close()
            self._closed = True
            self._write_metadata()
        return BagSummary(self.path, self.mcap_path, self._total, self.counts,
                          self._t_min or 0, self._duration())

    def __enter__(self) -> "BagWriter":
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    # -- metadata.yaml
    def _check_open(self) -> None:
        if self._closed:
            raise RuntimeError(f"bag {self.path} is closed")

    def _duration(self) -> int:
        return 0 if self._t_min is None else self._t_max - self._t_min

    def _metadata(self) -> dict:
        start = self._t_min or 0
        topics = [{
            "topic_metadata": {
                "name": i.name, "type": i.type, "serialization_format": SERIALIZATION_FORMAT,
                "offered_qos_profiles": i.offered_qos_profiles,
                "type_description_hash": i.type_description_hash,
            },
            "message_count": i.message_count,
        } for i in self._topics.values()]
        return {"rosbag2_bagfile_information": {
            "version": METADATA_VERSION,
            "storage_identifier": "mcap",
            "duration": {"nanoseconds": self._duration()},
            "starting_time": {"nanoseconds_since_epoch": start},
            "message_count": self._total,
            "topics_with_message_count": topics,
            "compression_format": "",   # rosbag2 file/message compression: not used;
            "compression_mode": "",     # MCAP chunk compression is inside the file
            "relative_file_paths": [self.mcap_name],
            "files": [{"path": self.mcap_name,
                       "starting_time": {"nanoseconds_since_epoch": start},
                       "duration": {"nanoseconds": self._duration()},
                       "message_count": self._total}],
            "custom_data": dict(self._custom_data) or None,
            "ros_distro": ROS_DISTRO,
        }}

    def _write_metadata(self) -> None:
        tmp = self.path / ".metadata.yaml.tmp"
        tmp.write_text(_yaml_dump(self._metadata()))
        os.replace(tmp, self.path / "metadata.yaml")


# --------------------------------------------------------------------------- stamps from CDR

def starts_with_header(type_name: str, dirs: Iterable[Path] | None = None) -> bool:
    """True when the type's first field is a ``std_msgs/Header`` (so its CDR bytes start,
    after the 4-byte encapsulation, with the stamp's int32 sec and uint32 nanosec)."""
    pkg, name = _split_type(type_name)
    if (pkg, name) == ("rosgraph_msgs", "Clock"):
        return True          # builtin_interfaces/Time clock: same byte layout at the start
    f = _msg_file(pkg, name, ".msg", list(share_dirs() if dirs is None else dirs))
    if f is None:
        return False
    for line in f.read_text().splitlines():
        line = line.split("#", 1)[0].strip()
        if not line or "=" in line:          # blank, comment, constant
            continue
        return line.split()[0] in ("std_msgs/Header", "std_msgs/msg/Header", "Header")
    return False


def cdr_stamp_ns(data: bytes) -> int:
    """The leading ``builtin_interfaces/Time`` of a CDR message (Header stamp, or a Clock)
    in nanoseconds, read from the bytes without deserializing."""
    if len(data) < 12:
        raise InputError("CDR message length", len(data), "at least 12 bytes (encapsulation + stamp)")
    # encapsulation id: CDR_LE = 0x0001, CDR_BE = 0x0000
    sec, nsec = (_STAMP_LE if data[1] & 1 else _STAMP_BE).unpack_from(data, 4)
    return sec * 1_000_000_000 + nsec


_STAMP_LE = struct.Struct("<iI")
_STAMP_BE = struct.Struct(">iI")
