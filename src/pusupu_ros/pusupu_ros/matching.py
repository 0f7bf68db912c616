"""A node's in-loop writers matched by their readers before its first message.

The orchestrator starts the lockstep once every publisher/subscriber pair of the graph is
visible in the ROS graph and ``settle_s`` has passed. Visible is not matched: on a busy
machine a DDS reader can still be matching its writer when the first message goes out,
and a volatile writer keeps a message only for the readers it has matched when it writes
it. A lost first message (the planner's first setpoint block, the plant's step 0) stalls
the lockstep at step 0. So each node, as it activates, waits until each of its in-loop
publishers has matched as many subscriptions as the graph contract names readers of its
topic. Once a reliable writer has matched a reader, the message reaches it even if the
reader's own side matches later (the writer resends until acknowledged).
"""

from __future__ import annotations

import time
from collections.abc import Mapping

from pusupu_common import contract

#: how long a node waits for its readers before it goes on (and says which were missing);
#: matching after the graph is visible takes milliseconds, seconds on a loaded machine
MATCH_TIMEOUT_S = 10.0
_POLL_S = 0.005


def expected_readers(topic: str) -> int:
    """How many of the graph's nodes read ``topic`` (its contract row's subscribers)."""
    return len(contract.TOPIC[topic].subscribers)


def wait_for_readers(node, publishers: Mapping[str, object], timeout_s: float = MATCH_TIMEOUT_S) -> list[str]:
    """Wait until each of ``node``'s publishers (topic -> rclpy Publisher) has matched at
    least :func:`expected_readers` subscriptions. Discovery runs on the middleware's own
    threads, so polling ``get_subscription_count`` needs no spinning. Returns the topics
    still short of readers after ``timeout_s`` (empty when all matched), and logs them as
    a warning: the node goes on (a node started alone, for a test or by hand, has none)."""
    end = time.monotonic() + timeout_s
    while True:
        short = [t for t, p in publishers.items() if p.get_subscription_count() < expected_readers(t)]
        if not short or time.monotonic() >= end:
            break
        time.sleep(_POLL_S)
    if short:
        node.get_logger().warning(f"starting without every reader matched after {timeout_s:g} s: "
                                  + ", ".join(f"{t} ({expected_readers(t)} expected)" for t in short))
    return short
