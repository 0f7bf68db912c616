"""Bag writer: the bag rosbag2 with its MCAP storage plugin writes, from serialized bytes.

No ROS imports: it takes the CDR bytes a ``raw=True`` subscription hands over (or
``rclpy.serialization.serialize_message``) and writes them unchanged, so it can be
unit-tested without DDS and reused by replay tools.

A bag is a directory ``NAME/`` holding

* ``NAME_0.mcap``: profile ``ros2``; one schema per message type, encoding ``ros2msg``,
  whose data is the full ``.msg`` text of the type followed by every type it depends
  on (:func:`pusupu_bag.definitions.message_definition`: rosbag2's layout); one channel
  per topic, message encoding ``cdr``, channel metadata ``offered_qos_profiles`` and
  ``topic_type_hash``; message log time (and publish time) = the sim time of the message
  in nanoseconds; a metadata record ``rosbag2``.
* ``metadata.yaml``: rosbag2 metadata, format version 9 (Jazzy): :mod:`pusupu_bag.metadata`.

Decisions (documented here, see also the recorder node):

* Compression: zstd per chunk by default (``compression="zstd"``), the mcap default and
  what rosbag2's ``zstd_fast`` preset produces; every independent reader (mcap Python,
  Foxglove, ``ros2 bag``) decodes it. ``"lz4"`` and ``"none"`` are accepted.
* Chunk size: 768 KiB uncompressed by default (the mcap C++ writer's default, which
  rosbag2 uses). A chunk is also closed every ``flush_period_s`` seconds of wall time
  (default 1 s) when it holds any message, so a crash loses at most that much.
* Crash safety: every closed chunk is written at once together with a summary section
  and footer for everything so far (:mod:`pusupu_bag.fast_mcap_writer`), which the next
  chunk overwrites; ``metadata.yaml`` is rewritten (atomically) after every flush with
  the counts so far. A recorder killed between two writes leaves a finished MCAP file
  that every reader (mcap seeking or not, rosbags, ``ros2 bag``) opens, holding every
  message of every closed chunk; killed during a write, the file ends in a cut chunk,
  which :func:`pusupu_bag.reader.read_bag` reports (``recover=True`` reads the rest) and
  ``pusupu bag repair`` mends.
* ``close()`` closes the last chunk, writes the ``rosbag2`` metadata record, the summary
  (schemas, channels, statistics, chunk indexes) and the footer, then the final
  ``metadata.yaml``.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from pathlib import Path
from typing import Iterable, Mapping

from mcap import __version__ as _MCAP_VERSION

from pusupu_common.validation import InputError

from pusupu_bag.definitions import message_definition, split_type, type_hash
from pusupu_bag.fast_mcap_writer import COMPRESSIONS, McapWriter
from pusupu_bag.metadata import (ROS_DISTRO, SERIALIZATION_FORMAT, TopicInfo, bag_metadata, offered_qos, write_metadata,
                                 yaml_dump)

LIBRARY = f"pusupu recorder (mcap-python {_MCAP_VERSION})"
DEFAULT_CHUNK_SIZE_BYTES = 768 * 1024
DEFAULT_FLUSH_PERIOD_S = 1.0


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
        if compression not in COMPRESSIONS:
            raise InputError("compression", compression, "one of " + ", ".join(COMPRESSIONS))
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
        pkg, name = split_type(type_name)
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
        return bag_metadata(self._topics.values(), self.mcap_name, self._total, self._t_min or 0,
                            self._duration(), self._custom_data)

    def _write_metadata(self) -> None:
        write_metadata(self.path, self._metadata())
