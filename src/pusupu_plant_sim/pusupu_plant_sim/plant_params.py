"""The ``plant`` node's parameters (no ROS): the schema ``schema/plant.yaml``, declared
by the node, checked by ``pusupu run``."""

from pusupu_common.param_schema import load_schema

SCHEMA = load_schema("pusupu_plant_sim", "plant")
