"""The ``recorder`` node: every configured topic into a rosbag2-compatible MCAP bag.

A managed (lifecycle) node. ``configure`` opens the bag and subscribes (so DDS matching
is done before anything is published); ``activate`` starts recording; ``deactivate``
stops it, flushes and writes the counts file; ``cleanup``, ``shutdown``, SIGINT or
SIGTERM close the bag (summary, footer, metadata.yaml) and write the counts file.

* Subscriptions take the serialized CDR bytes (``raw=True``) and write them unchanged.
  ``block_topics`` are not subscribed: the nodes append every message they publish on
  them to a record block (pusupu_msgs/RecordBlock on ``/pusupu/record``, reliable
  keep-all), and the recorder writes each message of a block under its own topic, the
  bytes as published (one delivery per block instead of one per message).
  QoS: reliable, keep-last ``qos_depth`` (default 5000 = 5 s of a 1 kHz topic), volatile.
* Log time = the message's header stamp when its type starts with a ``std_msgs/Header``
  (read from the bytes), else the latest ``/clock`` time received. Nothing stamped
  before the first ``/clock`` is recorded: messages that arrive before it are held
  (up to ``pending_limit``) and written once it comes if their stamp is not earlier.
* Counts per topic (received, recorded, dropped before the first clock, ignored while
  inactive) are published on ``/diagnostics`` every ``diagnostics_period_s`` and
  written as JSON to ``counts_path`` (default ``<bag_path>.counts.json``) on
  deactivate and at close; ``metadata.yaml`` in the bag also has the recorded counts.

Run: ``python -m pusupu_bag_transport.recorder_node --ros-args --params-file FILE``
"""

from __future__ import annotations

import json
import os
import sys
import time
from pathlib import Path

from rclpy.clock import Clock, ClockType

from pusupu_msgs.msg import RecordBlock

from pusupu_common import contract
from pusupu_ros import cdr, qos
from pusupu_ros.node_base import LifecycleState, ManagedNode, TransitionCallbackReturn, main as node_main
from pusupu_common.validation import InputError

from pusupu_bag.recorder_params import SCHEMA
from pusupu_bag.definitions import cdr_stamp_ns, message_class, starts_with_header
from pusupu_bag.metadata import offered_qos
from pusupu_bag.writer import BagWriter

CLOCK_TOPIC = contract.TOPIC_CLOCK
CLOCK_TYPE = contract.CLOCK_TYPE

def parse_topics(entries: list[str]) -> list[tuple[str, str]]:
    """``["NAME:TYPE", ...]`` -> ``[(NAME, TYPE), ...]``, refusing malformed entries."""
    out, seen = [], set()
    for e in entries:
        name, sep, tname = e.partition(":")
        if not sep or not name.startswith("/") or tname.count("/") != 2 or "/msg/" not in tname:
            raise InputError("topics entry", e, "'NAME:TYPE' like '/joint_states:sensor_msgs/msg/JointState'")
        if name in seen:
            raise InputError("topics entry", e, "each topic once")
        seen.add(name)
        out.append((name, tname))
    return out


