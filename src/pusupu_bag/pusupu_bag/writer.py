"""Bag writer: the bag rosbag2 with its MCAP storage plugin writes, from serialized bytes.

No ROS imports: it takes the CDR bytes a ``raw=True`` subscription hands over (or
``rclpy.serialization.serialize_message``) and writes them unchanged, so it can be
unit-tested without DDS and reused by replay tools (:func:`message_class`, the one
function that imports a generated message module, does so only when called: the
recorder and the player make their publishers and subscriptions with it).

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
  :func:`pusupu_bag.reader.read_bag` reports (``recover=True`` reads the rest) and
  ``pusupu bag repair`` mends.
* The MCAP writer (:class:`McapWriter`) is the project's own, built on the mcap
  library's public record classes and the MCAP spec (no ``mcap.writer.Writer``
  internals); it writes the same bytes as mcap's ``Writer`` with its defaults for the
  same calls (the tests compare them after every chunk), one ``struct.pack`` per message.
* ``close()`` closes the last chunk, writes the ``rosbag2`` metadata record, the summary
  (schemas, channels, statistics, chunk indexes) and the footer, then the final
  ``metadata.yaml``.
"""

from __future__ import annotations

import importlib
import json
import os
import re
import struct
import sys
import time
import zlib
from dataclasses import dataclass, field
from itertools import chain
from pathlib import Path
from typing import Iterable, Mapping

import lz4.frame
import yaml
import zstandard
from mcap import __version__ as _MCAP_VERSION
from mcap.data_stream import RecordBuilder
from mcap.opcode import Opcode
from mcap.records import (Channel, Chunk, ChunkIndex, DataEnd, Footer, Header, Metadata, MetadataIndex,
                          Schema, Statistics, SummaryOffset)
from mcap.writer import MCAP0_MAGIC

from pusupu_common.validation import InputError

ROS_DISTRO = "jazzy"
METADATA_VERSION = 9
SERIALIZATION_FORMAT = "cdr"
LIBRARY = f"pusupu recorder (mcap-python {_MCAP_VERSION})"
DEFAULT_CHUNK_SIZE_BYTES = 768 * 1024
DEFAULT_FLUSH_PERIOD_S = 1.0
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


def message_class(type_name: str):
    """The generated Python class of ``pkg/msg/Type`` (imports ``pkg.msg``); InputError
    when it is not installed in this environment."""
    pkg, _, name = type_name.split("/")
    try:
        return getattr(importlib.import_module(f"{pkg}.msg"), name)
    except (ImportError, AttributeError):
        raise InputError("message type", type_name, "a message type installed in this environment") from None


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
# plain mappings (pusupu_bag/test/test_recorder_bag.py), ~20x faster; metadata.yaml is rewritten at
# every flush, and the pure-Python dump took ~40 ms of the recorder's time per flush.
_YAML_DUMPER = getattr(yaml, "CSafeDumper", yaml.SafeDumper)


def yaml_dump(data) -> str:
    """YAML text of ``data``, keys in their order, with ``_YAML_DUMPER`` (the text of
    PyYAML's SafeDumper): the bag's metadata.yaml and the channels' QoS metadata."""
    return yaml.dump(data, Dumper=_YAML_DUMPER, sort_keys=False)


# MCAP records (mcap.dev/spec): opcode uint8, record length uint64, then the fields, all
# little-endian. Message (one per message) and MessageIndex (one per chunk and channel,
# an entry per message) are packed here with one struct call each, field order as in the
# spec and as mcap.records writes them (the tests compare the bytes with mcap's own
# Writer); every other record is mcap.records' dataclass written by its public write().
_MESSAGE_HEAD = struct.Struct("<BQHIQQ")       # opcode, length, channel id, sequence, log time, publish time
_pack_message_head = _MESSAGE_HEAD.pack
_OP_MESSAGE = int(Opcode.MESSAGE)
_MESSAGE_FIXED = 2 + 4 + 8 + 8
_MESSAGE_INDEX_HEAD = struct.Struct("<BQHI")   # opcode, length, channel id, byte length of the entries
_FOOTER_HEAD = struct.Struct("<BQQQ")          # opcode, length, summary start, summary offset start
_NO_TIME = 1 << 64                             # above every uint64 time: the first message sets a chunk's start

