# The recorder node's parameters (format: pusupu_common/param_schema.py); its defaults
# are these (ros2 param describe /recorder NAME shows the descriptions).
node: recorder
description: records the graph's topics and the nodes' record blocks into an MCAP bag
parameters:
  bag_path:
    type: string
    default: ""
    description: bag directory to create (must not exist)
    read_only: true
  topics:
    type: string_array
    default: []
    description: topics to record, each 'NAME:TYPE' (TYPE like sensor_msgs/msg/JointState)
    read_only: true
  # not read-only: node_base sets an empty array default after declaring it, which rclpy
  # refuses for a read-only parameter (it would stay uninitialized); read at configure
  block_topics:
    type: string_array
    default: []
    description: "topics recorded from the nodes' record blocks on /pusupu/record (pusupu_msgs/RecordBlock:
      each block carries the bytes its node published), each 'NAME:TYPE'; not subscribed directly; read at
      configure"
    run_time: false
  compression:
    type: string
    default: zstd
    description: MCAP chunk compression
    choices: [zstd, lz4, none]
    read_only: true
  chunk_size_bytes:
    type: integer
    default: 786432           # 768 KiB uncompressed, the mcap C++ writer's (rosbag2's) default
    unit: bytes
    description: uncompressed MCAP chunk size [bytes]
    range: [1024, 1073741824]
    read_only: true
  flush_period_s:
    type: double
    default: 1.0
    unit: s
    description: wall time after which a non-empty chunk is written [s]
    range: [0.0, 60.0]
  qos_depth:
    type: integer
    default: 5000             # 5 s at 1 kHz
    unit: messages
    description: keep-last depth of each reliable subscription [messages]
    range: [1, 1000000]
    read_only: true
  counts_path:
    type: string
    default: ""
    description: "where the per-topic counts JSON is written (empty: <bag_path>.counts.json)"
    read_only: true
  pending_limit:
    type: integer
    default: 10000
    unit: messages
    description: messages held while waiting for the first /clock
    range: [0, 1000000]
    read_only: true
  diagnostics_period_s:
    type: double
    default: 1.0
    unit: s
    description: wall period of the counts status on /diagnostics [s]
    range: [0.05, 60.0]
    read_only: true
