"""Reading bags back for analysis: a record scanner over the MCAP file (framing checked
against the file's size, chunk CRCs checked) with the ``mcap`` library's record parsers
and its ROS 2 decoder (``mcap_ros2.decoder.DecoderFactory``) for the messages.

A bag is a directory (``metadata.yaml`` + ``*.mcap``) or a single ``.mcap`` file. Reading
is linear, so it needs no summary. A damaged file (cut short by a crash or a copy,
a record that does not parse, a chunk whose CRC does not match) raises
:class:`BagDamagedError`, which names the file, the byte offset and the record; with
``recover=True`` the reader returns every message of every intact chunk before the
damage instead and reports it in :attr:`BagContents.truncated` / ``.damage``.
``pusupu bag repair`` (:mod:`pusupu_bag.repair`) writes a complete bag from it.

Helpers turn message streams into numpy arrays by header stamp (seconds).
"""

from __future__ import annotations

import mmap
import os
import re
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

from pusupu_common.config import parse_yaml, read_yaml
from pusupu_common.validation import InputError

MCAP_MAGIC = b"\x89MCAP0\r\n"


def mcap_files(path: str | Path) -> list[Path]:
    """The MCAP files of a bag: ``relative_file_paths`` of its ``metadata.yaml`` when it
    has one (checked: :func:`read_metadata`) and they all exist, else every ``*.mcap`` in
    the directory; a ``.mcap`` path is itself."""
    path = Path(path)
    if path.is_file():
        return [path]
    if not path.is_dir():
        raise InputError("bag", str(path), "an existing bag directory or .mcap file")
    if (path / "metadata.yaml").is_file():
        files = [path / f for f in read_metadata(path)["relative_file_paths"]]
        if files and all(f.is_file() for f in files):
            return files
    files = sorted(path.glob("*.mcap"))
    if not files:
        raise InputError("bag", str(path), "a directory holding at least one .mcap file")
    return files


def shown(value: Any) -> Any:
    """A value as an error message shows it: scalars as they are, containers by their
    kind only (a YAML structure can be huge; its repr is never built)."""
    if value is None or isinstance(value, (bool, int, float)):
        return value
    if isinstance(value, str):
        return value if len(value) <= 200 else value[:197] + "..."
    return f"a {type(value).__name__}"


def _count(n: Any) -> bool:
    return isinstance(n, int) and not isinstance(n, bool) and n >= 0


def _metadata_error(key: str, value: Any, allowed: str, where: Path) -> InputError:
    return InputError(key, shown(value), allowed, str(where))


