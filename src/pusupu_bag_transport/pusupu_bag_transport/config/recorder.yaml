# Defaults of the recorder node (pusupu_bag_transport.recorder_node); descriptions and
# ranges are declared with the parameters (ros2 param describe /recorder NAME).
bag_path: ""              # bag directory to create (required at configure)
topics: []                # "NAME:TYPE" entries, e.g. "/joint_states:sensor_msgs/msg/JointState"
block_topics: []          # "NAME:TYPE" entries recorded from the record blocks on /pusupu/record
compression: zstd         # zstd | lz4 | none (per MCAP chunk)
chunk_size_bytes: 786432  # 768 KiB uncompressed, the mcap C++ writer's (rosbag2's) default
flush_period_s: 1.0       # wall time after which a non-empty chunk is written out
qos_depth: 5000           # reliable keep-last depth per subscription: 5 s at 1 kHz
counts_path: ""           # counts JSON; empty = <bag_path>.counts.json
pending_limit: 10000      # messages held while waiting for the first /clock
diagnostics_period_s: 1.0 # wall period of the counts status on /diagnostics
