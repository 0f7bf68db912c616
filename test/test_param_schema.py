"""Meta-test: every ROS parameter each node declares comes from its schema (type,
default, description, range, choices, read-only), the node modules hold no parameter
table of their own, and ``pusupu run`` accepts exactly the declared parameters (through
``--set``, or sets them itself).

The controllers' gains: every entry of the controller YAMLs is a declared parameter of
pmac/dsp with the YAML's value as its default (the YAML is the one source), the
controllers' constructors have no default values (nothing to drift from the YAML), and
the numbers several modules need (screw lead, speed limit, branch numbering, the papers')
are defined once."""
from __future__ import annotations

import importlib
import inspect
import re

import pytest
from rcl_interfaces.msg import ParameterType
from rcl_interfaces.srv import ListParameters
from rclpy.parameter import Parameter

from pusupu_bringup import graph_params as gp

from pusupu_analysis import run_params
from pusupu_bringup.graph_startup import MODULES

CLASSES = {"recorder": "RecorderNode", "planner": "PlannerNode", "pmac": "PmacNode", "dsp": "DspNode",
           "plant": "PlantNode"}
STANDARD = {"use_sim_time", "start_type_description_service"}
TYPES = {"double": ParameterType.PARAMETER_DOUBLE, "integer": ParameterType.PARAMETER_INTEGER,
         "bool": ParameterType.PARAMETER_BOOL, "string": ParameterType.PARAMETER_STRING,
         "string_array": ParameterType.PARAMETER_STRING_ARRAY,
         "double_array": ParameterType.PARAMETER_DOUBLE_ARRAY}


@pytest.mark.parametrize("node", list(CLASSES))
def test_declared_parameters_are_the_schema(rclpy_context, node):
    cls = getattr(importlib.import_module(MODULES[node]), CLASSES[node])
    # rclpy types an empty list as a byte array: the recorder's topics (a read-only string
    # array, [] by default) are always given, as pusupu run does
    overrides = [Parameter("topics", Parameter.Type.STRING_ARRAY, ["/clock:rosgraph_msgs/msg/Clock"])] \
        if node == "recorder" else []
    n = cls(context=rclpy_context, parameter_overrides=overrides)
    try:
        schema = run_params.SCHEMAS[node]
        declared = set(n.list_parameters([], ListParameters.Request.DEPTH_RECURSIVE).names) - STANDARD
        assert declared == set(schema.names())
        for name in schema.names():
            p, d = schema[name], n.describe_parameter(name)
            assert d.type == TYPES[p.type], name
            assert d.description.startswith(p.description), name
            assert d.read_only == p.read_only, name
            if not any(o.name == name for o in overrides):
                assert n.get_parameter(name).value == p.default, name
            if p.range is None or p.type == "double_array":    # ROS ranges are for scalars
                assert not d.floating_point_range and not d.integer_range, name
            else:
                (r,) = d.floating_point_range if p.type == "double" else d.integer_range
                assert (r.from_value, r.to_value) == p.range, name
            if p.choices is not None:
                assert d.additional_constraints == "one of: " + ", ".join(p.choices), name
            elif p.unit is not None:
                assert d.additional_constraints == f"unit: {p.unit}", name
    finally:
        n.destroy_node()


def test_declarations_follow_an_edited_schema(rclpy_context, tmp_path):
    """The ROS declarations are generated from the file: a range and a unit edited in a
    copy of a shipped schema are what the node declares."""
    from pusupu_common import param_schema as ps
    from pusupu_ros.node_base import ManagedNode
    text = ps.schema_path("pusupu_plant_sim", "plant").read_text()
    old = "    unit: s\n    description: wall-clock wait for a command before a fault [s]\n    range: [0.001, 600.0]"
    assert old in text
    path = tmp_path / "plant.yaml"
    path.write_text(text.replace(old, old.replace("600.0", "60.0").replace("unit: s", "unit: ms")))
    schema = ps.schema_from_file(path)
    n = ManagedNode("plant_copy", schema.spec(), context=rclpy_context)
    try:
        d = n.describe_parameter("command_timeout_s")
        (r,) = d.floating_point_range
        assert (r.from_value, r.to_value) == (0.001, 60.0) and d.additional_constraints == "unit: ms"
        assert not n.set_parameters([Parameter("command_timeout_s", Parameter.Type.DOUBLE, 100.0)])[0].successful
        assert not d.read_only and not schema["command_timeout_s"].read_only
    finally:
        n.destroy_node()