def read_metadata(path: str | Path) -> dict:
    """``rosbag2_bagfile_information`` of a bag directory's ``metadata.yaml``, read with
    the project's strict YAML reader (:func:`pusupu_common.config.read_yaml`: UTF-8 text,
    bounded size and nesting) and checked where pusupu uses it: ``relative_file_paths`` a
    list of file names inside the bag folder, ``topics_with_message_count`` a list of
    ``topic_metadata`` (``name``, ``type``, ``serialization_format`` strings) with a
    whole ``message_count`` >= 0, ``message_count`` a whole number >= 0. Anything else is
    refused with an InputError naming the file, the key and the value."""
    meta_path = Path(path) / "metadata.yaml"
    data = read_yaml(meta_path, fast=True)
    info = data.get("rosbag2_bagfile_information")
    if not isinstance(info, dict):
        raise _metadata_error("rosbag2_bagfile_information", info,
                              "a mapping (rosbag2 metadata: relative_file_paths, topics_with_message_count, ...)",
                              meta_path)
    names = info.get("relative_file_paths")
    if not isinstance(names, list) or not all(isinstance(n, str) for n in names):
        raise _metadata_error("relative_file_paths", names, "a list of file names (strings)", meta_path)
    for n in names:
        rel = Path(n)
        if not n or rel.is_absolute() or ".." in rel.parts or rel.name in ("", ".", "metadata.yaml"):
            raise _metadata_error("relative_file_paths", n, "names of files inside the bag folder "
                                  "(relative, no '..')", meta_path)
    if not _count(info.get("message_count", 0)):
        raise _metadata_error("message_count", info["message_count"], "a whole number >= 0", meta_path)
    entries = info.get("topics_with_message_count")
    if entries is None:
        entries = info["topics_with_message_count"] = []
    if not isinstance(entries, list):
        raise _metadata_error("topics_with_message_count", entries, "a list of topic_metadata and "
                              "message_count entries", meta_path)
    for i, e in enumerate(entries):
        key = f"topics_with_message_count[{i}]"
        tm = e.get("topic_metadata") if isinstance(e, dict) else None
        if not isinstance(tm, dict):
            raise _metadata_error(key, e, "a mapping with topic_metadata (name, type) and message_count", meta_path)
        for k in ("name", "type"):
            if not isinstance(tm.get(k), str) or not tm[k]:
                raise _metadata_error(f"{key}.topic_metadata.{k}", tm.get(k), "a non-empty string", meta_path)
        if not isinstance(tm.get("serialization_format", "cdr"), str):
            raise _metadata_error(f"{key}.topic_metadata.serialization_format", tm["serialization_format"],
                                  "a string (cdr)", meta_path)
        n = e.get("message_count", 0)
        if not _count(n):
            raise _metadata_error(f"message_count of topic {tm['name']}", n, "a whole number >= 0", meta_path)
    return info


#: what the mcap library's summary reader raises on a damaged or hostile file
SUMMARY_ERRORS = (McapError, struct.error, ValueError, KeyError, IndexError, OverflowError, EOFError, OSError,
                  MemoryError, RecursionError)

_MESSAGE_RECORD_MIN = 9 + 2 + 4 + 8 + 8      # opcode, length, channel id, sequence, log and publish time


def messages_held(files: Iterable[str | Path]) -> int:
    """At most how many messages the MCAP ``files`` hold: a file's summary statistics
    when it has them, else what its records can hold (every chunk's uncompressed size,
    and every record outside chunks, at the 31 bytes of the smallest message record).
    What a ``metadata.yaml`` count is checked against before it sizes anything."""
    total = 0
    for f in files:
        with open(f, "rb") as stream:
            try:
                summary = make_reader(stream).get_summary()
            except SUMMARY_ERRORS:           # any damage: counted from the records below
                summary = None
        if summary is not None and summary.statistics is not None:
            total += int(summary.statistics.message_count)
            continue
        with open(f, "rb") as fh:
            n = os.fstat(fh.fileno()).st_size
            data = mmap.mmap(fh.fileno(), 0, access=mmap.ACCESS_READ) if n else b""
        try:
            pos, held = 8, 0
            while pos + 9 <= n:
                opcode, length = _HEAD.unpack_from(data, pos)
                if length > n - pos - 9:
                    break
                if opcode == Opcode.CHUNK and length >= 24:
                    held += struct.unpack_from("<Q", data, pos + 9 + 16)[0]
                elif opcode == Opcode.MESSAGE:
                    held += 9 + length
                pos += 9 + length
            total += held // _MESSAGE_RECORD_MIN
        finally:
            if n:
                data.close()
    return total


def check_message_counts(meta: dict, files: Iterable[str | Path], where: str | Path) -> None:
    """Refuse a ``metadata.yaml`` (:func:`read_metadata`'s ``meta``) whose message counts
    are more than its MCAP ``files`` can hold (:func:`messages_held`): a count sizes
    arrays and queues, and ``10**12`` must not ask for terabytes."""
    held = None
    counts = [("message_count", meta.get("message_count", 0))] + [
        (f"message_count of topic {e['topic_metadata']['name']}", e.get("message_count", 0))
        for e in meta["topics_with_message_count"]]
    for key, n in counts:
        if n:
            held = messages_held(files) if held is None else held
            if n > held:
                raise InputError(key, n, f"at most {held}, the messages its .mcap files can hold", str(where))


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


