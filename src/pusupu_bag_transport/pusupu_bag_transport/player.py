"""``pusupu replay``: a bag played back onto ROS 2, as rosbag2's player does on a full
install (``ros2 bag play`` is not on PyPI).

This module is the core, without ROS: opening and checking a bag (every check happens
before anything is published), choosing what to play (``--topics``, ``--start-offset``,
``--duration``), the messages in log-time order, and the pacing clock that maps the
bag's sim time onto wall time at a rate that can change while playing. The player node
(publishers, ``/clock``, services) is :mod:`pusupu_bag_transport.player_node`; the entry
that checks everything here and then starts it, :func:`pusupu_bag_transport.replay.replay_bag`.

What is played, and how:

* every recorded topic (or the ``--topics`` chosen), with the type from the bag's
  ``metadata.yaml`` and a QoS made from the ``offered_qos_profiles`` recorded there
  (:func:`qos_from_offers`: one profile, or several that agree, is used as it is; when
  the recorded publishers differed, the least demanding one that still matches all of
  them, as rosbag2's player adapts: best effort if any was, transient local only if
  all were);
* the serialized bytes of each message exactly as recorded, in log-time order (ties in
  file order), so a subscriber receives byte for byte what the recorder received;
* ``/clock``: the bag's sim time. ``--clock bag`` (the default when the bag recorded
  ``/clock``, as every ``pusupu run`` bag does) plays the recorded ``/clock`` messages
  within the window, whatever ``--topics`` says, since they are the run's time base;
  ``--clock player`` publishes instead, before each message whose log time is later than
  the last clock sent, a ``rosgraph_msgs/Clock`` with that log time (default when the
  bag has no ``/clock``). Either way nodes with ``use_sim_time`` follow the bag's time;
* paced by sim time: a message with log time t is published at wall time
  ``w0 + (t - t0) / rate`` (re-anchored at each resume and rate change); ``rate 0``
  publishes as fast as possible.

Window: ``--start-offset S`` and ``--duration D`` select the messages with log time in
``[start + S, start + S + D)``, ``start`` being the bag's first log time.
"""

from __future__ import annotations

import heapq
import math
import re
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable, Iterator

import zstandard
from mcap.reader import make_reader

from pusupu_common import contract
from pusupu_common.validation import InputError, integer, non_negative, positive

import pusupu_bag as bagmod

CLOCK_TOPIC = contract.TOPIC_CLOCK
CLOCK_TYPE = contract.CLOCK_TYPE
CLOCK_CHOICES = ("auto", "bag", "player")


# --------------------------------------------------------------------------- the bag

@dataclass
class TopicInfo:
    name: str
    type: str
    offered_qos_profiles: list[dict] = field(default_factory=list)
    message_count: int = 0


@dataclass
class BagInfo:
    """What a bag holds, checked: its folder, MCAP files, topics and time span."""
    path: Path
    files: list[Path]
    topics: dict[str, TopicInfo]
    start_ns: int
    end_ns: int              # last log time (inclusive)
    message_count: int
    chunks: dict = field(default_factory=dict)      # file -> the chunk indexes of its summary
    channels: dict = field(default_factory=dict)    # file -> {channel id: topic}


def resolve_bag_dir(path: str | Path) -> Path:
    """A bag folder (``metadata.yaml`` + ``*.mcap``), or a run folder holding ``bag/``."""
    p = Path(path)
    allowed = "a bag folder (metadata.yaml and .mcap files) or a run folder holding bag/"
    if not p.exists():
        raise InputError("bag", str(p), f"an existing path: {allowed}")
    if not p.is_dir():
        raise InputError("bag", str(p), f"a folder, not a file: {allowed}")
    if not (p / "metadata.yaml").is_file() and (p / "bag" / "metadata.yaml").is_file():
        p = p / "bag"
    if not (p / "metadata.yaml").is_file():
        raise InputError("metadata.yaml in bag folder", str(p),
                         f"{allowed}; this folder has no metadata.yaml (rosbag2 writes one beside the .mcap files)")
    return p


#: a ROS 2 message type as rosbag2's metadata names it: package (lower case), msg, Name
TYPE_NAME = re.compile(r"[a-z][a-z0-9_]*/msg/[A-Z][A-Za-z0-9]*")
#: DDS's history depth is a 32-bit signed integer
MAX_DEPTH = 2**31 - 1
_POLICIES = {"history": ("keep_last", "keep_all", "system_default", "unknown"),
             "reliability": ("reliable", "best_effort", "system_default", "unknown", "best_available"),
             "durability": ("volatile", "transient_local", "system_default", "unknown", "best_available")}


