"""Meta-test: every ROS parameter each node declares comes from its schema (type,
default, description, range, choices, read-only), the node modules hold no parameter
table of their own, and ``pusupu run`` accepts exactly the declared parameters (through
``--set``, or sets them itself)."""
from __future__ import annotations

import importlib
import inspect

import pytest
import rclpy
from rcl_interfaces.msg import ParameterType
from rclpy.parameter import Parameter

from pusupu_bringup import graph_params as gp
from pusupu_bringup.orchestrator import MODULES

CLASSES = {"recorder": "RecorderNode", "planner": "PlannerNode", "pmac": "PmacNode", "dsp": "DspNode",
           "plant": "PlantNode"}
STANDARD = {"use_sim_time", "start_type_description_service"}
TYPES = {"double": ParameterType.PARAMETER_DOUBLE, "integer": ParameterType.PARAMETER_INTEGER,
         "bool": ParameterType.PARAMETER_BOOL, "string": ParameterType.PARAMETER_STRING,
         "string_array": ParameterType.PARAMETER_STRING_ARRAY}


@pytest.fixture
def context(ros_env):
    ctx = rclpy.Context()
    rclpy.init(args=[], context=ctx)
    yield ctx
    rclpy.shutdown(context=ctx)


@pytest.mark.parametrize("node", list(CLASSES))
def test_declared_parameters_are_the_schema(context, node):
    cls = getattr(importlib.import_module(MODULES[node]), CLASSES[node])
    # rclpy types an empty list as a byte array: the recorder's topics (a read-only string
    # array, [] by default) are always given, as pusupu run does
    overrides = [Parameter("topics", Parameter.Type.STRING_ARRAY, ["/clock:rosgraph_msgs/msg/Clock"])] \
        if node == "recorder" else []
    n = cls(context=context, parameter_overrides=overrides)
    try:
        schema = gp.SCHEMAS[node]
        declared = set(n._parameters) - STANDARD
        assert declared == set(schema.names())
        for name in schema.names():
            p, d = schema[name], n.describe_parameter(name)
            assert d.type == TYPES[p.type], name
            assert d.description.startswith(p.description), name
            assert d.read_only == p.read_only, name
            if not any(o.name == name for o in overrides):
                assert n.get_parameter(name).value == p.default, name
            if p.range is None:
                assert not d.floating_point_range and not d.integer_range, name
            else:
                (r,) = d.floating_point_range if p.type == "double" else d.integer_range
                assert (r.from_value, r.to_value) == p.range, name
            if p.choices is not None:
                assert d.additional_constraints == "one of: " + ", ".join(p.choices), name
    finally:
        n.destroy_node()


@pytest.mark.parametrize("node", list(CLASSES))
def test_orchestrator_accepts_exactly_the_declared_parameters(node):
    schema = gp.SCHEMAS[node]
    run_set = {p for n, p in gp.RUN_SET if n == node}
    assert set(gp.settable()[node]) | run_set == set(schema.names())
    assert not set(gp.settable()[node]) & run_set
    for name in gp.settable()[node]:
        value = schema.default(name)
        text = "[" + ", ".join(value) + "]" if isinstance(value, list) else str(value).lower() \
            if isinstance(value, bool) else repr(value) if isinstance(value, str) else str(value)
        assert gp.parse_sets([f"{node}.{name}={text}"]) == {node: {name: value}}


@pytest.mark.parametrize("node", list(CLASSES))
def test_node_modules_hold_no_parameter_table(node):
    mods = [importlib.import_module(MODULES[node])]
    if node in ("pmac", "dsp"):
        mods.append(importlib.import_module("pusupu_common.controller_node"))
    for m in mods:
        src = inspect.getsource(m)
        assert '"default":' not in src and "PARAMETERS = {" not in src, m.__name__
