"""Reading bags back for analysis: a record scanner over the MCAP file (framing checked
against the file's size, chunk CRCs checked) with the ``mcap`` library's record parsers
and its ROS 2 decoder (``mcap_ros2.decoder.DecoderFactory``) for the messages.

A bag is a directory (``metadata.yaml`` + ``*.mcap``) or a single ``.mcap`` file. Reading
is linear, so it needs no summary. A damaged file (cut short by a crash or a copy,
a record that does not parse, a chunk whose CRC does not match) raises
:class:`BagDamagedError`, which names the file, the byte offset and the record; with
``recover=True`` the reader returns every message of every intact chunk before the
damage instead and reports it in :attr:`BagContents.truncated` / ``.damage``.
``pusupu bag repair`` (:mod:`pusupu_bringup.bag_repair`) writes a complete bag from it.

Helpers turn message streams into numpy arrays by header stamp (seconds).
"""

from __future__ import annotations

import mmap
import os
import struct
import zlib
from dataclasses import dataclass, field
from io import BytesIO
from pathlib import Path
from typing import Any, Iterable, Iterator, Mapping

import numpy as np
from mcap.data_stream import ReadDataStream
from mcap.exceptions import McapError
from mcap.opcode import Opcode
from mcap.reader import make_reader
from mcap.records import Channel, Chunk, Footer, Message, Metadata, Schema
from mcap_ros2.decoder import DecoderFactory

from pusupu_common.config import parse_yaml
from pusupu_common.validation import InputError

MCAP_MAGIC = b"\x89MCAP0\r\n"


def mcap_files(path: str | Path) -> list[Path]:
    """The MCAP files of a bag: ``relative_file_paths`` of its ``metadata.yaml`` when it
    has one, else every ``*.mcap`` in the directory; a ``.mcap`` path is itself."""
    path = Path(path)
    if path.is_file():
        return [path]
    if not path.is_dir():
        raise InputError("bag", str(path), "an existing bag directory or .mcap file")
    if (path / "metadata.yaml").is_file():
        try:
            files = [path / f for f in read_metadata(path).get("relative_file_paths", [])]
        except (KeyError, TypeError, AttributeError, InputError):
            files = []           # not a (readable) rosbag2 metadata.yaml: the *.mcap files below
        if files and all(f.is_file() for f in files):
            return files
    files = sorted(path.glob("*.mcap"))
    if not files:
        raise InputError("bag", str(path), "a directory holding at least one .mcap file")
    return files


def read_metadata(path: str | Path) -> dict:
    """``rosbag2_bagfile_information`` of a bag directory's ``metadata.yaml`` (strict YAML,
    libyaml's parser when PyYAML has it: the same data, several times faster)."""
    meta_path = Path(path) / "metadata.yaml"
    return parse_yaml(meta_path.read_text(), str(meta_path), fast=True)["rosbag2_bagfile_information"]


# --------------------------------------------------------------------------- the scanner

class BagDamagedError(InputError):
    """An MCAP file is damaged (or is no MCAP file): ``file``, the byte ``offset`` of the
    first record that is not intact, which ``record`` that is, and the ``problem``."""

    def __init__(self, file: str | Path, offset: int, record: str, problem: str, intact_messages: int = 0):
        super().__init__(f"MCAP file {file}", f"damaged at byte {offset}",
                         "a complete MCAP file (read what is intact with recover=True, or write a "
                         "complete copy with `pusupu bag repair`)")
        self.file, self.offset, self.record, self.problem = str(file), int(offset), record, problem
        self.intact_messages = intact_messages
        self.args = (f"{file}: damaged at byte {offset}, {record}: {problem} "
                     f"({intact_messages} messages intact before it; read them with recover=True, "
                     f"or write a complete bag with `pusupu bag repair`)",)


@dataclass
class ScanReport:
    """What a scan of one MCAP file found besides the records."""
    file: Path
    size: int = 0
    damage: BagDamagedError | None = None
    data_end: bool = False       # the DataEnd record was reached: every message is intact
    footer: bool = False         # the file ends with a footer and the closing magic
    messages: int = 0