def test_default_from_reads_the_packages_configuration(tmp_path):
    from pusupu_common import param_schema as ps
    from pusupu_common.validation import InputError
    from pusupu_force_ctrl.factory import load_config
    entry = "  fofpid.k_i:\n    type: double\n    default_from: force_controllers.yaml\n    unit: 1/s\n" \
            "    description: a gain\n    range: [0.0, 1.0e+6]\n"
    path = tmp_path / "dsp.yaml"
    path.write_text("node: dsp\nparameters:\n" + entry)
    assert ps.schema_from_file(path, "pusupu_force_ctrl").default("fofpid.k_i") == load_config()["fofpid"]["k_i"]
    path.write_text("node: dsp\nparameters:\n" + entry.replace("fofpid.k_i", "fofpid.k_z"))
    with pytest.raises(InputError, match="section.key of an entry of pusupu_force_ctrl/config/force_controllers"):
        ps.schema_from_file(path, "pusupu_force_ctrl")
    path.write_text("node: dsp\nparameters:\n" + entry.replace("range: [0.0, 1.0e+6]", "range: [0.0, 1.0]"))
    with pytest.raises(InputError, match=r"'fofpid.k_i'.*\[0.0, 1.0\]"):       # the file's value outside the range
        ps.schema_from_file(path, "pusupu_force_ctrl")


@pytest.mark.parametrize("node", list(CLASSES))
def test_every_quantity_has_its_unit_and_the_shared_ones_are_one_definition(node):
    from pusupu_common import param_schema as ps
    shared, _ = ps.load_shared(ps.schema_path("pusupu_common", "shared"))
    schema = run_params.SCHEMAS[node]
    for p in schema.params.values():
        if p.type in ("double", "double_array"):
            assert p.unit, (node, p.name)
        if p.name in shared:
            assert p == shared[p.name], (node, p.name)


@pytest.mark.parametrize("node", list(CLASSES))
def test_orchestrator_accepts_exactly_the_declared_parameters(node):
    schema = run_params.SCHEMAS[node]
    run_set = {p for n, p in gp.RUN_SET if n == node}
    assert set(gp.settable()[node]) | run_set == set(schema.names())
    assert not set(gp.settable()[node]) & run_set
    for name in gp.settable()[node]:
        value = schema.default(name)
        text = "[" + ", ".join(map(str, value)) + "]" if isinstance(value, list) else str(value).lower() \
            if isinstance(value, bool) else repr(value) if isinstance(value, str) else str(value)
        assert gp.parse_sets([f"{node}.{name}={text}"]) == {node: {name: value}}


@pytest.mark.parametrize("node", list(CLASSES))
def test_node_modules_hold_no_parameter_table(node):
    mods = [importlib.import_module(MODULES[node])]
    if node in ("pmac", "dsp"):
        mods.append(importlib.import_module("pusupu_ros.controller_node"))
    for m in mods:
        src = inspect.getsource(m)
        assert '"default":' not in src and "PARAMETERS = {" not in src, m.__name__


# --------------------------------------------------------------------------- controller gains

def _yaml_entries():
    """(node, section, key, value) of every controller-YAML entry a node's controllers take."""
    from pusupu_force_ctrl.factory import load_config
    from pusupu_position_ctrl import pmac_params
    from pusupu_position_ctrl.base import shipped_config
    out = []
    pos = shipped_config()
    for c in pmac_params.NODE_CONTROLLERS:
        out += [("pmac", c, k, v) for k, v in pos[c].items()]
    force = load_config()
    out += [("dsp", c, k, v) for c, sec in force.items() for k, v in sec.items()]
    return out


def test_every_yaml_gain_is_a_declared_parameter_with_the_yaml_default():
    entries = _yaml_entries()
    assert len(entries) > 25
    for node, section, key, value in entries:
        name = f"{section}.{key}"
        assert name in run_params.SCHEMAS[node], (node, name)
        expected = 0.0 if value is None else value           # prewarp: 0 = none
        assert run_params.SCHEMAS[node].default(name) == (list(expected) if isinstance(expected, list) else expected), name
    declared = {(n, p) for n, m in run_params.GAIN_MODULES.items() for p in m.GAIN_NAMES}
    assert declared == {(node, f"{s}.{k}") for node, s, k, _ in entries}     # and nothing else


def test_gains_reach_the_controllers_and_every_one_is_recorded():
    from pusupu_force_ctrl import make_force_controller
    from pusupu_force_ctrl.dsp_params import controller_overrides as dsp_over
    from pusupu_position_ctrl import make_position_controller
    from pusupu_position_ctrl.pmac_params import controller_overrides as pmac_over
    c = make_force_controller("fofpid", 1e-3, overrides=dsp_over("fofpid", {"fofpid.k_p": 0.25,
                                                                            "fofpid.band_rad_s": [0.1, 50.0]}))
    assert c.k_p == 0.25 and c.band_rad_s == (0.1, 50.0) and c.k_i == run_params.SCHEMAS["dsp"].default("fofpid.k_i")
    p = make_position_controller("imc", 1e-3, overrides=pmac_over("imc", {"imc.lambda1_s": 0.02}))
    assert p.lambda1_s == 0.02
    g = run_params.gains_summary("imc", "pi", run_params.controller_params({"dsp": {"pi.kp_Nm_per_N": 0.5}}))
    assert g["force"]["values"]["pi.kp_Nm_per_N"] == 0.5
    assert set(g["force"]["values"]) == {n for n in run_params.GAIN_MODULES["dsp"].GAIN_NAMES
                                         if n.startswith(("pi.", "common.")) and n != "common.fuzzy_grid_points"}
    assert set(g["position"]["values"]) == {"imc.lambda1_s", "imc.lambda2_s", "imc.model_K_m_per_rad",
                                            "imc.model_T_s"}