def check_type_name(type_name: str, quantity: str, where: str) -> str:
    """``pkg/msg/Name`` (:data:`TYPE_NAME`), checked before anything is imported for it."""
    if not isinstance(type_name, str) or not TYPE_NAME.fullmatch(type_name):
        raise InputError(quantity, type_name, "a message type 'pkg/msg/Name' (e.g. sensor_msgs/msg/JointState)", where)
    return type_name


def _offers(raw, topic: str, where: str) -> list[dict]:
    """``offered_qos_profiles`` as a list of checked dicts: metadata version 9 writes a
    list, versions up to 8 a YAML string of one. Each profile's policies must be known
    names, its depth a whole number in [0, 2**31 - 1] and its deadline and lifespan
    whole ``sec`` and ``nsec`` >= 0."""
    quantity = f"offered_qos_profiles of topic {topic}"
    if raw in (None, ""):
        return []
    if isinstance(raw, str):
        raw = bagmod.parse_qos_text(raw, quantity, where)
    if not isinstance(raw, list) or not all(isinstance(q, dict) for q in raw):
        raise InputError(quantity, bagmod.shown(raw), "a list of QoS profiles (mappings)", where)
    for q in raw:
        for key, names in _POLICIES.items():
            if key in q and str(q[key]).lower() not in names:
                raise InputError(f"{key} of {quantity}", bagmod.shown(q[key]), "one of " + ", ".join(names), where)
        if "depth" in q:
            integer(f"depth of {quantity}", q["depth"], 0, MAX_DEPTH, where)
        for key in ("deadline", "lifespan"):
            d = q.get(key)
            if d is None:
                continue
            if not isinstance(d, dict):
                raise InputError(f"{key} of {quantity}", bagmod.shown(d), "a mapping of sec and nsec", where)
            for part in ("sec", "nsec"):
                if part in d:
                    integer(f"{key}.{part} of {quantity}", d[part], 0, 2**63 - 1, where)
    return raw


def open_bag(path: str | Path) -> BagInfo:
    """Check a bag completely enough that playing it cannot fail half-way on its files:
    ``metadata.yaml`` readable and well formed (:func:`pusupu_bag.reader.read_metadata`,
    its counts within what the files hold) with its topics, ``pkg/msg/Name`` types and
    QoS profiles, every MCAP file present and closed properly (summary and footer: a
    truncated file, e.g. of a killed recorder, is refused), and every topic of the
    metadata present in the files with a schema of the same type. The chunks a
    selection plays are checked by :func:`check_selection`."""
    bag_dir = resolve_bag_dir(path)
    meta_path = bag_dir / "metadata.yaml"
    where = str(meta_path)
    meta = bagmod.read_metadata(bag_dir)
    topics: dict[str, TopicInfo] = {}
    for e in meta["topics_with_message_count"]:
        tm = e["topic_metadata"]
        name, tname = tm["name"], tm["type"]
        check_type_name(tname, f"type of topic {name}", where)
        if tm.get("serialization_format", "cdr") != "cdr":
            raise InputError(f"serialization_format of topic {name}", bagmod.shown(tm.get("serialization_format")),
                             "cdr", where)
        topics[name] = TopicInfo(name, tname, _offers(tm.get("offered_qos_profiles"), name, where),
                                 int(e.get("message_count", 0) or 0))
    files = [bag_dir / n for n in meta["relative_file_paths"]]
    if not files:
        raise InputError("relative_file_paths", [], "at least one .mcap file", where)
    start, end, count = None, None, 0
    seen: dict[str, str] = {}
    chunks: dict[Path, list] = {}
    channels: dict[Path, dict[int, str]] = {}
    for f in files:
        if not f.is_file():
            raise InputError("bag file", str(f), "a file named in metadata.yaml's relative_file_paths that exists")
        with open(f, "rb") as stream:
            try:
                summary = make_reader(stream).get_summary()
            except bagmod.SUMMARY_ERRORS as exc:
                summary = None
                why = f"{type(exc).__name__}: {exc}"[:300]
            else:
                why = "no summary section"
        if summary is None or summary.statistics is None:
            raise InputError("bag file", str(f), "a complete MCAP file with summary and footer; this one is "
                             f"truncated or damaged ({why}): the recorder did not close it")
        for ch in summary.channels.values():
            schema = summary.schemas.get(ch.schema_id)
            if ch.schema_id and schema is None:
                raise InputError(f"schema of topic {ch.topic} in {f}", f"id {ch.schema_id}",
                                 "a schema the file's summary holds")
            seen[ch.topic] = schema.name if schema else ""
        chunks[f] = list(summary.chunk_indexes)
        channels[f] = {cid: ch.topic for cid, ch in summary.channels.items()}
        st = summary.statistics
        if st.message_count:
            start = st.message_start_time if start is None else min(start, st.message_start_time)
            end = st.message_end_time if end is None else max(end, st.message_end_time)
        count += st.message_count
    bagmod.check_message_counts(meta, files, meta_path)
    for name, info in topics.items():
        if name not in seen:
            raise InputError(f"topic {name} of metadata.yaml", name, "a topic that has a channel in the .mcap files",
                             where)
        if seen[name] != info.type:
            raise InputError(f"type of topic {name}", info.type,
                             f"the schema of its channel, {seen[name] or '(none: a channel without schema)'}", where)
    if count == 0:
        raise InputError("bag", str(bag_dir), "a bag with at least one message")
    return BagInfo(bag_dir, files, topics, int(start), int(end), count, chunks, channels)


