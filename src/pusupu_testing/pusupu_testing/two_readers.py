"""Test helper: a bag read by rosbags (an independent pure-Python reader) and compared,
message by message and field by field, with what pusupu_bag.reader (mcap + mcap_ros2)
decodes from it."""
from __future__ import annotations

from pathlib import Path

import numpy as np


def rosbags_messages(bag_dir: Path) -> dict[str, list[tuple[int, object]]]:
    """``{topic: [(log_time_ns, msg), ...]}`` in log-time order, decoded by rosbags with the
    bag's own schemas (pusupu_msgs are in no typestore)."""
    from rosbags.highlevel import AnyReader
    from rosbags.typesys import Stores, get_typestore
    out: dict[str, list] = {}
    with AnyReader([Path(bag_dir)], default_typestore=get_typestore(Stores.ROS2_JAZZY)) as reader:
        for conn, t, raw in reader.messages(connections=reader.connections):
            out.setdefault(conn.topic, []).append((t, reader.deserialize(raw, conn.msgtype)))
    for msgs in out.values():
        msgs.sort(key=lambda tm: tm[0])
    return out


def _numbers(x) -> np.ndarray:
    if isinstance(x, (bytes, bytearray)):
        return np.frombuffer(bytes(x), dtype=np.uint8)
    return np.atleast_1d(np.asarray(x))


def assert_same(a, b, where: str = "msg") -> None:
    """``a`` decoded by mcap_ros2, ``b`` by rosbags: every field equal, floats bit for bit."""
    slots = getattr(type(a), "__slots__", None)
    if slots is not None and not isinstance(a, (bytes, str)):
        for f in slots:
            assert_same(getattr(a, f), getattr(b, f), f"{where}.{f}")
        return
    if isinstance(a, str) or isinstance(b, str):
        assert a == b, (where, a, b)
        return
    if isinstance(a, (list, tuple)) and a and (isinstance(a[0], str) or hasattr(type(a[0]), "__slots__")):
        assert len(a) == len(b), (where, len(a), len(b))
        for i, (x, y) in enumerate(zip(a, b)):
            assert_same(x, y, f"{where}[{i}]")
        return
    x, y = _numbers(a), _numbers(b)
    assert x.shape == y.shape, (where, x.shape, y.shape)
    if x.dtype.kind == "f" or y.dtype.kind == "f":
        xb, yb = x.astype(np.float64).tobytes(), y.astype(np.float64).tobytes()
        assert xb == yb, (where, a, b)
    else:
        assert x.astype(np.int64).tolist() == y.astype(np.int64).tolist(), (where, a, b)


def assert_bags_read_alike(ours: dict[str, list], theirs: dict[str, list]) -> int:
    """Same topics, counts, log times and values; returns the number of messages compared."""
    assert set(ours) == set(theirs), (sorted(ours), sorted(theirs))
    n = 0
    for topic, msgs in ours.items():
        other = theirs[topic]
        assert len(msgs) == len(other), (topic, len(msgs), len(other))
        for k, ((t, a), (u, b)) in enumerate(zip(msgs, other)):
            assert t == u, (topic, k, t, u)
            assert_same(a, b, f"{topic}[{k}]")
            n += 1
    return n

