"""The lockstep protocol of the graph's nodes: joining a step's messages, stamps to
steps, and the published counts every node reports.

A ROS module. The graph contract itself (topic names, QoS, fields, status keys) is
plain data in :mod:`pusupu_common.contract`; the rclpy QoS profiles are made from it in
:mod:`pusupu_ros.qos`, the bytes (CDR templates, record blocks) are in
:mod:`pusupu_ros.cdr`. Their names are importable from here too, for the ROS side's
callers.

Time: step k of a run is at t_k = k * dt exactly, with dt a whole number of
nanoseconds (``timebase``); every message of step k carries the stamp t_k, and a node that
receives a stamp recovers k = stamp_ns / dt_ns exactly (no rounding drift
over long runs).
"""

from __future__ import annotations

from builtin_interfaces.msg import Time

from pusupu_common.contract import (  # noqa: F401 - the contract's names, for the ROS side's callers
    AXIS_NAMES, BLOCK_SOURCES, BLOCK_TOPICS, COUNT_PREFIX, DIRECT_TOPICS, FAULT_COMMAND_TIMEOUT, FORCE_AXIS_NAME,
    GRAPH, KEY_FAULT, KEY_LOAD_CELL_CLIPPED, KEY_LOAD_CELL_NOISE, KEY_PAUSED, KEY_SCHEDULING, KEY_STEP,
    KEY_SUBSTEPS, KEY_T_S, NAMESPACE, POSITION_AXIS_NAMES, RECORD_PUBLISHERS, RECORDED_PREFIX, RUN_CONTROL_TYPE,
    RUN_PAUSE, RUN_RESUME, SETPOINT_TOPICS, STAMP_FIELDS, STATUS_CONFIGURED, STATUS_COUNTS_NAME, STATUS_PAUSED,
    STATUS_RESUMED, STATUS_RUN_COMPLETE, TIMING_KEYS_LOCKSTEP, TIMING_KEYS_REALTIME, TOPIC, TOPIC_CLOCK,
    TOPIC_DIAGNOSTICS, TOPIC_DSP_COMMAND, TOPIC_DSP_STATE, TOPIC_FORCE_SETPOINT, TOPIC_JOINT_STATES,
    TOPIC_LOAD_CELL, TOPIC_PLATFORM_POSE, TOPIC_PMAC_COMMAND, TOPIC_PMAC_STATE, TOPIC_RECORD, TOPIC_RUN_CONTROL,
    TOPIC_SETPOINTS, TOPIC_SLIDER_REFERENCE, TOPIC_TYPES, TOPICS, Topic, counts_of_values, timing_keys,
    topics_markdown)
from pusupu_ros.cdr import (  # noqa: F401 - the bytes of the lockstep topics, for the ROS side's callers
    CdrTemplate, LayoutError, RecordBuffer, decode_record_block, decode_strict, encode_record_block, layout_of,
    template_of)
from pusupu_ros.qos import CLOCK_QOS, DATA_QOS, DIAGNOSTICS_QOS, QOS, RECORD_QOS, RUN_CONTROL_QOS  # noqa: F401
from pusupu_common.validation import InputError




class CountedDiagnostics:
    """Mixin for a ManagedNode that counts what it publishes, per topic, in
    ``self.published`` (``/diagnostics`` included). ``diagnose(..., with_counts=True)``
    adds the counts as key-values ``"published TOPIC": n`` (this message included), which
    is how the orchestrator learns the published counts (the node's final status, sent
    on deactivate)."""

    def __init__(self, *args, **kwargs):
        self.published: dict[str, int] = {}
        super().__init__(*args, **kwargs)

    def count(self, topic: str) -> None:
        pub = self.published
        pub[topic] = pub.get(topic, 0) + 1

    def diagnose(self, level, message, values=None, name=None, with_counts: bool = False):
        self.count(TOPIC_DIAGNOSTICS)
        if with_counts:
            values = {**(values or {}), **{COUNT_PREFIX + t: n for t, n in sorted(self.published.items())}}
        return super().diagnose(level, message, values, name)


def counts_of(status) -> dict[str, int]:
    """The ``published TOPIC`` counts carried by a DiagnosticStatus (empty if none)."""
    return counts_of_values({kv.key: kv.value for kv in status.values})


def step_of_ns(ns: int, dt_ns: int) -> int:
    """The step index of a time [ns]; refuses a time that is not on the step grid."""
    k, rest = divmod(ns, int(dt_ns))
    if rest:
        raise InputError("message stamp [ns]", ns, f"a multiple of the control period {dt_ns} ns")
    return int(k)


def stamp_ns(stamp: Time) -> int:
    return int(stamp.sec) * 1_000_000_000 + int(stamp.nanosec)


def step_of(stamp: Time, dt_ns: int) -> int:
    """The step index of a stamp; refuses a stamp that is not on the step grid."""
    return step_of_ns(stamp_ns(stamp), dt_ns)


class StepJoiner:
    """Collects messages of one step from several sources; hands over the set
    when all have arrived. Used by every lockstep node, so a node computes step
    k only from inputs stamped k, whatever order they arrive in."""

    def __init__(self, sources: tuple[str, ...], max_pending: int = 100_000):
        self.sources = tuple(sources)
        self.max_pending = max_pending
        self._pending: dict[int, dict[str, object]] = {}

    def put(self, source: str, step: int, msg) -> dict[str, object] | None:
        if source not in self.sources:
            raise InputError("lockstep source", source, "one of " + ", ".join(self.sources))
        slot = self._pending.setdefault(step, {})
        slot[source] = msg
        if len(slot) == len(self.sources):
            del self._pending[step]
            return slot
        if len(self._pending) > self.max_pending:
            oldest = min(self._pending)
            raise InputError("pending lockstep steps", len(self._pending),
                             f"at most {self.max_pending}: step {oldest} never completed "
                             f"(has {sorted(self._pending[oldest])})")
        return None

    def missing(self, step: int) -> list[str]:
        return [s for s in self.sources if s not in self._pending.get(step, {})]
