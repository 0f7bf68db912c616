"""Test helper: write JointState messages into a bag, flushing every K messages and
reporting each flush on stdout, then hang (the test kills this process with SIGKILL).

    python bag_crash_writer.py BAG_DIR N_TOTAL FLUSH_EVERY
Messages after the last reported flush stay in the open chunk and are lost by design.
"""
import sys
import time

from rclpy.serialization import serialize_message
from sensor_msgs.msg import JointState

from pusupu_bag.writer import BagWriter


def main() -> None:
    bag_dir, n_total, every = sys.argv[1], int(sys.argv[2]), int(sys.argv[3])
    # flush_period_s huge: only the explicit flushes below close chunks
    w = BagWriter(bag_dir, chunk_size_bytes=1 << 30, flush_period_s=1e9)
    w.add_topic("/joint_states", "sensor_msgs/msg/JointState")
    for k in range(n_total):
        m = JointState()
        m.header.stamp.sec, m.header.stamp.nanosec = divmod(k * 1_000_000, 1_000_000_000)
        m.name = ["a", "b"]
        m.position = [float(k), -float(k)]
        # no empty float64 arrays: for those serialize_message returns rmw's size estimate,
        # bytes past the CDR message that strict readers (rosbags) refuse
        m.velocity = [0.5, 0.25]
        m.effort = [1.0, 2.0]
        w.write("/joint_states", serialize_message(m), k * 1_000_000)
        if (k + 1) % every == 0:
            w.flush()
            print(f"flushed {k + 1}", flush=True)
    print("done", flush=True)
    time.sleep(600)


if __name__ == "__main__":
    main()
