"""The ``recorder`` node's parameters (no ROS): declared by the node, checked by ``pusupu run``.

Defaults come from ``config/recorder.yaml`` (which must have exactly these keys)."""

from pusupu_common.config import check_keys, shipped_yaml
from pusupu_common.params import Param, Schema

# name: (type, description, extra)
_TABLE = {
    "bag_path": ("string", "bag directory to create (must not exist)", {"read_only": True}),
    "topics": ("string_array", "topics to record, each 'NAME:TYPE' (TYPE like sensor_msgs/msg/JointState)",
               {"read_only": True}),
    # not read-only: node_base sets an empty array default after declaring it, which rclpy
    # refuses for a read-only parameter (it would stay uninitialized)
    "block_topics": ("string_array", "topics recorded from the nodes' record blocks on /pusupu/record "
                     "(pusupu_msgs/RecordBlock: each block carries the bytes its node published), each "
                     "'NAME:TYPE'; not subscribed directly; read at configure", {}),
    "compression": ("string", "MCAP chunk compression", {"read_only": True, "choices": ("zstd", "lz4", "none")}),
    "chunk_size_bytes": ("integer", "uncompressed MCAP chunk size [bytes]",
                         {"read_only": True, "range": (1024, 1 << 30)}),
    "flush_period_s": ("double", "wall time after which a non-empty chunk is written [s]", {"range": (0.0, 60.0)}),
    "qos_depth": ("integer", "keep-last depth of each reliable subscription [messages]",
                  {"read_only": True, "range": (1, 1_000_000)}),
    "counts_path": ("string", "where the per-topic counts JSON is written (empty: <bag_path>.counts.json)",
                    {"read_only": True}),
    "pending_limit": ("integer", "messages held while waiting for the first /clock",
                      {"read_only": True, "range": (0, 1_000_000)}),
    "diagnostics_period_s": ("double", "wall period of the counts status on /diagnostics [s]",
                             {"read_only": True, "range": (0.05, 60.0)}),
}


def _schema() -> Schema:
    defaults = shipped_yaml("pusupu_bag_transport", "recorder.yaml")
    check_keys(defaults, set(_TABLE), where="pusupu_bag_transport/config/recorder.yaml")
    return Schema("recorder", [Param(n, t, defaults[n], d, **extra) for n, (t, d, extra) in _TABLE.items()])


SCHEMA = _schema()
