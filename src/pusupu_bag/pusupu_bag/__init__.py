"""pusupu_bag: ROS 2 bags (rosbag2's MCAP storage, metadata.yaml version 9) written and
read without ROS: message type names and CDR bytes in, CDR bytes or mcap_ros2's
pure-Python decoded messages out. It imports no rclpy and no message package
(:func:`message_class` imports one when called, for the nodes that publish).

``import pusupu_bag as bag`` gives the public names below. The modules, each importing
only those listed before it (no circles):

* :mod:`~pusupu_bag.fast_mcap_reader`: the MCAP record scanner (chunks as numpy
  message batches, damage named by byte offset), the fast path the readers stand on.
* :mod:`~pusupu_bag.fast_mcap_writer`: the MCAP writer that leaves a finished file
  after every chunk (crash safety), byte for byte mcap's ``Writer``.
* :mod:`~pusupu_bag.definitions`: ``ros2msg`` definitions, type hashes, schema checks,
  CDR stamps.
* :mod:`~pusupu_bag.metadata`: ``metadata.yaml`` (written, read and checked) and QoS
  offers.
* :mod:`~pusupu_bag.reader`: decoded reading (``read_bag``) and arrays of decoded
  streams.
* :mod:`~pusupu_bag.columns`: a bag read once into numpy columns (``read_columns``).
* :mod:`~pusupu_bag.writer`: :class:`BagWriter`.
* :mod:`~pusupu_bag.repair`: ``pusupu bag repair``.
* :mod:`~pusupu_bag.recorder_params`: the recorder node's parameter schema (the node is
  :mod:`pusupu_bag_transport.recorder_node`; the schema is here, without ROS, so the
  analysis reads a run's ``params.yaml`` back). Not imported by the package.

The two fast modules are what remains hand-written on mcap's record classes; their
docstrings say why (measured in bench/bench_recorder.py and bench/bench_analyze.py)
and the tests check them against the mcap library's own reader and writer.
"""

from pusupu_bag.columns import CdrLayout, ColumnarBag, FieldColumn, TopicColumns, read_columns
from pusupu_bag.definitions import (cdr_stamp_ns, check_schema, definition_difference, definition_fields,
                                    message_class, message_definition, share_dirs, starts_with_header, type_hash)
from pusupu_bag.fast_mcap_reader import (MCAP_MAGIC, SUMMARY_ERRORS, BagDamagedError, MessageBatch, ScanReport,
                                         check_chunks, messages_held, scan_mcap)
from pusupu_bag.fast_mcap_writer import McapWriter
from pusupu_bag.metadata import (METADATA_VERSION, ROS_DISTRO, SERIALIZATION_FORMAT, TopicInfo, bag_metadata,
                                 check_message_counts, mcap_files, offered_qos, parse_qos_text, read_metadata,
                                 shown, write_metadata, yaml_dump)
from pusupu_bag.reader import (BagContents, has_summary, iter_bag, joint_states_to_arrays, read_bag,
                               read_bag_contents, stamp_ns, wrenches_to_arrays)
from pusupu_bag.repair import RepairResult, RepairWriteError, repair_bag
from pusupu_bag.writer import DEFAULT_CHUNK_SIZE_BYTES, DEFAULT_FLUSH_PERIOD_S, LIBRARY, BagSummary, BagWriter

__all__ = [
    "BagContents", "BagDamagedError", "BagSummary", "BagWriter", "CdrLayout", "ColumnarBag",
    "DEFAULT_CHUNK_SIZE_BYTES", "DEFAULT_FLUSH_PERIOD_S", "FieldColumn", "LIBRARY", "MCAP_MAGIC",
    "METADATA_VERSION", "McapWriter", "MessageBatch", "ROS_DISTRO", "RepairResult", "RepairWriteError",
    "SERIALIZATION_FORMAT", "SUMMARY_ERRORS", "ScanReport", "TopicColumns", "TopicInfo", "bag_metadata",
    "cdr_stamp_ns", "check_chunks", "check_message_counts", "check_schema", "definition_difference",
    "definition_fields", "has_summary", "iter_bag", "joint_states_to_arrays", "mcap_files", "message_class",
    "message_definition", "messages_held", "offered_qos", "parse_qos_text", "read_bag", "read_bag_contents",
    "read_columns", "read_metadata", "repair_bag", "scan_mcap", "share_dirs", "shown", "stamp_ns",
    "starts_with_header", "type_hash", "wrenches_to_arrays", "write_metadata", "yaml_dump",
]
