"""The fast path of bag writing: a chunked MCAP writer whose file is a finished MCAP
file after every chunk, built from the mcap library's public record classes and the
MCAP spec.

Why it is not ``mcap.writer.Writer``: the recorder's bag must survive a kill (a file
every reader opens, with every closed chunk's messages), so each closed chunk is written
together with a summary section and footer for everything so far, which the next chunk
overwrites (:class:`_RollingFile`); the library's Writer writes its summary once, at
``finish()``, and has no public way to write one before. And the recorder's per-message
cost: on the same 604-byte messages (``bench/bench_recorder.py``, zstd, 768 KiB
chunks, CPU time, medians of 7 and 11 alternating rounds) this writer's ``add_message``
took 1.9-2.3 us a message with its trailers, the library's ``Writer.add_message``
4.6-5.1 us without any (2.2-2.4x). It writes the same bytes as mcap's ``Writer``
with its defaults for the same calls (``test_recorder_bag.py`` compares them after
every chunk, with random calls), one ``struct.pack`` per message.
"""

from __future__ import annotations

import os
import struct
import zlib
from itertools import chain
from pathlib import Path
from typing import Mapping

import lz4.frame
import zstandard
from mcap.data_stream import RecordBuilder
from mcap.opcode import Opcode
from mcap.records import (Channel, Chunk, ChunkIndex, DataEnd, Footer, Header, Metadata, MetadataIndex,
                          Schema, Statistics, SummaryOffset)
from mcap.writer import MCAP0_MAGIC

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
COMPRESSIONS = {"zstd": "zstd", "lz4": "lz4", "none": ""}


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
        self._compression = COMPRESSIONS[compression]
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