class RecorderNode(ManagedNode):
    clock_from_steps = True      # its own raw /clock subscription sets its clock (no TimeSource one)
    spin_batch_s = 0.005         # off the critical path: messages taken in bursts (node_base)

    def progress(self) -> int:
        return self._taken

    def __init__(self, **kwargs):
        super().__init__("recorder", SCHEMA.spec(), **kwargs)   # recorder_params
        self._writer: BagWriter | None = None
        self._subs = []
        self._timer = None
        self._active = False
        self._topics: list[tuple[str, str]] = []
        self._has_header: dict[str, bool] = {}
        self._record: set[str] = set()
        self._first_clock_ns: int | None = None
        self._last_clock_ns: int | None = None
        self._pending: list[tuple[str, bytes, int]] = []
        self.received: dict[str, int] = {}
        self.dropped_before_clock: dict[str, int] = {}
        self.ignored_inactive: dict[str, int] = {}
        self._counts_written_closed = False
        self._taken = 0

    # -- lifecycle
    def on_configure(self, state: LifecycleState) -> TransitionCallbackReturn:
        try:
            bag_path = self.param("bag_path")
            if not bag_path:
                raise InputError("bag_path", bag_path, "a bag directory path")
            direct = parse_topics(list(self.param("topics")))
            blocks = parse_topics(list(self.param("block_topics")))
            self._topics = parse_topics([f"{t}:{tn}" for t, tn in direct + blocks])    # each topic once
            classes = {t: message_class(tn) for t, tn in self._topics}
            self._writer = BagWriter(bag_path, compression=self.param("compression"),
                                     chunk_size_bytes=self.param("chunk_size_bytes"),
                                     flush_period_s=self.param("flush_period_s"))
        except (InputError, OSError) as exc:
            self.get_logger().error(f"cannot configure: {exc}")
            self.diagnose("ERROR", f"cannot configure: {exc}")
            return TransitionCallbackReturn.FAILURE
        depth = int(self.param("qos_depth"))
        wanted = dict(self._topics)
        block_names = {t for t, _ in blocks}
        wanted_sub = list(direct)            # block topics come in the blocks, /clock too if it is one
        if CLOCK_TOPIC not in wanted:
            wanted_sub.append((CLOCK_TOPIC, CLOCK_TYPE))
            classes[CLOCK_TOPIC] = message_class(CLOCK_TYPE)
        for topic, tname in blocks:
            self._has_header[topic] = starts_with_header(tname)
            for d in (self.received, self.dropped_before_clock, self.ignored_inactive):
                d[topic] = 0
        if blocks:
            self._block_names = block_names
            self._decode_block = cdr.decode_record_block
            for source in contract.BLOCK_SOURCES:        # the nodes' record blocks, the planner's setpoint blocks
                self._subs.append(self.create_subscription(RecordBlock, source, self._on_block, qos.RECORD_QOS,
                                                           raw=True))
        for topic, tname in self._topics:
            self._writer.add_topic(topic, tname, self._offered(topic, depth))
        self._record = set(wanted)
        for topic, tname in wanted_sub:
            self._has_header[topic] = starts_with_header(tname)
            for d in (self.received, self.dropped_before_clock, self.ignored_inactive):
                d[topic] = 0
            # /diagnostics is transient-local (contract.DIAGNOSTICS_QOS): ask for the
            # statuses a writer sent before this reader matched it (contract.recorder_qos)
            sub_qos = qos.profile(contract.recorder_qos(topic, depth))
            self._subs.append(self.create_subscription(
                classes[topic], topic, lambda data, t=topic: self._on_message(t, data), sub_qos, raw=True))
        self._timer = self.create_timer(float(self.param("diagnostics_period_s")), self._on_timer,
                                        clock=Clock(clock_type=ClockType.STEADY_TIME))
        self.get_logger().info(f"bag {bag_path}: {len(self._topics)} topics, configured")
        return TransitionCallbackReturn.SUCCESS

    def on_activate(self, state: LifecycleState) -> TransitionCallbackReturn:
        self._active = True
        return super().on_activate(state)

    def on_deactivate(self, state: LifecycleState) -> TransitionCallbackReturn:
        self._active = False
        if self._writer is not None:
            self._writer.flush()
        self.write_counts()
        return super().on_deactivate(state)

    def on_cleanup(self, state: LifecycleState) -> TransitionCallbackReturn:
        self._close()
        for s in self._subs:
            self.destroy_subscription(s)
        self._subs = []
        if self._timer is not None:
            self.destroy_timer(self._timer)
            self._timer = None
        return TransitionCallbackReturn.SUCCESS

    #: wall time [s] the recorder keeps taking record blocks after a stop signal
    DRAIN_S = 3.0

    def drain(self, spin_once) -> None:
        """Told to stop while recording (the orchestrator gone, Ctrl-C to the group): the
        other nodes got the same signal and send their last record block before they leave
        (lockstep.RecordBuffer.flush_and_wait). Take blocks until no writer of a block topic
        is left, or DRAIN_S, so those last blocks reach the bag."""
        if not self._active or self._writer is None:
            return
        end = time.monotonic() + self.DRAIN_S
        while time.monotonic() < end and (self.count_publishers(contract.TOPIC_RECORD)
                                          + self.count_publishers(contract.TOPIC_SETPOINTS)) > 0:
            spin_once(0.05)
        for _ in range(100_000):              # what is still queued
            n = self.progress()
            spin_once(0.0)
            if self.progress() == n:
                break

    def on_exit(self) -> None:
        self._active = False
        self._close()

    # -- messages
    def _offered(self, topic: str, depth: int) -> list[dict]:
        """Offered QoS of the publishers seen now (rosbag2 records them), else ours."""
        out = []
        for info in self.get_publishers_info_by_topic(topic):
            q = info.qos_profile
            out.append(offered_qos(reliability=q.reliability.name.lower(), durability=q.durability.name.lower(),
                                   history=q.history.name.lower(), depth=q.depth))
        return out or [offered_qos(depth=depth)]

    def _on_message(self, topic: str, data: bytes) -> None:
        self._taken += 1
        self.received[topic] += 1
        is_clock = topic == CLOCK_TOPIC
        stamp = cdr_stamp_ns(data) if is_clock else None
        if is_clock:
            self.set_sim_time_ns(stamp)
        if not self._active or self._writer is None:
            self.ignored_inactive[topic] += 1
            return
        if not is_clock and self._has_header[topic]:
            stamp = cdr_stamp_ns(data)
        if is_clock:
            self._last_clock_ns = stamp
            if self._first_clock_ns is None:
                self._first_clock_ns = stamp
                pending, self._pending = self._pending, []
                for t, d, s in pending:
                    self._write(t, d, s)
        if self._first_clock_ns is None:
            if stamp is not None and len(self._pending) < int(self.param("pending_limit")):
                self._pending.append((topic, bytes(data), stamp))
            else:
                self.dropped_before_clock[topic] += 1
            return
        # _write, inlined (once per message)
        if topic in self._record:
            log_time_ns = stamp if stamp is not None else self._last_clock_ns
            if log_time_ns < self._first_clock_ns:
                self.dropped_before_clock[topic] += 1
            else:
                self._writer.write(topic, data, log_time_ns)

    def _on_block(self, data: bytes) -> None:
        """A node's record block: each message as if it had been received on its topic."""
        _, msgs = self._decode_block(data)
        names, on_message = self._block_names, self._on_message
        for topic, _, payload in msgs:
            if topic in names:
                on_message(topic, payload)

    def _write(self, topic: str, data: bytes, log_time_ns: int) -> None:
        if topic not in self._record:
            return
        if log_time_ns < self._first_clock_ns:
            self.dropped_before_clock[topic] += 1
            return
        self._writer.write(topic, data, log_time_ns)

    def _on_timer(self) -> None:
        if self._writer is not None and not self._writer.closed:
            self._writer.maybe_flush()
            self.diagnose("OK", "recording" if self._active else "not recording",
                          {f"{contract.RECORDED_PREFIX}{t}": n for t, n in self._writer.counts.items()},
                          name=contract.STATUS_COUNTS_NAME)

    # -- counts and close
    def counts(self) -> dict:
        return {
            "bag": str(self._writer.path) if self._writer else "",
            "closed": bool(self._writer and self._writer.closed),
            "first_clock_ns": self._first_clock_ns,
            "recorded": self._writer.counts if self._writer else {},
            "received": dict(self.received),
            "dropped_before_clock": dict(self.dropped_before_clock),
            "ignored_inactive": dict(self.ignored_inactive),
        }

    def write_counts(self) -> Path | None:
        if self._writer is None:
            return None
        path = Path(self.param("counts_path") or f"{self._writer.path}.counts.json")
        tmp = path.with_name(path.name + ".tmp")
        tmp.write_text(json.dumps(self.counts(), indent=2))
        os.replace(tmp, path)
        return path

    def _close(self) -> None:
        if self._writer is not None and not self._writer.closed:
            summary = self._writer.close()
            self.write_counts()
            self.get_logger().info(f"bag {summary.path} closed: {summary.message_count} messages")


def main(args: list[str] | None = None) -> int:
    return node_main(RecorderNode, args)


if __name__ == "__main__":
    sys.exit(main())
