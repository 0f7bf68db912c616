"""rclpy QoS profiles made from the graph contract's plain QoS (the one place that does).

:func:`profile` turns a :class:`pusupu_common.contract.Qos` into an
``rclpy.qos.QoSProfile``; the profiles every node, the recorder, the player and the
graph monitor use are made here from :mod:`pusupu_common.contract`, so a QoS is written
once, as data, and the ROS-free code (analysis, docs, tests) reads the same data.
"""

from __future__ import annotations

from rclpy.duration import Duration
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

from pusupu_common import contract
from pusupu_common.validation import InputError

_RELIABILITY = {"reliable": ReliabilityPolicy.RELIABLE, "best_effort": ReliabilityPolicy.BEST_EFFORT}
_DURABILITY = {"volatile": DurabilityPolicy.VOLATILE, "transient_local": DurabilityPolicy.TRANSIENT_LOCAL}
_HISTORY = {"keep_last": HistoryPolicy.KEEP_LAST, "keep_all": HistoryPolicy.KEEP_ALL}


def profile(q: contract.Qos, deadline_ns: int | None = None, lifespan_ns: int | None = None) -> QoSProfile:
    """The rclpy profile of a contract QoS (``deadline_ns``, ``lifespan_ns``: optional,
    as a bag's offered QoS may carry them)."""
    for what, table, value in (("reliability", _RELIABILITY, q.reliability), ("durability", _DURABILITY, q.durability),
                               ("history", _HISTORY, q.history)):
        if value not in table:
            raise InputError(f"QoS {what}", value, "one of " + ", ".join(table))
    kw = {k: Duration(nanoseconds=int(v)) for k, v in (("deadline", deadline_ns), ("lifespan", lifespan_ns))
          if v is not None}
    return QoSProfile(history=_HISTORY[q.history], depth=max(1, int(q.depth)),
                      reliability=_RELIABILITY[q.reliability], durability=_DURABILITY[q.durability], **kw)


DATA_QOS = profile(contract.DATA_QOS)
CLOCK_QOS = profile(contract.CLOCK_QOS)
RECORD_QOS = profile(contract.RECORD_QOS)
DIAGNOSTICS_QOS = profile(contract.DIAGNOSTICS_QOS)
RUN_CONTROL_QOS = profile(contract.RUN_CONTROL_QOS)
QOS = {k: profile(q) for k, q in contract.QOS.items()}


def topic_qos(topic: str) -> QoSProfile:
    """The profile of a contract topic (:data:`pusupu_common.contract.TOPICS`); the data
    QoS for a topic outside the contract."""
    t = contract.TOPIC.get(topic)
    return DATA_QOS if t is None else QOS[t.qos]
