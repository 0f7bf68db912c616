"""The fast path of bag reading: an MCAP record scanner over the mapped file, with the
framing checked against the file's size and every chunk's size and CRC checked.

Why it is not ``mcap.reader.make_reader``: the analysis reads a 10-minute run's bag
(4.4 million messages, 246 MB) into numpy columns within 30 s and 500 MB, and the
library's readers build a Python ``Message`` per message. Measured on that bag
(``bench/bench_analyze.py --readers``, one pass, medians of 3, load average 4-5 on 2
cores): for the messages' bytes alone, not decoded, the public
``make_reader(f).iter_messages()`` took 52.1 s and 2.45 GB, mcap's linear
``NonSeekingReader`` 30.1 s (45 MB), this scanner 1.9 s, and the analysis' whole
columnar read with it (:func:`pusupu_bag.columns.read_columns`) 8.6 s. Here a chunk's
messages come out as one :class:`MessageBatch` of numpy arrays, placed from the chunk's
message indexes. And a crashed recorder's bag must be read up to its damage and the
damage named (file, byte offset, record), which the library's readers do not report.
Records other than messages are parsed by the library's own record classes; ``test_bag_fuzz.py`` checks, on mutated files, that every
message this scanner yields is the one mcap's ``NonSeekingReader`` yields.

Damage (a record cut by the end of the file, a record that does not parse, a chunk
whose CRC or size does not match, no footer or closing magic) raises
:class:`BagDamagedError`; with ``recover=True`` the scan stops there instead and
reports it. Only :mod:`pusupu_bag.reader`, :mod:`pusupu_bag.columns`,
:mod:`pusupu_bag.metadata` and :mod:`pusupu_bag.repair` (and the player's chunk check)
use it.
"""

from __future__ import annotations

import mmap
import os
import struct
import zlib
from dataclasses import dataclass
from io import BytesIO
from pathlib import Path
from typing import Any, Iterable, Iterator

import lz4.frame
import numpy as np
import zstandard
from mcap.data_stream import ReadDataStream
from mcap.exceptions import McapError
from mcap.opcode import Opcode
from mcap.reader import make_reader
from mcap.records import Channel, Chunk, Footer, Message, Metadata, Schema

from pusupu_common.validation import InputError

MCAP_MAGIC = b"\x89MCAP0\r\n"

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
            data = zstandard.ZstdDecompressor().decompress(chunk.data, max_output_size=chunk.uncompressed_size)
        elif chunk.compression == "lz4":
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


_PARSE_ERRORS = (McapError, struct.error, ValueError, UnicodeDecodeError, MemoryError, OverflowError)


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
