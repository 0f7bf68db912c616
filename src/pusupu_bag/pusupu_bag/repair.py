"""``pusupu bag repair BAG [--out DIR | --in-place]``: a complete bag from a crashed or
truncated one, as ``ros2 bag reindex`` and ``mcap recover`` do.

Every message of every intact chunk (:func:`pusupu_bag.fast_mcap_reader.scan_mcap` with
``recover=True``: it stops at the first damaged record) is copied, bytes unchanged, with
its channel's schema, QoS and type hash, into a new bag written by
:class:`pusupu_bag.writer.BagWriter`: chunks, message and chunk indexes, statistics,
summary and footer, and a ``metadata.yaml`` with the counts and times of what it holds.
The original is never changed unless ``--in-place`` is given; by default the repaired bag
is ``<BAG>-repaired`` beside it. Bad input (no such folder, no .mcap in it, a file that is
no MCAP file, an output folder that is not empty) is refused before anything is written.
"""

from __future__ import annotations

import os
import shutil
from dataclasses import dataclass, field
from pathlib import Path

from mcap.records import Channel, Message, Schema

from pusupu_common.validation import InputError

from pusupu_bag.fast_mcap_reader import MCAP_MAGIC, BagDamagedError, ScanReport, scan_mcap
from pusupu_bag.metadata import SERIALIZATION_FORMAT, mcap_files, parse_qos_text, read_metadata
from pusupu_bag.writer import BagWriter

# chunks close by size only while copying (the writer's wall-clock flush bounds a crash's loss)
_NO_WALL_FLUSH_S = 1e9


@dataclass
class RepairResult:
    """What :func:`repair_bag` wrote and what it found."""
    out: Path
    counts: dict[str, int] = field(default_factory=dict)
    damage: list[str] = field(default_factory=list)     # one line per damaged file
    complete_before: bool = True                        # every input file was intact
    copied: int = 0                                     # messages copied so far

    @property
    def message_count(self) -> int:
        return sum(self.counts.values())


def _check_mcap(path: Path) -> None:
    with open(path, "rb") as f:
        head = f.read(len(MCAP_MAGIC))
    if head != MCAP_MAGIC:
        raise BagDamagedError(path, 0, "magic", "the file does not start with the MCAP magic: "
                              "not an MCAP file (nothing in it can be recovered)")


def _qos_of(channel) -> list | None:
    try:
        qos = parse_qos_text(channel.metadata.get("offered_qos_profiles", "") or "", "qos", "channel")
    except InputError:
        return None
    return qos if isinstance(qos, list) else None


def _custom_data(src: Path) -> dict | None:
    try:
        data = read_metadata(src).get("custom_data")
    except (OSError, KeyError, TypeError, AttributeError, InputError):
        return None
    return {str(k): str(v) for k, v in data.items()} if isinstance(data, dict) else None


def _copy(files: list[Path], writer: BagWriter, result: RepairResult) -> None:
    for f in files:
        report = ScanReport(f)
        schemas, topics = {}, {}
        for rec in scan_mcap(f, report, recover=True):
            if isinstance(rec, Schema):
                schemas[rec.id] = rec
            elif isinstance(rec, Channel):
                schema = schemas.get(rec.schema_id)
                if rec.message_encoding != SERIALIZATION_FORMAT or schema is None or schema.encoding != "ros2msg":
                    raise InputError(f"encoding of topic {rec.topic} in {f}", rec.message_encoding,
                                     "cdr messages with a ros2msg schema (a ROS 2 bag)")
                try:
                    definition = bytes(schema.data).decode("utf-8")
                except UnicodeDecodeError:
                    raise InputError(f"schema of topic {rec.topic} in {f}", schema.name,
                                     "a ros2msg definition in UTF-8 text") from None
                writer.add_topic(rec.topic, schema.name, _qos_of(rec), definition=definition,
                                 type_description_hash=rec.metadata.get("topic_type_hash", ""))
                topics[rec.id] = rec.topic
            elif isinstance(rec, Message):
                topic = topics.get(rec.channel_id)
                if topic is None:
                    raise BagDamagedError(f, -1, "message record", f"channel {rec.channel_id} is never defined")
                writer.write(topic, rec.data, rec.log_time, rec.publish_time)
                result.copied += 1
        if report.damage is not None:
            result.complete_before = False
            result.damage.append(str(report.damage))