def check_chunks(path: str | Path, chunk_indexes: Iterable[Any], channels: Iterable[int],
                 wanted: Iterable[int] | None = None, begin_ns: int = 0, end_ns: int | None = None) -> int:
    """Check, before a seeking reader plays them, the chunks of an MCAP file's summary
    (``chunk_indexes``) that may hold a message of the ``wanted`` channel ids (None: any)
    with log time in ``[begin_ns, end_ns)``: each a chunk record inside the file that
    parses, decompresses to its recorded size and CRC, and holds whole records whose
    messages are on ``channels`` (the ids the summary defines). The first one that is
    not raises :class:`BagDamagedError` naming the chunk's byte offset; returns how many
    were checked. Costs about one read of those chunks (decompression and CRC)."""
    path = Path(path)
    known = set(channels)
    wanted = None if wanted is None else set(wanted)
    checked = 0
    with open(path, "rb") as fh:
        n = os.fstat(fh.fileno()).st_size
        data = mmap.mmap(fh.fileno(), 0, access=mmap.ACCESS_READ) if n else b""
    view = memoryview(data)
    try:
        released = 0
        for ci in sorted(chunk_indexes, key=lambda c: c.chunk_start_offset):
            if ci.message_end_time < begin_ns or (end_ns is not None and ci.message_start_time >= end_ns):
                continue
            if wanted is not None and ci.message_index_offsets and not wanted & set(ci.message_index_offsets):
                continue
            pos = int(ci.chunk_start_offset)
            if pos < 8 or pos + 9 > n:
                raise BagDamagedError(path, pos, "chunk index", f"it points at byte {pos} of a {n}-byte file")
            opcode, length = _HEAD.unpack_from(data, pos)
            if opcode != Opcode.CHUNK:
                raise BagDamagedError(path, pos, _name(opcode), "the summary's chunk index points here, at no chunk")
            if length > n - pos - 9:
                raise BagDamagedError(path, pos, "chunk record",
                                      f"its body needs {length} bytes, the file has {n - pos - 9} after its header")
            try:
                chunk = Chunk.read(ReadDataStream(BytesIO(view[pos + 9:pos + 9 + length])))
                records = _chunk_data(chunk)
                indexes, _ = _message_indexes(data, pos + 9 + length, n)
                _, batch = _indexed_records(records, indexes) or _walk_records(records)
            except _PARSE_ERRORS as exc:
                raise BagDamagedError(path, pos, "chunk record",
                                      f"it does not parse ({type(exc).__name__}: {exc})") from None
            unknown = set(np.unique(batch.channel_id).tolist()) - known
            if unknown:
                raise BagDamagedError(path, pos, "chunk record",
                                      f"it holds messages of channel {min(unknown)}, which the summary does not define")
            checked += 1
            if pos - released >= _RELEASE_BYTES:
                released = _release(data, released, pos)
    finally:
        view.release()
        if n:
            data.close()
    return checked


def parse_qos_text(text: str, quantity: str, where: str | Path) -> Any:
    """The YAML of a QoS profile list held in a string (a channel's
    ``offered_qos_profiles`` metadata, a version <= 8 ``metadata.yaml`` value); InputError
    naming ``quantity`` and ``where`` when it is not YAML."""
    try:
        return parse_yaml(text, str(where), fast=True)
    except (InputError, RecursionError, ValueError) as exc:
        raise InputError(quantity, shown(text), f"a YAML list of QoS profiles ({type(exc).__name__})",
                         str(where)) from None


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


# --------------------------------------------------------------------------- schemas

_SECTION_LINE = re.compile(r"^={3,}\s*$", re.MULTILINE)
_MSG_LINE = re.compile(r"^MSG:\s+(\S+)\s*$", re.MULTILINE)
# a field or constant line: type (bounded string, array), name, then a default or "=" value
_FIELD_LINE = re.compile(r"([A-Za-z][A-Za-z0-9_/]*(?:<=\d+)?(?:\[(?:<=)?\d*\])?)\s+"
                         r"([A-Za-z][A-Za-z0-9_]*)(\s*=.*|\s.*)?")
