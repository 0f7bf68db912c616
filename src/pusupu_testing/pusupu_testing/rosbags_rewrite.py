"""A bag rewritten by another tool: rosbags reads it and its own writer writes it again."""
from __future__ import annotations

from pathlib import Path


def rewrite_with_rosbags(src: Path, dst: Path, rename_joints: bool = False) -> None:
    """Every message of ``src`` through rosbags (deserialized, serialized again) into a
    bag that rosbags' own writer writes (MCAP storage), with rosbags' message
    definitions; ``rename_joints`` changes the JointState names (another layout)."""
    from rosbags.rosbag2 import Reader, StoragePlugin, Writer
    from rosbags.typesys import Stores, get_types_from_msg, get_typestore

    from pusupu_bag.definitions import message_definition
    from pusupu_ros import lockstep as ls
    store = get_typestore(Stores.ROS2_JAZZY)
    for name in set(ls.TOPIC_TYPES.values()):
        if name.startswith("pusupu_msgs/"):
            store.register(get_types_from_msg(message_definition(name).split("\n" + "=" * 80)[0], name))
    with Reader(src) as reader, Writer(dst, version=9, storage_plugin=StoragePlugin.MCAP) as writer:
        conns = {c.id: writer.add_connection(c.topic, c.msgtype, typestore=store) for c in reader.connections}
        for conn, t, data in reader.messages():
            msg = store.deserialize_cdr(data, conn.msgtype)
            if rename_joints and conn.msgtype == "sensor_msgs/msg/JointState":
                msg.name = [f"joint_{i}" for i in range(len(msg.name))]
            writer.write(conns[conn.id], t, store.serialize_cdr(msg, conn.msgtype))