def test_gain_combination_a_core_refuses_is_refused_before_a_run():
    from pusupu_common.validation import InputError
    with pytest.raises(InputError, match="band") as info:
        run_params.parse_gain_sets(["dsp.fofpid.band_rad_s=[100.0, 1.0]"])
    assert "--set dsp.fofpid.band_rad_s" in str(info.value)
    with pytest.raises(InputError, match="pusupu simulate runs no nodes"):
        run_params.parse_gain_sets(["plant.realtime=true"])
    assert run_params.parse_gain_sets(["dsp.fofpid.k_p=0.002"]) == {"dsp": {"fofpid.k_p": 0.002}}
    # a gain of a controller that does not run would be a run folder that misleads
    with pytest.raises(InputError, match="a gain of the controller that runs \\(pi\\)"):
        gp.check_node_params({"dsp": {"controller": "pi", "fofpid.k_p": 0.002}},
                             {("dsp", "fofpid.k_p"): "--set dsp.fofpid.k_p=0.002"})


def _constructors():
    from pusupu_force_ctrl.base import ForceController
    from pusupu_force_ctrl.factory import CONTROLLERS as FORCE
    from pusupu_position_ctrl import CONTROLLERS as POSITION
    from pusupu_position_ctrl.base import PositionController
    return [ForceController, PositionController, *FORCE.values(), *POSITION.values()]


@pytest.mark.parametrize("cls", _constructors(), ids=lambda c: c.__name__)
def test_controller_constructors_have_no_default_values(cls):
    """A default on a gain argument would be a second copy of the YAML's value."""
    for name, par in inspect.signature(cls.__init__).parameters.items():
        assert par.default is inspect.Parameter.empty, f"{cls.__name__}({name}={par.default!r})"
    for fn in [getattr(cls, "from_config", None)]:
        if fn is not None:
            assert all(p.default is inspect.Parameter.empty for p in inspect.signature(fn).parameters.values())


def test_screw_lead_and_speed_limit_are_the_drives():
    from pusupu_force_ctrl import make_force_controller
    from pusupu_force_ctrl.factory import load_config
    from pusupu_position_ctrl import make_position_controller
    from pusupu_position_ctrl.base import shipped_config
    from pusupu_plant_sim.plant_params import drive_config
    drive = drive_config()["drive"]
    assert make_force_controller("pi", 1e-3).lead_m == drive["screw_lead_m"]
    for c in ("three_loop", "imc", "imc_pid"):
        assert make_position_controller(c, 1e-3).speed_limit_rad_s == drive["speed_limit_rad_s"]
    # and no copy of them in the controllers' files
    text = str(load_config()) + str(shipped_config())
    assert "lead" not in text and "speed_limit" not in text


SOURCES_OF_PAPER_NUMBERS = ["pusupu_sim.simulate", "pusupu_sim.dou_example", "pusupu_bringup.orchestrator",
                            "pusupu_experiments.compare"]


@pytest.mark.parametrize("module", SOURCES_OF_PAPER_NUMBERS)
def test_papers_numbers_only_in_papers(module):
    from pusupu_dynamics import papers
    numbers = {v for d in (papers.DOU_PEAK_BRANCH_FORCE_N["numerical"], papers.DOU_PEAK_BRANCH_FORCE_N["measured"])
               for v in d.values()}
    numbers |= {v for t in (papers.WEN_TABLE_III, papers.WEN_TABLE_IV) for v in t["E_new_N"]}
    numbers = {x for x in numbers if x >= 100 or x != int(x)}      # distinctive ones (not 23)
    src = inspect.getsource(importlib.import_module(module))
    for x in numbers:
        for text in {f"{x:g}", f"{x}"}:
            assert not re.search(rf"(?<![\w.]){re.escape(text)}(?![\w.])", src), (module, text)


@pytest.mark.parametrize("module", ["pusupu_sim.engine", "pusupu_position_ctrl.pmac_node"])
def test_branch_numbering_from_one_place(module):
    from pusupu_dynamics.checks import REDUNDANT_BRANCH
    m = importlib.import_module(module)
    assert getattr(m, "POSITION_AXES", getattr(m, "N_AXES", None)) == REDUNDANT_BRANCH
    assert not re.search(r"^(POSITION_AXES|N_AXES)\s*=\s*\d", inspect.getsource(m), re.M), module