def _name(opcode: int) -> str:
    try:
        return Opcode(opcode).name.lower().replace("_", " ") + " record"
    except ValueError:
        return f"record of unknown opcode 0x{opcode:02x}"


_HEAD = struct.Struct("<BQ")
_MSG = struct.Struct("<HIQQ")


def _chunk_data(chunk: Chunk) -> bytes:
    """A chunk's records, decompressed and checked; raises ValueError when it is damaged."""
    try:
        if chunk.compression == "zstd":
            import zstandard
            data = zstandard.ZstdDecompressor().decompress(chunk.data, max_output_size=chunk.uncompressed_size)
        elif chunk.compression == "lz4":
            import lz4.frame
            data = lz4.frame.decompress(chunk.data)
        elif chunk.compression == "":
            data = bytes(chunk.data)
        else:
            raise ValueError(f"unknown chunk compression {chunk.compression!r}")
    except ValueError:
        raise
    except Exception as exc:         # zstandard.ZstdError, lz4's RuntimeError: damaged data
        raise ValueError(f"{chunk.compression} data does not decompress ({type(exc).__name__}: {exc})") from None
    if len(data) != chunk.uncompressed_size:
        raise ValueError(f"uncompressed size {len(data)} != the recorded {chunk.uncompressed_size}")
    if chunk.uncompressed_crc and zlib.crc32(data) != chunk.uncompressed_crc:
        raise ValueError("CRC of the uncompressed data does not match")
    return data


@dataclass
class MessageBatch:
    """The message records of one chunk (or one message record outside chunks), not
    decoded: ``data`` holds them, and per message (numpy arrays, file order) its
    ``channel_id``, ``sequence``, ``log_time``, ``publish_time`` [ns], and where its
    serialized bytes are in ``data`` (``offset``, ``length``)."""
    data: bytes
    channel_id: np.ndarray
    sequence: np.ndarray
    log_time: np.ndarray
    publish_time: np.ndarray
    offset: np.ndarray
    length: np.ndarray

    def __len__(self) -> int:
        return len(self.channel_id)

    def messages(self) -> Iterator[Message]:
        """The batch as mcap ``Message`` records."""
        data = self.data
        for ch, seq, lt, pt, off, n in zip(self.channel_id.tolist(), self.sequence.tolist(), self.log_time.tolist(),
                                           self.publish_time.tolist(), self.offset.tolist(), self.length.tolist()):
            yield Message(channel_id=ch, sequence=seq, log_time=lt, publish_time=pt, data=data[off:off + n])


_MSG_RECORD = struct.Struct("<BQHIQQ")      # a message record's head: opcode, length, then _MSG


def _walk_records(data: bytes) -> tuple[list, MessageBatch]:
    """Schemas and channels of a run of records (a chunk's), and its messages as one
    batch; raises ValueError when a record is cut or malformed."""
    others: list = []
    heads: list = []
    starts: list = []
    pos, n = 0, len(data)
    unpack_msg, unpack_head = _MSG_RECORD.unpack_from, _HEAD.unpack_from
    op_message = int(Opcode.MESSAGE)
    while pos < n:
        if pos + 9 > n:
            raise ValueError(f"inner record header cut at chunk byte {pos}")
        if n - pos >= _MSG_RECORD.size:
            h = unpack_msg(data, pos)
            opcode, length = h[0], h[1]
        else:
            opcode, length = unpack_head(data, pos)
        body = pos + 9
        if body + length > n:
            raise ValueError(f"inner {_name(opcode)} at chunk byte {pos} runs past the chunk's end")
        if opcode == op_message:
            if length < _MSG.size:
                raise ValueError(f"inner message record at chunk byte {pos} is {length} bytes long")
            heads.append(h)
            starts.append(pos)
        elif opcode in (Opcode.SCHEMA, Opcode.CHANNEL):
            stream = ReadDataStream(BytesIO(data[body:body + length]))
            others.append((Schema if opcode == Opcode.SCHEMA else Channel).read(stream))
        pos = body + length
    a = np.array(heads, dtype=np.uint64).reshape(-1, 6)
    batch = MessageBatch(data=data, channel_id=a[:, 2].astype(np.int64), sequence=a[:, 3].astype(np.int64),
                         log_time=a[:, 4].astype(np.int64), publish_time=a[:, 5].astype(np.int64),
                         offset=np.asarray(starts, dtype=np.int64) + _MSG_RECORD.size,
                         length=a[:, 1].astype(np.int64) - _MSG.size)
    return others, batch