class RepairWriteError(Exception):
    """Writing the repaired bag failed (a full disk, a file size limit, ...): nothing of
    it is left, the original is unchanged; the message says how far it got."""


def _make_folder(target: Path) -> bool:
    """Create the output folder (and its parents) unless it exists; True when created.
    A place where no folder can be made or written is refused, naming it."""
    created = not target.exists()
    try:
        target.mkdir(parents=True, exist_ok=True)
        probe = target / ".pusupu-repair-probe"
        probe.touch(exist_ok=False)
        probe.unlink()
    except OSError as exc:
        if created and target.is_dir():
            shutil.rmtree(target, ignore_errors=True)
        raise InputError("output folder", str(target), f"a folder that can be created and written "
                         f"({exc.strerror or type(exc).__name__})") from None
    return created


def repair_bag(src: str | Path, out: str | Path | None = None, in_place: bool = False) -> RepairResult:
    """Write a complete bag from ``src`` (a bag directory or a ``.mcap`` file): into
    ``out`` (new or empty), by default ``<src>-repaired`` beside it; with ``in_place`` the
    repaired files replace the original's (a single-file bag directory only).

    The bag is written under temporary names in the destination (a hidden folder inside
    ``out``, or beside ``src`` for ``in_place``) and renamed into place only once it is
    complete; if writing fails (e.g. the disk is full), what was written is removed (and
    ``out`` too when this call created it) and :class:`RepairWriteError` says after how
    many messages: no half-written bag is ever left, and the original is unchanged."""
    src = Path(src)
    if not src.exists():
        raise InputError("bag", str(src), "an existing bag directory or .mcap file")
    files = mcap_files(src)
    for f in files:
        _check_mcap(f)
    if in_place:
        if out is not None:
            raise InputError("--out with --in-place", str(out), "one of the two")
        if not src.is_dir() or len(files) != 1:
            raise InputError("bag for --in-place", str(src), "a bag directory holding one .mcap file")
        target = src
        work = src.parent / f".{src.name}.repairing"
        mcap_name = files[0].name
        if work.exists():
            raise InputError("temporary folder", str(work), "a path that does not exist (left by an "
                             "interrupted repair: remove it)")
        created = False
    else:
        stem = src.name if src.is_dir() else src.stem
        target = Path(out) if out is not None else src.parent / f"{stem}-repaired"
        if target.exists() and (not target.is_dir() or any(target.iterdir())):
            raise InputError("output folder", str(target), "a folder that does not exist yet, or an empty one")
        created = _make_folder(target)
        work = target / ".repairing"
        mcap_name = f"{target.name}_0.mcap"
    result = RepairResult(out=target)
    custom = _custom_data(src) if src.is_dir() else None
    writer = None
    try:
        writer = BagWriter(work, flush_period_s=_NO_WALL_FLUSH_S, custom_data=custom, mcap_name=mcap_name)
        _copy(files, writer, result)
        summary = writer.close()
        # complete: into place, the .mcap first, metadata.yaml (what makes it a bag) last
        os.replace(work / mcap_name, target / mcap_name)
        os.replace(work / "metadata.yaml", target / "metadata.yaml")
        shutil.rmtree(work)
    except BaseException as exc:
        if writer is not None:
            try:
                writer.close()
            except OSError:                  # the same full disk again: the files go anyway
                pass
        shutil.rmtree(work, ignore_errors=True)
        if created:
            shutil.rmtree(target, ignore_errors=True)
        if isinstance(exc, OSError):
            where = "the original bag is unchanged" if in_place else (
                f"{target} removed" if created else f"{target} left empty")
            raise RepairWriteError(
                f"writing the repaired bag failed after {result.copied} messages were copied "
                f"({exc.strerror or type(exc).__name__}{': ' + exc.filename if exc.filename else ''}); "
                f"nothing of it was kept ({where}; the original {src} is unchanged)") from None
        raise
    result.counts = dict(summary.counts)
    return result
