"""``pusupu bag repair BAG [--out DIR | --in-place]``: a complete bag from a crashed or
truncated one, as ``ros2 bag reindex`` and ``mcap recover`` do.

Every message of every intact chunk (:func:`pusupu_bringup.bag.scan_mcap` with
``recover=True``: it stops at the first damaged record) is copied, bytes unchanged, with
its channel's schema, QoS and type hash, into a new bag written by
:class:`pusupu_bringup.recorder.BagWriter`: chunks, message and chunk indexes, statistics,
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

from pusupu_common.config import parse_yaml
from pusupu_common.validation import InputError

from . import bag as bagmod
from .recorder import BagWriter, SERIALIZATION_FORMAT

# chunks close by size only while copying (the writer's wall-clock flush bounds a crash's loss)
_NO_WALL_FLUSH_S = 1e9


@dataclass
class RepairResult:
    """What :func:`repair_bag` wrote and what it found."""
    out: Path
    counts: dict[str, int] = field(default_factory=dict)
    damage: list[str] = field(default_factory=list)     # one line per damaged file
    complete_before: bool = True                        # every input file was intact

    @property
    def message_count(self) -> int:
        return sum(self.counts.values())


def _check_mcap(path: Path) -> None:
    with open(path, "rb") as f:
        head = f.read(len(bagmod.MCAP_MAGIC))
    if head != bagmod.MCAP_MAGIC:
        raise bagmod.BagDamagedError(path, 0, "magic", "the file does not start with the MCAP magic: "
                                     "not an MCAP file (nothing in it can be recovered)")


def _qos_of(channel) -> list | None:
    try:
        qos = parse_yaml(channel.metadata.get("offered_qos_profiles", "") or "", f"channel {channel.topic}")
    except InputError:
        return None
    return qos if isinstance(qos, list) else None


def _custom_data(src: Path) -> dict | None:
    try:
        data = bagmod.read_metadata(src).get("custom_data")
    except (OSError, KeyError, TypeError, AttributeError, InputError):
        return None
    return {str(k): str(v) for k, v in data.items()} if isinstance(data, dict) else None


def _copy(files: list[Path], writer: BagWriter, result: RepairResult) -> None:
    for f in files:
        report = bagmod.ScanReport(f)
        schemas, topics = {}, {}
        for rec in bagmod.scan_mcap(f, report, recover=True):
            if isinstance(rec, Schema):
                schemas[rec.id] = rec
            elif isinstance(rec, Channel):
                schema = schemas.get(rec.schema_id)
                if rec.message_encoding != SERIALIZATION_FORMAT or schema is None or schema.encoding != "ros2msg":
                    raise InputError(f"encoding of topic {rec.topic} in {f}", rec.message_encoding,
                                     "cdr messages with a ros2msg schema (a ROS 2 bag)")
                writer.add_topic(rec.topic, schema.name, _qos_of(rec), definition=schema.data.decode(),
                                 type_description_hash=rec.metadata.get("topic_type_hash", ""))
                topics[rec.id] = rec.topic
            elif isinstance(rec, Message):
                topic = topics.get(rec.channel_id)
                if topic is None:
                    raise bagmod.BagDamagedError(f, -1, "message record", f"channel {rec.channel_id} is never defined")
                writer.write(topic, rec.data, rec.log_time, rec.publish_time)
        if report.damage is not None:
            result.complete_before = False
            result.damage.append(str(report.damage))


def repair_bag(src: str | Path, out: str | Path | None = None, in_place: bool = False) -> RepairResult:
    """Write a complete bag from ``src`` (a bag directory or a ``.mcap`` file): into
    ``out`` (new or empty), by default ``<src>-repaired`` beside it; with ``in_place`` the
    repaired files replace the original's (a single-file bag directory only)."""
    src = Path(src)
    if not src.exists():
        raise InputError("bag", str(src), "an existing bag directory or .mcap file")
    files = bagmod.mcap_files(src)
    for f in files:
        _check_mcap(f)
    if in_place:
        if out is not None:
            raise InputError("--out with --in-place", str(out), "one of the two")
        if not src.is_dir() or len(files) != 1:
            raise InputError("bag for --in-place", str(src), "a bag directory holding one .mcap file")
        target = src.parent / f".{src.name}.repairing"
        mcap_name = files[0].name
        if target.exists():
            raise InputError("temporary folder", str(target), "a path that does not exist (left by an "
                             "interrupted repair: remove it)")
    else:
        stem = src.name if src.is_dir() else src.stem
        target = Path(out) if out is not None else src.parent / f"{stem}-repaired"
        mcap_name = None
        if target.exists() and (not target.is_dir() or any(target.iterdir())):
            raise InputError("output folder", str(target), "a folder that does not exist yet, or an empty one")
    result = RepairResult(out=src if in_place else target)
    writer = BagWriter(target, flush_period_s=_NO_WALL_FLUSH_S, custom_data=_custom_data(src) if src.is_dir() else None,
                       mcap_name=mcap_name)
    try:
        _copy(files, writer, result)
        summary = writer.close()
    except BaseException:
        writer.close()
        shutil.rmtree(target)
        raise
    result.counts = dict(summary.counts)
    if in_place:
        os.replace(target / mcap_name, src / mcap_name)
        os.replace(target / "metadata.yaml", src / "metadata.yaml")
        shutil.rmtree(target)
    return result


def _main(args) -> int:
    result = repair_bag(args.bag, args.out, args.in_place)
    if result.complete_before:
        print(f"{args.bag}: no damage found; copied as it is")
    for line in result.damage:
        print(f"damaged: {line}")
    for topic, n in sorted(result.counts.items()):
        print(f"  {topic}: {n} messages")
    print(f"repaired bag ({result.message_count} messages): {result.out}")
    return 0


def register(sub) -> None:
    p = sub.add_parser("bag", help="bag tools: repair", description="Tools for the bags `pusupu run` writes.")
    tools = p.add_subparsers(dest="bag_command", metavar="TOOL", required=True)
    r = tools.add_parser("repair", help="a complete bag from a crashed or truncated one", description=__doc__)
    r.add_argument("bag", metavar="BAG", help="bag directory (metadata.yaml + .mcap) or .mcap file")
    where = r.add_mutually_exclusive_group()
    where.add_argument("--out", metavar="DIR", default=None,
                       help="write the repaired bag into this new or empty folder (default: BAG-repaired beside BAG)")
    where.add_argument("--in-place", action="store_true",
                       help="replace the original bag's .mcap and metadata.yaml with the repaired ones")
    r.set_defaults(func=_main)
