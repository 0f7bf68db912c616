"""A bag read once into numpy columns (:func:`read_columns`): what the analysis reads.

A long run's bag holds millions of messages: decoding each into a Python object and
keeping them all costs about 1 kB and 17 us per message. :func:`read_columns` goes
through the file once and puts only the chosen numeric fields into numpy arrays.
Messages of a fixed layout (a :class:`CdrLayout`: the lockstep publishers' CDR
templates, same strings and array lengths every step) are taken from the chunk's bytes
by numpy gathers, many at a time; any other message (another writer's layout) goes
through the mcap ROS 2 decoder, which ``fast=False`` uses for every message (the
reference the fast layouts are tested against).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Iterable, Mapping

import numpy as np
from mcap.records import Channel, Schema

from pusupu_common.validation import InputError

from pusupu_bag.definitions import check_schema, same_type
from pusupu_bag.fast_mcap_reader import BagDamagedError, MessageBatch, ScanReport, scan_mcap
from pusupu_bag.metadata import check_message_counts, mcap_files, read_metadata
from pusupu_bag.reader import decoder_for, stamp_ns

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
                dec = decoder_for(channel.message_encoding, schemas.get(channel.schema_id))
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
                if spec is not None and not same_type(out.types[rec.topic], spec.type):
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

