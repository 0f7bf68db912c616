"""A bag's ``metadata.yaml`` (rosbag2's ``rosbag2_bagfile_information``, version 9, as
Jazzy writes it) and the QoS profiles it offers: the text the writer dumps, and the
strict reading and checks every reader does before it trusts a count or a file name.

A bag is a directory (``metadata.yaml`` + ``*.mcap``) or a single ``.mcap`` file
(:func:`mcap_files`).
"""

from __future__ import annotations

import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Iterable, Mapping

import yaml

from pusupu_common.config import parse_yaml, read_yaml
from pusupu_common.validation import InputError

from pusupu_bag.fast_mcap_reader import messages_held

ROS_DISTRO = "jazzy"
METADATA_VERSION = 9
SERIALIZATION_FORMAT = "cdr"

# rmw's "infinite" duration as rosbag2 writes it (RMW_DURATION_INFINITE).
_INFINITE = {"sec": 9223372036, "nsec": 854775807}

# libyaml's emitter when PyYAML has it: the same YAML as the pure-Python one for these
# plain mappings (pusupu_bag/test/test_recorder_bag.py), ~20x faster; metadata.yaml is rewritten at
# every flush, and the pure-Python dump took ~40 ms of the recorder's time per flush.
_YAML_DUMPER = getattr(yaml, "CSafeDumper", yaml.SafeDumper)


def yaml_dump(data) -> str:
    """YAML text of ``data``, keys in their order, with ``_YAML_DUMPER`` (the text of
    PyYAML's SafeDumper): the bag's metadata.yaml and the channels' QoS metadata."""
    return yaml.dump(data, Dumper=_YAML_DUMPER, sort_keys=False)


def offered_qos(reliability: str = "reliable", durability: str = "volatile",
                history: str = "keep_last", depth: int = 10) -> dict:
    """One offered QoS profile in rosbag2's metadata version 9 form (strings for policies)."""
    return {
        "history": history, "depth": int(depth), "reliability": reliability,
        "durability": durability, "deadline": dict(_INFINITE), "lifespan": dict(_INFINITE),
        "liveliness": "automatic", "liveliness_lease_duration": dict(_INFINITE),
        "avoid_ros_namespace_conventions": False,
    }


# --------------------------------------------------------------------------- writing

@dataclass
class TopicInfo:
    """What the bag knows about one topic."""
    name: str
    type: str
    channel_id: int
    offered_qos_profiles: list = field(default_factory=list)
    type_description_hash: str = ""
    message_count: int = 0


def bag_metadata(topics: Iterable[TopicInfo], mcap_name: str, message_count: int, starting_time_ns: int,
                 duration_ns: int, custom_data: Mapping[str, str] | None = None) -> dict:
    """The ``metadata.yaml`` data of a one-file bag holding ``topics``."""
    entries = [{
        "topic_metadata": {
            "name": i.name, "type": i.type, "serialization_format": SERIALIZATION_FORMAT,
            "offered_qos_profiles": i.offered_qos_profiles,
            "type_description_hash": i.type_description_hash,
        },
        "message_count": i.message_count,
    } for i in topics]
    return {"rosbag2_bagfile_information": {
        "version": METADATA_VERSION,
        "storage_identifier": "mcap",
        "duration": {"nanoseconds": duration_ns},
        "starting_time": {"nanoseconds_since_epoch": starting_time_ns},
        "message_count": message_count,
        "topics_with_message_count": entries,
        "compression_format": "",   # rosbag2 file/message compression: not used;
        "compression_mode": "",     # MCAP chunk compression is inside the file
        "relative_file_paths": [mcap_name],
        "files": [{"path": mcap_name,
                   "starting_time": {"nanoseconds_since_epoch": starting_time_ns},
                   "duration": {"nanoseconds": duration_ns},
                   "message_count": message_count}],
        "custom_data": dict(custom_data or {}) or None,
        "ros_distro": ROS_DISTRO,
    }}


def write_metadata(bag_dir: Path, data: dict) -> None:
    """Write ``bag_dir/metadata.yaml`` atomically (a temporary file, then a rename): a
    reader, or a crash, never sees half of it."""
    tmp = bag_dir / ".metadata.yaml.tmp"
    tmp.write_text(yaml_dump(data))
    os.replace(tmp, bag_dir / "metadata.yaml")


# --------------------------------------------------------------------------- reading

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


def parse_qos_text(text: str, quantity: str, where: str | Path) -> Any:
    """The YAML of a QoS profile list held in a string (a channel's
    ``offered_qos_profiles`` metadata, a version <= 8 ``metadata.yaml`` value); InputError
    naming ``quantity`` and ``where`` when it is not YAML."""
    try:
        return parse_yaml(text, str(where), fast=True)
    except (InputError, RecursionError, ValueError) as exc:
        raise InputError(quantity, shown(text), f"a YAML list of QoS profiles ({type(exc).__name__})",
                         str(where)) from None