_PRIMITIVE_TYPES = frozenset({"bool", "byte", "char", "float32", "float64", "int8", "uint8", "int16", "uint16",
                              "int32", "uint32", "int64", "uint64", "string", "wstring"})


def _short_type(name: str) -> str:
    """``pkg/msg/Type`` or ``pkg/Type`` -> ``pkg/Type``."""
    parts = name.split("/")
    return f"{parts[0]}/{parts[-1]}" if len(parts) in (2, 3) else name


def _uncommented(line: str) -> str:
    """A definition line without its comment (a ``#`` inside quotes is a value's)."""
    quote = None
    for i, c in enumerate(line):
        if quote:
            quote = None if c == quote else quote
        elif c in "\"'":
            quote = c
        elif c == "#":
            return line[:i].strip()
    return line.strip()


def definition_fields(type_name: str, text: str) -> dict[str, tuple]:
    """The messages a ``ros2msg`` definition text (a type's ``.msg`` text, then each
    dependency after a line of ``=`` and ``MSG: pkg/Type``) defines, as their CDR bytes
    carry them: ``{pkg/Type: ((field type, field name), ...)}`` in order, every field type
    written ``pkg/Type``; comments, spacing, constants and default values are left out
    (they are not in the bytes), so two writers' texts of one type compare equal.
    ValueError when a line is no field or constant."""
    out: dict[str, tuple] = {}
    name = _short_type(type_name)
    for k, section in enumerate(_SECTION_LINE.split(text)):
        m = _MSG_LINE.search(section)
        if m:
            name = _short_type(m.group(1))
            section = section[:m.start()] + section[m.end():]
        elif k:
            raise ValueError(f"section {k + 1} has no 'MSG: pkg/Type' line")
        pkg = name.split("/")[0]
        fields = []
        for line in section.splitlines():
            line = _uncommented(line)
            if not line:
                continue
            m = _FIELD_LINE.fullmatch(line)
            if m is None:
                raise ValueError(f"{line[:80]!r} in {name} is no field or constant")
            ftype, fname, tail = m.groups()
            if tail and tail.lstrip().startswith("="):
                continue                                  # a constant
            base = re.sub(r"\[[^\]]*\]$", "", ftype)
            array = ftype[len(base):]
            if re.sub(r"<=\d+$", "", base) not in _PRIMITIVE_TYPES:
                base = (_short_type(base) if "/" in base else
                        "std_msgs/Header" if base == "Header" else f"{pkg}/{base}")
            fields.append((base + array, fname))
        if name in out:
            raise ValueError(f"{name} is defined twice")
        out[name] = tuple(fields)
    return out


def definition_difference(type_name: str, text: str, expected: str) -> str | None:
    """How the ``ros2msg`` definition ``text`` of ``type_name`` differs from ``expected``
    (:func:`definition_fields` of the types the root reaches, in words), or None when
    they define the same messages."""
    try:
        got = definition_fields(type_name, text)
    except ValueError as exc:
        return f"it does not parse ({exc})"
    want = definition_fields(type_name, expected)
    todo, seen = [_short_type(type_name)], set()
    while todo:
        t = todo.pop()
        if t in seen:
            continue
        seen.add(t)
        if t not in got:
            return f"it does not define {t}"
        if got[t] != want.get(t):
            mine, theirs = [" ".join(e) for e in got[t]], [" ".join(e) for e in want.get(t, ())]
            first = next((i for i, (a, b) in enumerate(zip(mine, theirs)) if a != b), min(len(mine), len(theirs)))
            a = mine[first] if first < len(mine) else "(nothing)"
            b = theirs[first] if first < len(theirs) else "(nothing)"
            return f"{t} field {first + 1} is {a!r}, the installed definition has {b!r}"
        for ftype, _ in want[t]:
            base = re.sub(r"\[[^\]]*\]$", "", ftype)
            if "/" in base:
                todo.append(base)
    return None