def check_selection(info: BagInfo, sel: "Selection") -> int:
    """Read every chunk the selection plays once before anything is published
    (:func:`pusupu_bag.reader.check_chunks`: decompressed, CRC, records), so a damaged
    chunk is refused, naming its file and byte offset, instead of ending the playback
    half-way; a file without chunk indexes is scanned whole. Returns the chunks checked."""
    checked = 0
    for f in info.files:
        ids = info.channels.get(f, {})
        if not info.chunks.get(f):
            for _ in bagmod.scan_mcap(f, batches=True):       # what a linear reader reads
                pass
            continue
        wanted = {cid for cid, topic in ids.items() if topic in sel.topics}
        checked += bagmod.check_chunks(f, info.chunks[f], ids, wanted, sel.begin_ns, sel.end_ns)
    return checked


# --------------------------------------------------------------------------- what a replay did

@dataclass
class ReplayResult:
    """What one replay did: ``exit_code`` (0 played, 1 a file could not be read any more,
    128 + N stopped by signal N), ``published`` (messages played), ``path`` (the bag's
    .mcap file), ``play_s`` (wall seconds of playing; None when it did not get that far),
    ``unacknowledged`` (reliable topics whose subscribers had not acknowledged every
    message within the acknowledgement timeout), ``stopped_by`` (the signal number, or
    None), ``error`` (why a file could not be read, or None) and ``last_log_time_ns`` (of
    the last message played, or None)."""
    exit_code: int
    published: int
    path: Path
    play_s: float | None = None
    unacknowledged: list[str] = field(default_factory=list)
    stopped_by: int | None = None
    error: str | None = None
    last_log_time_ns: int | None = None

    @property
    def ok(self) -> bool:
        """Played to the end."""
        return self.exit_code == 0


# --------------------------------------------------------------------------- what to play

@dataclass
class Selection:
    """What one pass plays: data topics, where ``/clock`` comes from, the log-time window."""
    topics: list[str]          # topics read from the bag and published as recorded
    clock: str                 # "bag" or "player"
    begin_ns: int              # first log time played (inclusive)
    end_ns: int | None         # exclusive; None: to the end


