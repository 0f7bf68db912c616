"""Reading bags back for analysis: a thin layer over the ``mcap`` library and its ROS 2
decoder (``mcap_ros2.decoder.DecoderFactory``), i.e. readers this project did not write.

A bag is a directory (``metadata.yaml`` + ``*.mcap``) or a single ``.mcap`` file. Reading
is linear (the non-seeking reader), so it needs no summary: a bag cut short by a crash
yields every message of every complete chunk, and :func:`iter_bag` reports the cut in
:attr:`BagContents.truncated` instead of raising.

Helpers turn message streams into numpy arrays by header stamp (seconds).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Iterable, Iterator

import numpy as np
import yaml
from mcap.exceptions import McapError
from mcap.reader import NonSeekingReader, make_reader
from mcap_ros2.decoder import DecoderFactory

from pusupu_common.validation import InputError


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
        except KeyError:         # not a rosbag2 metadata.yaml: the *.mcap files below
            files = []
        if files and all(f.is_file() for f in files):
            return files
    files = sorted(path.glob("*.mcap"))
    if not files:
        raise InputError("bag", str(path), "a directory holding at least one .mcap file")
    return files


def read_metadata(path: str | Path) -> dict:
    """``rosbag2_bagfile_information`` of a bag directory's ``metadata.yaml``."""
    return yaml.safe_load((Path(path) / "metadata.yaml").read_text())["rosbag2_bagfile_information"]


@dataclass
class BagContents:
    """Decoded messages of a bag, per topic in log-time order."""
    messages: dict[str, list[tuple[int, Any]]] = field(default_factory=dict)
    types: dict[str, str] = field(default_factory=dict)   # topic -> schema name
    truncated: bool = False      # True when a file ended without its footer (crash)
    error: str = ""              # what stopped the read when truncated

    def counts(self) -> dict[str, int]:
        return {t: len(m) for t, m in self.messages.items()}


def iter_bag(path: str | Path, topics: Iterable[str] | None = None,
             contents: BagContents | None = None) -> Iterator[tuple[str, int, Any]]:
    """Yield ``(topic, log_time_ns, decoded_msg)`` in file order, tolerating a missing
    summary or a cut tail (recorded in ``contents.truncated`` when given)."""
    wanted = None if topics is None else set(topics)
    factory = DecoderFactory()
    for f in mcap_files(path):
        with open(f, "rb") as stream:
            reader = NonSeekingReader(stream)
            decoders: dict[int, Any] = {}
            it = reader.iter_messages(topics=wanted, log_time_order=False)
            while True:
                try:
                    schema, channel, message = next(it)
                except StopIteration:
                    break
                except McapError as exc:   # EndOfFile etc.: file cut short by a crash
                    if contents is not None:
                        contents.truncated = True
                        contents.error = f"{f.name}: {type(exc).__name__}: {exc}"
                    break
                dec = decoders.get(channel.id)
                if dec is None:
                    dec = factory.decoder_for(channel.message_encoding, schema)
                    if dec is None:
                        raise InputError(f"encoding of topic {channel.topic}", channel.message_encoding,
                                         "cdr with a ros2msg schema")
                    decoders[channel.id] = dec
                    if contents is not None:
                        contents.types[channel.topic] = schema.name if schema else ""
                yield channel.topic, message.log_time, dec(message.data)


def read_bag_contents(path: str | Path, topics: Iterable[str] | None = None) -> BagContents:
    """All (or the chosen) topics of a bag, decoded, each sorted by log time."""
    contents = BagContents()
    for topic, t, msg in iter_bag(path, topics, contents):
        contents.messages.setdefault(topic, []).append((t, msg))
    for msgs in contents.messages.values():
        msgs.sort(key=lambda tm: tm[0])
    return contents


def read_bag(path: str | Path, topics: Iterable[str] | None = None) -> dict[str, list[tuple[int, Any]]]:
    """``{topic: [(log_time_ns, decoded_msg), ...]}`` in log-time order."""
    return read_bag_contents(path, topics).messages


def has_summary(mcap_path: str | Path) -> bool:
    """True when an MCAP file was closed properly (footer and summary present)."""
    with open(mcap_path, "rb") as stream:
        try:
            return make_reader(stream).get_summary() is not None
        except McapError:
            return False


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