def check_schema(topic: str, schema: Schema | None, type_name: str, expected: str, file: str | Path) -> None:
    """Refuse ``topic``'s channel unless its schema is a ``ros2msg`` definition of
    ``type_name`` that defines the same messages as ``expected`` (:func:`definition_difference`)."""
    quantity = f"schema of topic {topic} in {file}"
    if schema is None or schema.encoding != "ros2msg" or not _same_type(schema.name, type_name):
        got = "(none)" if schema is None else f"{schema.name} ({schema.encoding or 'no encoding'})"
        raise InputError(quantity, got, f"a ros2msg schema of {type_name}")
    try:
        text = bytes(schema.data).decode("utf-8")
    except UnicodeDecodeError as exc:
        raise InputError(quantity, f"{schema.name} with bytes that are not UTF-8 text (byte {exc.start})",
                         f"the ros2msg definition of {type_name}") from None
    diff = definition_difference(type_name, text, expected)
    if diff is not None:
        raise InputError(quantity, f"{schema.name} with another definition: {diff}",
                         f"the definition of {type_name} installed here (the type the readers' layouts are made from)")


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
    """The fixed CDR layout of a topic's messages (:func:`pusupu_common.cdr_layout.cdr_layout`,
    the walk the publishers' CDR templates use): ``length`` of the bytes (up to 8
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
            try:
                stamp[i] = stamp_ns(msg)
                rows = {name: np.concatenate([np.asarray(_field(msg, p), dtype=float).reshape(-1) for p in c.paths])
                        for name, c in self.spec.columns.items()}
            except (AttributeError, TypeError, ValueError, OverflowError):
                paths = ", ".join(p for c in self.spec.columns.values() for p in c.paths)
                raise InputError(f"fields of topic {self.spec.topic}", type(msg).__name__,
                                 f"a header stamp and the numeric fields {paths} of {self.spec.type}") from None
            for name, c in self.spec.columns.items():
                row = rows[name]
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
                 recover: bool = False, fast: bool = True,
                 definitions: Mapping[str, tuple[str, str]] | None = None) -> ColumnarBag:
    """Read a bag once into numpy columns (see :class:`TopicColumns`): memory grows with
    the chosen fields only (8 bytes a value), never with a decoded message per sample.
    ``decoded``: topics (few messages, e.g. /diagnostics) also decoded whole into
    ``messages``. ``fast=False`` takes every message through the mcap ROS 2 decoder (the
    reference the fast path is tested against). ``definitions``: topic -> (type, the
    ``ros2msg`` definition its schema must have: :func:`check_schema`, the same messages,
    comments and spacing aside), checked before any of its messages is read. A topic whose type
    or definition is not the one asked for, or whose messages do not decode with their
    schema, raises InputError; a damaged file as :func:`iter_bag`. The columns are
    presized from ``metadata.yaml``'s counts, which must not exceed what the files can
    hold (:func:`check_message_counts`)."""
    specs = {t.topic: t for t in topics}
    wanted_decoded = set(decoded)
    definitions = dict(definitions or {})
    out = ColumnarBag()
    capacity: dict[str, int] = {}
    p = Path(path)
    files = mcap_files(path)
    if p.is_dir() and (p / "metadata.yaml").is_file():
        meta = read_metadata(p)
        check_message_counts(meta, files, p / "metadata.yaml")
        room = sum(f.stat().st_size for f in files)       # a hint only: never more rows than file bytes
        for t in meta["topics_with_message_count"]:
            capacity[t["topic_metadata"]["name"]] = min(int(t.get("message_count", 0)), room)
    readers: dict[str, _TopicReader] = {}
    for f in files:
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
                if rec.topic in definitions:
                    check_schema(rec.topic, schema, *definitions[rec.topic], f)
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


