"""Test helper: a small bag of several message types and QoS, written with the project's
bag writer, and what it holds (per topic, in order: log time and bytes)."""
from __future__ import annotations

from pathlib import Path

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from geometry_msgs.msg import WrenchStamped
from rclpy.serialization import serialize_message
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from std_msgs.msg import String

from pusupu_bag.metadata import offered_qos
from pusupu_bag.writer import BagWriter

T0_NS = 2_000_000_000
TYPES = {"/clock": "rosgraph_msgs/msg/Clock", "/pusupu/joint_states": "sensor_msgs/msg/JointState",
         "/pusupu/load_cell": "geometry_msgs/msg/WrenchStamped", "/diagnostics": "diagnostic_msgs/msg/DiagnosticArray",
         "/note": "std_msgs/msg/String"}
LATCHED = {"/diagnostics"}


def _stamp(msg_stamp, t_ns: int) -> None:
    msg_stamp.sec, msg_stamp.nanosec = divmod(t_ns, 1_000_000_000)


def make_bag(bag_dir: Path, n_steps: int = 400, dt_ns: int = 1_000_000,
             late_status: bool = False) -> dict[str, list[tuple[int, bytes]]]:
    """``n_steps`` steps from T0_NS: /clock and joint states every step, the load cell every
    second step, a diagnostics status every 100 (transient local), a String (no header)
    every 50 from step 25 on. With ``late_status``, one more status stamped at step 1 is
    written last (as a recorder writes a transient-local status that reached it late), so
    the file is not in log-time order. Returns ``{topic: [(log_time_ns, bytes), ...]}`` in
    file order."""
    keep_all = offered_qos(history="keep_all", depth=1000)
    qos = {t: [keep_all] for t in TYPES}
    qos["/diagnostics"] = [offered_qos(durability="transient_local", depth=100)]
    qos["/note"] = [offered_qos(depth=1)]      # a publisher that kept only its last message
    out: dict[str, list[tuple[int, bytes]]] = {t: [] for t in TYPES}
    with BagWriter(bag_dir, chunk_size_bytes=16 * 1024) as w:   # several chunks
        for t, ty in TYPES.items():
            w.add_topic(t, ty, qos[t])

        def put(topic, msg, t_ns):
            data = serialize_message(msg)
            # DDS carries payloads in multiples of 4 bytes (zeros appended), so a bag
            # recorded from DDS holds them padded: write them as a recorder receives them
            data += bytes(-len(data) % 4)
            w.write(topic, data, t_ns)
            out[topic].append((t_ns, data))

        for k in range(n_steps):
            t = T0_NS + k * dt_ns
            c = Clock()
            _stamp(c.clock, t)
            put("/clock", c, t)
            js = JointState()
            _stamp(js.header.stamp, t)
            js.name = ["a", "b", "c"]
            js.position = [k * 1e-3, -k * 1e-3, 0.5]
            js.effort = [float(k), 2.0, -3.0]
            put("/pusupu/joint_states", js, t)
            if k % 2 == 0:
                lc = WrenchStamped()
                _stamp(lc.header.stamp, t)
                lc.wrench.force.z = 100.0 + k
                put("/pusupu/load_cell", lc, t)
            if k % 100 == 0:
                d = DiagnosticArray()
                _stamp(d.header.stamp, t)
                d.status = [DiagnosticStatus(name="plant", message=f"step {k}", hardware_id="plant")]
                put("/diagnostics", d, t)
            if k % 50 == 25:
                put("/note", String(data=f"note {k}"), t)
        if late_status:
            d = DiagnosticArray()
            _stamp(d.header.stamp, T0_NS + dt_ns)
            d.status = [DiagnosticStatus(name="pmac", message="configured", hardware_id="pmac")]
            put("/diagnostics", d, T0_NS + dt_ns)
    return out


def listener_args(topics=None) -> list[str]:
    return [f"{t}:{ty}" + (":transient_local" if t in LATCHED else "") for t, ty in TYPES.items()
            if topics is None or t in topics]


def play_order(expected) -> list[tuple[int, str, bytes]]:
    """Every message as (log time, topic, bytes) in the order make_bag wrote them: log
    time, then TYPES order within a step, which is the bag's log-time order (ties in file
    order) that the player follows."""
    out = []
    idx = {t: 0 for t in expected}
    for ts in sorted({t for msgs in expected.values() for t, _ in msgs}):
        for topic in TYPES:
            msgs = expected[topic]
            if idx[topic] < len(msgs) and msgs[idx[topic]][0] == ts:
                out.append((ts, topic, msgs[idx[topic]][1]))
                idx[topic] += 1
    return out