# what the Chunk record's `compression` field says, and the compressor: zstd at its
# default level 3 and lz4's frame format, as mcap's Writer compresses
_COMPRESSIONS = {"zstd": "zstd", "lz4": "lz4", "none": ""}


def _compressor(compression: str):
    if compression == "zstd":
        return zstandard.ZstdCompressor(level=3).compress
    if compression == "lz4":
        return lz4.frame.compress
    return None


def _record(rec) -> bytes:
    """The bytes of one mcap.records dataclass."""
    b = RecordBuilder()
    rec.write(b)
    return b.end()


class _RollingFile:
    """The MCAP file, kept a complete MCAP file after every commit: records collect in
    memory; :meth:`commit` writes them, followed by a summary section and footer for
    everything written so far (the *trailer*), in one ``pwrite`` at the end of the data;
    the next commit writes over that trailer. So a recorder killed between two commits
    leaves a file that every reader opens as a finished one (seeking with its summary, or
    linearly to the footer); only the messages of the chunk in progress are lost."""

    def __init__(self, path: Path):
        self._fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o644)
        self._pos = 0                 # bytes of data committed; the trailer follows them
        self._tail = 0                # end of the last commit (data and trailer)
        self._end = 0                 # length of the file
        self._pending = bytearray()

    def write(self, data) -> None:
        self._pending += data

    def tell(self) -> int:
        return self._pos + len(self._pending)

    @property
    def pending(self) -> int:
        return len(self._pending)

    def commit(self, trailer: bytes = b"") -> None:
        # one buffer, one pwrite (a copy per chunk: cheap next to its compression); if
        # the write fails (disk full) nothing changes here and the next commit redoes it
        out = memoryview(bytes(self._pending) + trailer)
        done = 0
        while done < len(out):
            done += os.pwrite(self._fd, out[done:], self._pos + done)
        self._tail = self._pos + done
        self._end = max(self._end, self._tail)
        self._pos += len(self._pending)
        self._pending.clear()

    def close(self) -> None:
        if self._end > self._tail:    # a longer trailer before (never, they only grow): cut it
            os.ftruncate(self._fd, self._tail)
        os.close(self._fd)


