"""The ``recorder`` node's parameters (no ROS): the schema ``schema/recorder.yaml``
(defaults included), declared by the node (:mod:`pusupu_bag_transport.recorder_node`),
checked by ``pusupu run`` and read back with a run's parameters by ``pusupu analyze``
(:mod:`pusupu_analysis.run_params`), which is why it lives here, below both."""

from pusupu_common.param_schema import load_schema

SCHEMA = load_schema("pusupu_bag", "recorder")
