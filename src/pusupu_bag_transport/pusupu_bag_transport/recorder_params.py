"""The ``recorder`` node's parameters (no ROS): the schema ``schema/recorder.yaml``
(defaults included), declared by the node, checked by ``pusupu run``."""

from pusupu_common.param_schema import load_schema

SCHEMA = load_schema("pusupu_bag_transport", "recorder")