class McapWriter:
    """A chunked MCAP file written from serialized messages, complete after every chunk.

    The same file as ``mcap.writer.Writer(path, chunk_size, compression)`` with its
    defaults (every index, repeated schemas and channels, statistics, summary offsets,
    summary CRC, no data-section CRC) writes for the same calls, byte for byte
    (pusupu_bag/test/test_recorder_bag.py compares them), built only from the mcap
    library's public record classes and the MCAP spec, and with each closed chunk
    written at once with a trailer (:class:`_RollingFile`). Schemas and channels go into
    the chunk in progress (and the summary); a chunk is closed when its records pass
    ``chunk_size`` bytes, or by :meth:`flush`, unless it holds no message. Statistics are
    counted per chunk, when it is closed: the trailer only ever describes closed chunks.
    """

    def __init__(self, path: Path, *, chunk_size: int, compression: str, profile: str, library: str):
        self._file = _RollingFile(path)
        self._chunk_size = chunk_size
        self._compression = _COMPRESSIONS[compression]
        self._compress = _compressor(compression)
        self._schemas = 0
        self._channels = 0
        self._schema_records = bytearray()       # the summary's groups, serialized once
        self._channel_records = bytearray()
        self._chunk_index_records = bytearray()
        self._metadata_index_records = bytearray()
        self._channel_counts: dict[int, int] = {}    # first-message order, as mcap's Statistics
        self._message_count = 0
        self._start = 0
        self._end = 0
        self._chunk_count = 0
        self._metadata_count = 0
        self.commits = 0                          # how often the file was written
        self._reset_chunk()
        self._file.write(MCAP0_MAGIC)
        self._file.write(_record(Header(profile=profile, library=library)))
        self._commit()

    def _reset_chunk(self) -> None:
        self._chunk = bytearray()
        self._index: dict[int, list[tuple[int, int]]] = {}   # channel -> (log time, offset in chunk)
        self._chunk_start = _NO_TIME
        self._chunk_end = 0

    @property
    def message_count(self) -> int:
        """Messages in the file (closed chunks)."""
        return self._message_count

    # -- records
    def add_schema(self, name: str, encoding: str, data: bytes) -> int:
        self._schemas += 1
        rec = _record(Schema(id=self._schemas, data=data, encoding=encoding, name=name))
        self._schema_records += rec
        self._chunk += rec
        self._maybe_close_chunk()
        return self._schemas

    def add_channel(self, topic: str, message_encoding: str, schema_id: int, metadata: Mapping[str, str]) -> int:
        self._channels += 1
        rec = _record(Channel(id=self._channels, topic=topic, message_encoding=message_encoding,
                              metadata=dict(metadata), schema_id=schema_id))
        self._channel_records += rec
        self._chunk += rec
        self._maybe_close_chunk()
        return self._channels

    def add_message(self, channel_id: int, log_time: int, data: bytes, publish_time: int, sequence: int) -> bool:
        """Append one message to the chunk in progress; True when that closed the chunk
        and wrote it to the file (the recorder's main per-message cost: keep it lean)."""
        chunk = self._chunk
        index = self._index.get(channel_id)
        if index is None:
            index = self._index[channel_id] = []
        index.append((log_time, len(chunk)))
        if log_time < self._chunk_start:
            self._chunk_start = log_time
        if log_time > self._chunk_end:
            self._chunk_end = log_time
        chunk += _pack_message_head(_OP_MESSAGE, _MESSAGE_FIXED + len(data), channel_id, sequence,
                                    log_time, publish_time)
        chunk += data
        if len(chunk) > self._chunk_size:
            self._close_chunk()
            self._commit()
            return True
        return False

    def add_metadata(self, name: str, data: Mapping[str, str]) -> None:
        """A Metadata record in the data section (between chunks), indexed in the summary."""
        rec = _record(Metadata(name=name, metadata=dict(data)))
        self._metadata_index_records += _record(MetadataIndex(offset=self._file.tell(), length=len(rec), name=name))
        self._file.write(rec)
        self._metadata_count += 1

    def flush(self) -> bool:
        """Close the chunk in progress (if it holds a message) and write everything to
        the file with a trailer; True when anything was written."""
        self._close_chunk()
        if not self._file.pending:
            return False
        self._commit()
        return True

    def close(self) -> None:
        """The last chunk, then the final summary and footer (the last trailer)."""
        self._close_chunk()
        self._commit()
        self._file.close()

    # -- chunks and the trailer
    def _maybe_close_chunk(self) -> None:
        if len(self._chunk) > self._chunk_size and self._index:
            self._close_chunk()
            self._commit()

    def _close_chunk(self) -> None:
        if not self._index:                       # no message: schemas/channels stay for the next
            return
        data = bytes(self._chunk)
        packed = data if self._compress is None else self._compress(data)
        start = self._file.tell()
        rec = _record(Chunk(compression=self._compression, data=packed, message_start_time=self._chunk_start,
                            message_end_time=self._chunk_end, uncompressed_crc=zlib.crc32(data),
                            uncompressed_size=len(data)))
        self._file.write(rec)
        index_start = start + len(rec)
        indexes = bytearray()
        offsets = {}
        counts = self._channel_counts
        for channel_id, entries in self._index.items():
            offsets[channel_id] = index_start + len(indexes)
            n = len(entries)
            indexes += _MESSAGE_INDEX_HEAD.pack(Opcode.MESSAGE_INDEX, 6 + 16 * n, channel_id, 16 * n)
            indexes += struct.pack(f"<{2 * n}Q", *chain.from_iterable(entries))
            counts[channel_id] = counts.get(channel_id, 0) + n
            self._message_count += n
        self._file.write(indexes)
        self._chunk_index_records += _record(ChunkIndex(
            message_start_time=self._chunk_start, message_end_time=self._chunk_end,
            chunk_start_offset=start, chunk_length=len(rec), message_index_offsets=offsets,
            message_index_length=len(indexes), compression=self._compression,
            compressed_size=len(packed), uncompressed_size=len(data)))
        if self._chunk_count == 0:
            self._start, self._end = self._chunk_start, self._chunk_end
        else:
            self._start, self._end = min(self._start, self._chunk_start), max(self._end, self._chunk_end)
        self._chunk_count += 1
        self._reset_chunk()

    def _commit(self) -> None:
        self._file.commit(self._trailer(self._file.tell()))
        self.commits += 1

    def _trailer(self, at: int) -> bytes:
        """DataEnd, summary section, footer and magic for the closed chunks, at file
        offset ``at``: what ``mcap.writer.Writer.finish`` writes there."""
        data_end = _record(DataEnd(data_section_crc=0))
        summary_start = at + len(data_end)
        stats = _record(Statistics(
            attachment_count=0, channel_count=self._channels, channel_message_counts=self._channel_counts,
            chunk_count=self._chunk_count, message_count=self._message_count,
            message_end_time=self._end, message_start_time=self._start,
            metadata_count=self._metadata_count, schema_count=self._schemas))
        summary = bytearray()
        offsets = bytearray()
        for opcode, group in ((Opcode.SCHEMA, self._schema_records), (Opcode.CHANNEL, self._channel_records),
                              (Opcode.STATISTICS, stats), (Opcode.CHUNK_INDEX, self._chunk_index_records),
                              (Opcode.ATTACHMENT_INDEX, b""), (Opcode.METADATA_INDEX, self._metadata_index_records)):
            offsets += _record(SummaryOffset(group_opcode=opcode, group_start=summary_start + len(summary),
                                             group_length=len(group)))
            summary += group
        offset_start = summary_start + len(summary)
        summary += offsets
        crc = zlib.crc32(_FOOTER_HEAD.pack(Opcode.FOOTER, 8 + 8 + 4, summary_start, offset_start), zlib.crc32(summary))
        footer = _record(Footer(summary_start=summary_start, summary_offset_start=offset_start, summary_crc=crc))
        return data_end + bytes(summary) + footer + MCAP0_MAGIC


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
        self._writer = McapWriter(self.mcap_path, chunk_size=chunk_size_bytes, compression=compression,
                                   profile="ros2", library=LIBRARY)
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
        commits = self._writer.commits
        if full not in self._schemas:
            text = message_definition(full, definition_dirs) if definition is None else definition
            self._schemas[full] = self._writer.add_schema(full, "ros2msg", text.encode())
        qos = list(offered_qos_profiles) if offered_qos_profiles is not None else [offered_qos()]
        thash = type_hash(full, definition_dirs) if type_description_hash is None else type_description_hash
        channel_id = self._writer.add_channel(
            topic, SERIALIZATION_FORMAT, self._schemas[full],
            metadata={"offered_qos_profiles": yaml_dump(qos),
                      "topic_type_hash": thash})
        info = TopicInfo(topic, full, channel_id, qos, thash)
        self._topics[topic] = info
        if self._writer.commits != commits:   # the records filled a chunk: it went to the file
            self._write_metadata()
        return info

    @property
    def mcap_writer(self) -> McapWriter:
        """The :class:`McapWriter` this bag is written through (to measure its cost alone:
        messages added to it directly skip this class's checks, counts and flush period)."""
        return self._writer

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
        chunk_written = self._writer.add_message(
            info.channel_id, log_time_ns, data if type(data) is bytes else bytes(data),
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
        if chunk_written:                 # the chunk was full and went to the file
            self._write_metadata()        # the counts of the file as it now is
        if time.monotonic() - self._last_flush >= self._flush_period_s:
            self.flush()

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
        self._unflushed = 0
        self._last_flush = time.monotonic()
        self._write_metadata()

    def close(self) -> BagSummary:
        """Finish the MCAP file (last chunk, metadata record, summary, footer) and write
        the final ``metadata.yaml``. Safe to call twice."""
        if not self._closed:
            meta = self._metadata()
            self._writer.add_metadata("rosbag2", {
                "serialized_metadata": yaml_dump(meta),
                "ROS_DISTRO": ROS_DISTRO,
                "serialization_format": SERIALIZATION_FORMAT,
                "library": LIBRARY,
            })
            self._writer.close()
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
        tmp.write_text(yaml_dump(self._metadata()))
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