def select(info: BagInfo, topics: list[str] | None = None, start_offset_s: float = 0.0,
           duration_s: float | None = None, clock: str = "auto") -> Selection:
    if clock not in CLOCK_CHOICES:
        raise InputError("--clock", clock, "one of " + ", ".join(CLOCK_CHOICES))
    has_clock = CLOCK_TOPIC in info.topics
    if clock == "auto":
        clock = "bag" if has_clock else "player"
    if clock == "bag" and not has_clock:
        raise InputError("--clock", "bag", "'player' or 'auto': this bag has no /clock topic")
    if topics:
        unknown = [t for t in topics if t not in info.topics]
        if unknown:
            raise InputError("--topics", unknown[0] if len(unknown) == 1 else unknown,
                             "topics of the bag: " + ", ".join(sorted(info.topics)))
        chosen = list(dict.fromkeys(topics))
    else:
        chosen = list(info.topics)
    if clock == "bag" and CLOCK_TOPIC not in chosen:
        chosen.append(CLOCK_TOPIC)
    if clock == "player":
        chosen = [t for t in chosen if t != CLOCK_TOPIC]      # the player's clock replaces it
        if not chosen:
            raise InputError("--topics", topics, "at least one topic besides /clock with --clock player")
    offset_s = non_negative("--start-offset [s]", start_offset_s)
    span_s = (info.end_ns - info.start_ns) * 1e-9
    if offset_s > span_s:
        raise InputError("--start-offset [s]", start_offset_s, f"at most the bag's duration, {span_s:.9g} s")
    begin = info.start_ns + round(offset_s * 1e9)
    end = None
    if duration_s is not None:
        # a window reaching past the bag's last message plays to its end
        left_s = (info.end_ns + 1 - begin) * 1e-9
        d = positive("--duration [s]", duration_s)
        end = None if d >= left_s else begin + round(d * 1e9)
    return Selection(chosen, clock, begin, end)


#: the fastest rate: the player node's ``rate`` parameter has the same range
MAX_RATE = 1e9
#: the longest wait for acknowledgements [s]
MAX_ACK_TIMEOUT_S = 3600.0
#: a ROS 2 node name: letters, digits and underscores, not starting with a digit
NODE_NAME = re.compile(r"[A-Za-z_][A-Za-z0-9_]{0,254}")


def check_rate(rate: float) -> float:
    """``--rate`` and the node's ``rate`` parameter: a number in [0, MAX_RATE] (0: as
    fast as possible)."""
    if isinstance(rate, bool) or not isinstance(rate, (int, float)) or not math.isfinite(rate) or not \
            0 <= rate <= MAX_RATE:
        raise InputError("--rate", rate, f"a number in [0, {MAX_RATE:g}] (1 real time, 2 twice as fast, "
                         "0 as fast as possible)")
    return float(rate)


def check_node_name(name: str) -> str:
    """``--node-name``: a ROS 2 node name (:data:`NODE_NAME`; a leading / is dropped)."""
    bare = name[1:] if isinstance(name, str) and name.startswith("/") else name
    if not isinstance(bare, str) or not NODE_NAME.fullmatch(bare):
        raise InputError("--node-name", name, "a ROS 2 node name: letters, digits and underscores, not starting "
                         "with a digit, at most 255 characters")
    return bare


def seconds(t_ns: int) -> str:
    """A log time [ns] in seconds, exactly (nine decimals): how the player names times."""
    sign, t = ("-", -int(t_ns)) if t_ns < 0 else ("", int(t_ns))
    return f"{sign}{t // 1_000_000_000}.{t % 1_000_000_000:09d}"


def iter_messages(info: BagInfo, sel: Selection) -> Iterator[tuple[int, str, bytes]]:
    """``(log_time_ns, topic, serialized bytes)`` of the selection in log-time order
    (ties in file order: the mcap reader orders by log time, then position), merged
    over the bag's files. A file that cannot be read raises BagDamagedError."""
    def one(f: Path):
        with open(f, "rb") as stream:
            reader = make_reader(stream)
            try:
                for _, channel, message in reader.iter_messages(topics=sel.topics, starting_at=sel.begin_ns,
                                                               ending_before=sel.end_ns, log_time_order=True):
                    yield message.log_time, channel.topic, message.data
            except (*bagmod.SUMMARY_ERRORS, zstandard.ZstdError, RuntimeError) as exc:
                # checked before playing (check_selection): the file changed since
                raise bagmod.BagDamagedError(f, stream.tell(), "record", f"reading it failed ({type(exc).__name__}: "
                                             f"{exc})"[:300]) from None

    streams = [one(f) for f in info.files]
    if len(streams) == 1:
        yield from streams[0]
    else:
        yield from heapq.merge(*streams, key=lambda m: m[0])


# --------------------------------------------------------------------------- QoS

_INFINITE_S = 9223372036