_MESSAGE_INDEX_HEAD = struct.Struct("<HI")     # channel id, byte length of the (log time, offset) entries


def _message_indexes(data, pos: int, n: int) -> tuple[list, int]:
    """The intact MessageIndex records from ``pos`` on (those after a chunk): a list of
    (channel id, entries (k, 2) uint64 log time and offset) and the position after them."""
    out = []
    op_index = int(Opcode.MESSAGE_INDEX)
    while pos + 9 <= n:
        opcode, length = _HEAD.unpack_from(data, pos)
        if opcode != op_index or length < 6 or pos + 9 + length > n:
            break
        channel, nbytes = _MESSAGE_INDEX_HEAD.unpack_from(data, pos + 9)
        if nbytes + 6 != length or nbytes % 16:
            break
        # copied: no view may keep the mapped file open
        entries = np.frombuffer(data, dtype="<u8", count=nbytes // 8, offset=pos + 15)
        out.append((channel, entries.reshape(-1, 2).copy()))
        pos += 9 + length
    return out, pos


def _indexed_records(data: bytes, indexes: list) -> tuple[list, MessageBatch] | None:
    """:func:`_walk_records` of a chunk from its message indexes, without a Python step
    per message: every indexed offset must hold a message record of that channel, the
    records must not overlap, and what lies between them must be whole records without
    a message (schemas, channels), which are walked. None when any of that fails (the
    caller walks the chunk record by record)."""
    if not indexes or not sum(len(e) for _, e in indexes):
        return None
    off = np.concatenate([e[:, 1] for _, e in indexes]).astype(np.int64)
    chs = np.concatenate([np.full(len(e), ch, dtype=np.int64) for ch, e in indexes])
    order = np.argsort(off, kind="stable")
    off, chs = off[order], chs[order]
    n = len(data)
    if off[0] < 0 or off[-1] + _MSG_RECORD.size > n:
        return None
    u8 = np.frombuffer(data, np.uint8)
    head = np.ascontiguousarray(u8[off[:, None] + np.arange(_MSG_RECORD.size)])
    length = head[:, 1:9].copy().view("<u8")[:, 0].astype(np.int64)
    channel = head[:, 9:11].copy().view("<u2")[:, 0].astype(np.int64)
    ends = off + 9 + length
    if (np.any(head[:, 0] != int(Opcode.MESSAGE)) or np.any(length < _MSG.size) or np.any(ends > n)
            or np.any(ends[:-1] > off[1:]) or not np.array_equal(channel, chs)):
        return None
    starts, stops = np.concatenate([[0], ends]), np.concatenate([off, [n]])
    others: list = []
    for g in np.flatnonzero(stops > starts).tolist():
        found, unindexed = _walk_records(data[int(starts[g]):int(stops[g])])
        if len(unindexed):
            return None
        others += found
    def column(a: int, b: int, dtype: str) -> np.ndarray:
        return head[:, a:b].copy().view(dtype)[:, 0].astype(np.int64)

    batch = MessageBatch(data=data, channel_id=channel, sequence=column(11, 15, "<u4"),
                         log_time=column(15, 23, "<u8"), publish_time=column(23, 31, "<u8"),
                         offset=off + _MSG_RECORD.size, length=length - _MSG.size)
    return others, batch


def _check_framing(path: Path, data: bytes) -> None:
    """Walk the record headers to the footer and the closing magic (no parsing)."""
    n, pos = len(data), 8
    while True:
        if pos + 9 > n:
            problem = ("the file ends without a footer (cut short, or its writer was killed)" if pos == n
                       else f"only {n - pos} bytes are left where a record header needs 9")
            raise BagDamagedError(path, pos, "end of file" if pos == n else "record header", problem)
        opcode, length = _HEAD.unpack_from(data, pos)
        if length > n - pos - 9:
            raise BagDamagedError(path, pos, _name(opcode),
                                  f"its body needs {length} bytes, the file has {n - pos - 9} after its header")
        pos += 9 + length
        if opcode == Opcode.FOOTER:
            if data[pos:pos + 8] != MCAP_MAGIC:
                raise BagDamagedError(path, pos, "closing magic",
                                      f"{n - pos} bytes where the 8-byte closing MCAP magic belongs")
            return


_PARSE_ERRORS = (McapError, struct.error, ValueError, UnicodeDecodeError, MemoryError)


def scan_mcap(path: str | Path, report: ScanReport | None = None, recover: bool = False,
              batches: bool = False) -> Iterator[Any]:
    """Yield the Schema, Channel, Message and Metadata records of an MCAP file in file
    order (a chunk's records only once the whole chunk is known to be intact; its
    schemas and channels before its messages). With ``batches=True`` the messages come
    as one :class:`MessageBatch` per chunk instead (no record object per message).

    Damage (a record cut by the end of the file, a record that does not parse, a chunk
    whose CRC or size does not match, no footer or closing magic) raises
    :class:`BagDamagedError`; with ``recover=True`` the scan stops there instead and puts
    the error in ``report.damage``. A file that does not start with the MCAP magic is
    refused in both modes (nothing in it can be read)."""
    path = Path(path)
    report = report if report is not None else ScanReport(path)
    with open(path, "rb") as fh:
        n = os.fstat(fh.fileno()).st_size
        # mapped, not read: a long run's bag need not fit in memory
        data = mmap.mmap(fh.fileno(), 0, access=mmap.ACCESS_READ) if n else b""
    try:
        view = memoryview(data)
        try:
            for rec in _scan(path, data, view, report, recover):
                if isinstance(rec, MessageBatch) and not batches:
                    yield from rec.messages()
                else:
                    yield rec
        finally:
            view.release()
    finally:
        if n:
            data.close()


_RELEASE_BYTES = 16 << 20


def _release(data, start: int, end: int) -> int:
    """Drop the mapped pages of ``data[start:end]`` (read already) from this process's
    resident memory, so a long bag read once costs no more memory than a short one;
    returns where the next release starts. A no-op where madvise is not available."""
    page = mmap.PAGESIZE
    a, b = start - start % page, end - end % page
    if b > a and hasattr(data, "madvise") and hasattr(mmap, "MADV_DONTNEED"):
        data.madvise(mmap.MADV_DONTNEED, a, b - a)
        return b
    return start


def _scan(path: Path, data, view: memoryview, report: ScanReport, recover: bool) -> Iterator[Any]:
    n = report.size = len(data)
    if data[:8] != MCAP_MAGIC:
        what = "the file is empty" if n == 0 else (
            "the file ends inside the MCAP magic" if MCAP_MAGIC.startswith(bytes(data[:8])) else
            "it does not start with the MCAP magic: not an MCAP file")
        raise BagDamagedError(path, 0, "magic", what)
    seen_schemas: set[int] = set()
    seen_channels: set[int] = set()

    def damaged(offset: int, record: str, problem: str) -> None:
        err = BagDamagedError(path, offset, record, problem, report.messages)
        if not recover:
            raise err
        report.damage = err

    if not recover:        # cheap framing pass first: a cut file fails before any message is decoded
        try:
            _check_framing(path, data)
        except BagDamagedError as err:
            probe = ScanReport(path)                 # the first damage, with the intact count
            for _ in scan_mcap(path, probe, recover=True):
                pass
            raise (probe.damage or err) from None
    pos = 8
    released = 0
    while True:
        if pos == n:
            damaged(pos, "end of file", "the file ends without a footer (cut short, or its writer was killed)")
            return
        if pos + 9 > n:
            damaged(pos, "record header", f"only {n - pos} bytes are left where a record header needs 9")
            return
        opcode, length = _HEAD.unpack_from(data, pos)
        name = _name(opcode)
        body = pos + 9
        if length > n - body:
            damaged(pos, name, f"its body needs {length} bytes, the file has {n - body} after its header")
            return
        try:
            records = []
            after = body + length
            if opcode == Opcode.CHUNK:
                chunk = Chunk.read(ReadDataStream(BytesIO(view[body:body + length])))
                records_data = _chunk_data(chunk)
                # its message indexes (they follow it) place the messages without a Python
                # step per message; a chunk without them, or with ones that do not fit it,
                # is walked record by record
                indexes, after = _message_indexes(data, after, n)
                others, batch = _indexed_records(records_data, indexes) or _walk_records(records_data)
                records = [*others, batch]
            elif opcode == Opcode.MESSAGE:
                records = [_walk_records(bytes(view[pos:body + length]))[1]]
            elif opcode in (Opcode.SCHEMA, Opcode.CHANNEL, Opcode.METADATA, Opcode.FOOTER):
                cls = {Opcode.SCHEMA: Schema, Opcode.CHANNEL: Channel, Opcode.METADATA: Metadata,
                       Opcode.FOOTER: Footer}[opcode]
                records = [cls.read(ReadDataStream(BytesIO(view[body:body + length])))]
        except _PARSE_ERRORS as exc:
            damaged(pos, name, f"it does not parse ({type(exc).__name__}: {exc})")
            return
        for r in records:
            if isinstance(r, MessageBatch):
                if not len(r):
                    continue
                report.messages += len(r)
            elif isinstance(r, Schema):          # repeated in the summary: once
                if r.id in seen_schemas:
                    continue
                seen_schemas.add(r.id)
            elif isinstance(r, Channel):
                if r.id in seen_channels:
                    continue
                seen_channels.add(r.id)
            elif isinstance(r, Footer):
                continue
            yield r
        if pos - released >= _RELEASE_BYTES:
            released = _release(data, released, pos)
        pos = after
        if opcode == Opcode.DATA_END:
            report.data_end = True
        if opcode == Opcode.FOOTER:
            if data[pos:pos + 8] != MCAP_MAGIC:
                damaged(pos, "closing magic", f"{n - pos} bytes where the 8-byte closing MCAP magic belongs")
                return
            report.footer = True
            return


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


def _decoder(message_encoding: str, schema: Schema | None):
    """mcap_ros2's decoder for a schema, built once per definition text (building one
    parses the definitions; mcap_ros2 caches per schema id, which is per file)."""
    if schema is None:
        return None
    key = (message_encoding, schema.encoding, schema.name, bytes(schema.data))
    dec = _DECODERS.get(key)
    if dec is None:
        dec = _DECODERS[key] = DecoderFactory().decoder_for(message_encoding, schema)
    return dec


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
                    dec = _decoder(channel.message_encoding, schema)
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


# --------------------------------------------------------------------------- columnar reading
#
# A long run's bag holds millions of messages: decoding each into a Python object and
# keeping them all costs about 1 kB and 17 us per message. read_columns goes through the
# file once and puts only the chosen numeric fields into numpy arrays. Messages of a fixed
# layout (a CdrLayout: the lockstep publishers' CDR templates, same strings and array
# lengths every step) are taken from the chunk's bytes by numpy gathers, many at a time;
# any other message (another writer's layout) goes through the mcap ROS 2 decoder.


@dataclass(frozen=True)
class FieldColumn:
    """One column of :func:`read_columns`: the numeric fields (dotted paths,
    ``"position"``, ``"wrench.force.z"``) taken from each message, side by side,
    ``width`` values in all (one row per message)."""
    paths: tuple
    width: int


@dataclass(frozen=True)
class CdrLayout:
    """The fixed CDR layout of a topic's messages (from a
    :class:`pusupu_common.lockstep.CdrTemplate`): ``length`` of the bytes (up to 8
    trailing padding bytes are allowed), ``fixed`` (start, end, bytes) ranges every such
    message has unchanged, ``fields``: path -> (byte offset, struct code, count; 0 for a
    scalar)."""
    length: int
    fixed: tuple
    fields: Mapping


@dataclass(frozen=True)
class TopicColumns:
    """What :func:`read_columns` takes from one topic: ``columns`` by name, plus
    ``stamp_ns`` (the header stamp) and ``log_time_ns`` of each message. ``type`` is the
    type the topic must have ("pkg/msg/Type"); ``layout`` enables the fast path."""
    topic: str
    type: str
    columns: Mapping[str, FieldColumn]
    layout: CdrLayout | None = None


@dataclass
class ColumnarBag:
    """What :func:`read_columns` read: ``columns[topic][name]`` (file order, one row per
    message; ``stamp_ns`` and ``log_time_ns`` int64), ``counts`` (messages per topic, every
    topic of the bag), ``types`` (topic -> schema name), ``messages`` (the topics asked
    for decoded, as :class:`BagContents` has them), ``fast`` (messages per topic taken by
    the fast path) and the damage as in :class:`BagContents`."""
    columns: dict = field(default_factory=dict)
    counts: dict = field(default_factory=dict)
    types: dict = field(default_factory=dict)
    messages: dict = field(default_factory=dict)
    fast: dict = field(default_factory=dict)
    truncated: bool = False
    error: str = ""
    damage: list = field(default_factory=list)


class _Growing:
    """A 2-D array that grows by half its size when full (one copy per growth)."""

    def __init__(self, width: int, dtype, capacity: int):
        self.a = np.empty((max(int(capacity), 16), width), dtype)
        self.n = 0

    def extend(self, rows: np.ndarray) -> None:
        m = len(rows)
        if self.n + m > len(self.a):
            grown = np.empty((max(self.n + m, len(self.a) * 3 // 2), self.a.shape[1]), self.a.dtype)
            grown[:self.n] = self.a[:self.n]
            self.a = grown
        self.a[self.n:self.n + m] = rows
        self.n += m

    def result(self) -> np.ndarray:
        if self.n == len(self.a):
            return self.a
        return self.a[:self.n].copy()


def _same_type(a: str, b: str) -> bool:
    def norm(t):
        parts = t.split("/")
        return (parts[0], parts[-1]) if len(parts) in (2, 3) else (t,)
    return norm(a) == norm(b)


def _field(msg, path: str):
    for p in path.split("."):
        msg = getattr(msg, p)
    return msg


class _TopicReader:
    """Columns of one topic, filled batch by batch."""

    def __init__(self, spec: TopicColumns, capacity: int, fast: bool):
        self.spec = spec
        self.layout = spec.layout if fast else None
        self.cols = {name: _Growing(c.width, np.float64, capacity) for name, c in spec.columns.items()}
        self.stamp = _Growing(1, np.int64, capacity)
        self._capacity = capacity
        # log times are kept only once one differs from its stamp (our recorder logs a
        # message at its stamp): 8 bytes a message saved
        self.log_time: _Growing | None = None
        self.fast = 0
        self._fixed_at = self._fixed_ref = None
        if self.layout is not None:
            missing = [p for c in spec.columns.values() for p in c.paths if p not in self.layout.fields]
            if missing:
                raise InputError("fields of the fast layout of " + spec.topic, missing, "fields of the layout")

    def _fast_rows(self, u8: np.ndarray, off: np.ndarray, length: np.ndarray) -> np.ndarray:
        """Which messages have the layout: its length, and its fixed bytes (all ranges
        compared in one gather)."""
        lay = self.layout
        if self._fixed_at is None:
            self._fixed_at = np.concatenate([np.arange(a, b) for a, b, _ in lay.fixed] or [np.zeros(0, int)])
            self._fixed_ref = np.frombuffer(b"".join(ref for _, _, ref in lay.fixed), np.uint8)
        ok = (length >= lay.length) & (length <= lay.length + 8)
        rows = np.flatnonzero(ok)
        if len(self._fixed_at):
            same = (u8[off[rows, None] + self._fixed_at] == self._fixed_ref).all(axis=1)
            ok[rows[~same]] = False
        return ok

    def _gather(self, u8: np.ndarray, off: np.ndarray, path: str) -> np.ndarray:
        o, code, count = self.layout.fields[path]
        dt = np.dtype("<" + code)
        k = max(int(count), 1)
        raw = u8[off[:, None] + o + np.arange(dt.itemsize * k)]
        return np.ascontiguousarray(raw).view(dt).reshape(len(off), k)

    def _stamps(self, u8: np.ndarray, off: np.ndarray) -> np.ndarray:
        """header.stamp [ns]: its int32 sec and uint32 nanosec, side by side (one gather)."""
        o, code, _ = self.layout.fields["header.stamp.sec"]
        if self.layout.fields.get("header.stamp.nanosec", (None,))[0] != o + 4 or code != "i":
            sec = self._gather(u8, off, "header.stamp.sec")[:, 0].astype(np.int64)
            return sec * 1_000_000_000 + self._gather(u8, off, "header.stamp.nanosec")[:, 0].astype(np.int64)
        raw = np.ascontiguousarray(u8[off[:, None] + o + np.arange(8)])
        return raw[:, :4].copy().view("<i4")[:, 0].astype(np.int64) * 1_000_000_000 + \
            raw[:, 4:].copy().view("<u4")[:, 0].astype(np.int64)

    def add(self, batch: MessageBatch, idx: np.ndarray, decode) -> None:
        off, length = batch.offset[idx], batch.length[idx]
        m = len(idx)
        ok = np.zeros(m, dtype=bool)
        u8 = np.frombuffer(batch.data, np.uint8)
        if self.layout is not None and m:
            ok = self._fast_rows(u8, off, length)
        values = {name: np.empty((m, c.width)) for name, c in self.spec.columns.items()}
        stamp = np.empty(m, dtype=np.int64)
        fo = off[ok]
        if len(fo):
            stamp[ok] = self._stamps(u8, fo)
            for name, c in self.spec.columns.items():
                values[name][ok] = np.hstack([self._gather(u8, fo, p) for p in c.paths])
            self.fast += len(fo)
        data = batch.data
        for i in np.flatnonzero(~ok).tolist():
            a = int(off[i])
            msg = decode(data[a:a + int(length[i])])
            st = msg.header.stamp
            stamp[i] = int(st.sec) * 1_000_000_000 + int(st.nanosec)
            for name, c in self.spec.columns.items():
                row = np.concatenate([np.asarray(_field(msg, p), dtype=float).reshape(-1) for p in c.paths])
                if row.size != c.width:
                    raise InputError(f"values of {', '.join(c.paths)} on {self.spec.topic}", row.size,
                                     f"{c.width} per message")
                values[name][i] = row
        for name, g in self.cols.items():
            g.extend(values[name])
        log_time = batch.log_time[idx]
        if self.log_time is None and not np.array_equal(log_time, stamp):
            self.log_time = _Growing(1, np.int64, self._capacity)
            self.log_time.extend(self.stamp.a[:self.stamp.n])
        self.stamp.extend(stamp[:, None])
        if self.log_time is not None:
            self.log_time.extend(log_time[:, None])

    def result(self) -> dict:
        out = {name: g.result() for name, g in self.cols.items()}
        out["stamp_ns"] = self.stamp.result()[:, 0]
        out["log_time_ns"] = out["stamp_ns"] if self.log_time is None else self.log_time.result()[:, 0]
        return out


def read_columns(path: str | Path, topics: Iterable[TopicColumns], decoded: Iterable[str] = (),
                 recover: bool = False, fast: bool = True) -> ColumnarBag:
    """Read a bag once into numpy columns (see :class:`TopicColumns`): memory grows with
    the chosen fields only (8 bytes a value), never with a decoded message per sample.
    ``decoded``: topics (few messages, e.g. /diagnostics) also decoded whole into
    ``messages``. ``fast=False`` takes every message through the mcap ROS 2 decoder (the
    reference the fast path is tested against). A topic whose type is not the one asked
    for raises InputError; a damaged file as :func:`iter_bag`."""
    specs = {t.topic: t for t in topics}
    wanted_decoded = set(decoded)
    out = ColumnarBag()
    capacity: dict[str, int] = {}
    p = Path(path)
    if p.is_dir() and (p / "metadata.yaml").is_file():
        try:
            for t in read_metadata(p).get("topics_with_message_count", []):
                capacity[t["topic_metadata"]["name"]] = int(t["message_count"])
        except (KeyError, TypeError, ValueError, AttributeError):
            capacity = {}
    readers: dict[str, _TopicReader] = {}
    for f in mcap_files(path):
        report = ScanReport(f)
        schemas: dict[int, Schema] = {}
        channels: dict[int, Channel] = {}
        decoders: dict[int, Any] = {}

        def decoder(channel: Channel):
            dec = decoders.get(channel.id)
            if dec is None:
                dec = _decoder(channel.message_encoding, schemas.get(channel.schema_id))
                if dec is None:
                    raise InputError(f"encoding of topic {channel.topic}", channel.message_encoding,
                                     "cdr with a ros2msg schema")
                decoders[channel.id] = dec
            return dec

        for rec in scan_mcap(f, report, recover=recover, batches=True):
            if isinstance(rec, Schema):
                schemas[rec.id] = rec
            elif isinstance(rec, Channel):
                channels[rec.id] = rec
                schema = schemas.get(rec.schema_id)
                out.types[rec.topic] = schema.name if schema else ""
                out.counts.setdefault(rec.topic, 0)
                spec = specs.get(rec.topic)
                if spec is not None and not _same_type(out.types[rec.topic], spec.type):
                    raise InputError(f"type of topic {rec.topic} in {f}", out.types[rec.topic] or "(no schema)",
                                     spec.type)
            elif isinstance(rec, MessageBatch):
                ids = rec.channel_id
                for cid in np.unique(ids).tolist():
                    channel = channels.get(cid)
                    if channel is None:
                        raise BagDamagedError(f, -1, "message record", f"channel {cid} is never defined")
                    idx = np.flatnonzero(ids == cid)
                    topic = channel.topic
                    out.counts[topic] = out.counts.get(topic, 0) + len(idx)
                    spec = specs.get(topic)
                    if spec is not None:
                        r = readers.get(topic)
                        if r is None:
                            r = readers[topic] = _TopicReader(spec, capacity.get(topic, len(idx)), fast)
                        r.add(rec, idx, decoder(channel))
                    if topic in wanted_decoded:
                        dec = decoder(channel)
                        msgs = out.messages.setdefault(topic, [])
                        for i in idx.tolist():
                            a = int(rec.offset[i])
                            msgs.append((int(rec.log_time[i]), dec(rec.data[a:a + int(rec.length[i])])))
        if report.damage is not None:
            out.truncated = True
            out.damage.append(report.damage)
            out.error = "; ".join(str(d) for d in out.damage)
    for topic, r in readers.items():
        out.columns[topic] = r.result()
        out.fast[topic] = r.fast
    for msgs in out.messages.values():
        msgs.sort(key=lambda tm: tm[0])
    return out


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