def qos_from_offers(offers: list[dict], lossless: bool = False, message_count: int = 0) -> dict:
    """One QoS (``history``, ``depth``, ``reliability``, ``durability``, and
    ``deadline_ns``/``lifespan_ns`` when finite) for a topic's publisher, from the offered
    profiles recorded for it. Several offers: reliable only if every publisher offered
    it, transient local only if every one did (a subscriber that matched all recorded
    publishers then matches the player), the deepest history.

    ``lossless`` (what the player uses): a player that runs ahead of a subscriber
    (``--rate 0``) must hold every reliable message until it is acknowledged: with
    keep-last N, the N+1-th message not yet acknowledged silently replaces the oldest.
    A volatile topic gets keep-all history; a transient-local one keeps keep-last (what a
    late subscriber gets) with a depth of at least its ``message_count`` in the bag, so
    no message of it can be replaced (the recorded depth says little: a graph reports a
    remote publisher's history as unknown, depth 0, which gave depth 10 and lost
    statuses at ``--rate 0``); with no count known, keep-all. History takes no part in
    QoS matching, so every subscriber that matched the recorded publisher matches this
    one."""
    out = _qos_from_offers(offers)
    if lossless and out["reliability"] == "reliable":
        if out["durability"] == "volatile" or message_count <= 0:
            out["history"] = "keep_all"
        else:
            out["depth"] = min(max(out["depth"], int(message_count)), MAX_DEPTH)
    return out


def _qos_from_offers(offers: list[dict]) -> dict:
    if not offers:
        return {"history": "keep_last", "depth": 10, "reliability": "reliable", "durability": "volatile"}

    def pol(q, key, default):
        v = str(q.get(key, default)).lower()
        return default if v in ("system_default", "unknown", "best_available") else v

    rel = {pol(q, "reliability", "reliable") for q in offers}
    dur = {pol(q, "durability", "volatile") for q in offers}
    hist = {pol(q, "history", "keep_last") for q in offers}
    out = {
        "reliability": "reliable" if rel == {"reliable"} else "best_effort",
        "durability": "transient_local" if dur == {"transient_local"} else "volatile",
        "history": "keep_all" if hist == {"keep_all"} else "keep_last",
        "depth": max(int(q.get("depth", 10) or 10) for q in offers),
    }
    for key in ("deadline", "lifespan"):
        ns = []
        for q in offers:
            d = q.get(key) or {}
            sec, nsec = int(d.get("sec", _INFINITE_S)), int(d.get("nsec", 0))
            total = sec * 1_000_000_000 + nsec
            # rmw's infinite, and anything an int64 of nanoseconds cannot hold, is no limit
            ns.append(None if sec >= _INFINITE_S or total >= 2**63 - 1 or total == 0 else total)
        if len(offers) == 1 and ns[0] is not None:
            out[f"{key}_ns"] = ns[0]
    return out


# --------------------------------------------------------------------------- pacing

class PlaybackClock:
    """Sim time (log time, ns) -> wall time (s): ``wall = anchor_wall + (t - anchor_sim) / rate``.

    The anchor moves to "now" at :meth:`start`, :meth:`resume` and :meth:`set_rate`, so a
    pause or a rate change never makes the player rush to catch up. Rate 0: no waiting.
    """

    def __init__(self, rate: float, now: Callable[[], float] = time.monotonic):
        self.rate = check_rate(rate)
        self._now = now
        self.anchor_wall = now()
        self.anchor_sim_ns = 0

    def start(self, sim_ns: int) -> None:
        self.anchor_wall, self.anchor_sim_ns = self._now(), int(sim_ns)

    def sim_now_ns(self) -> int:
        """Where the playback would be now, in sim time (for re-anchoring)."""
        if self.rate == 0:
            return self.anchor_sim_ns
        return self.anchor_sim_ns + round((self._now() - self.anchor_wall) * self.rate * 1e9)

    def set_rate(self, rate: float, position_ns: int) -> None:
        """New rate from ``position_ns`` (where the playback is: see the player) on."""
        self.rate = check_rate(rate)
        self.start(position_ns)

    def resume(self, sim_ns: int) -> None:
        self.start(sim_ns)

    def wall_at(self, sim_ns: int) -> float | None:
        """Wall time (monotonic) at which ``sim_ns`` is due; None: due now (rate 0)."""
        if self.rate == 0:
            return None
        return self.anchor_wall + (sim_ns - self.anchor_sim_ns) * 1e-9 / self.rate


# --------------------------------------------------------------------------- the library call
