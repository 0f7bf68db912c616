"""Parameter schemas (pusupu_common.params) and the configuration-directory override."""
import math

import pytest
import yaml

from pusupu_common import config
from pusupu_common.params import Param, Schema
from pusupu_common.validation import InputError

SCHEMA = Schema("n", [
    Param("rate_hz", "double", 100.0, "a rate", range=(10.0, 1000.0)),
    Param("count", "integer", 3, "a count", range=(1, 5), read_only=True),
    Param("flag", "bool", False, "a flag"),
    Param("mode", "string", "a", "a mode", choices=("a", "b")),
    Param("names", "string_array", [], "names"),
])


def test_values_are_typed_as_declared():
    assert SCHEMA.check("rate_hz", 20) == 20.0 and isinstance(SCHEMA.check("rate_hz", 20), float)
    assert SCHEMA.check("rate_hz", "1e2") == 100.0          # PyYAML reads 1e2 as a string
    assert SCHEMA.check("count", 4.0) == 4 and isinstance(SCHEMA.check("count", 4.0), int)
    assert SCHEMA.check("names", ("x",)) == ["x"]


@pytest.mark.parametrize("name, value, allowed", [
    ("rate_hz", math.inf, "[10.0, 1000.0]"), ("rate_hz", 1e30, "[10.0, 1000.0]"), ("rate_hz", math.nan, "finite"),
    ("rate_hz", True, "number"), ("rate_hz", "fast", "number"), ("count", 0, "1 .. 5"), ("count", 2.5, "whole"),
    ("count", True, "whole"), ("flag", 1, "true or false"), ("mode", "c", "'a', 'b'"), ("mode", 1, "'a'"),
    ("names", "x", "list of strings"), ("names", [1], "list of strings"),
])
def test_refusal_names_node_parameter_value_and_allowed(name, value, allowed):
    with pytest.raises(InputError) as info:
        SCHEMA.check(name, value, "--set n.x")
    text = str(info.value)
    assert f"'{name}'" in text and "node n" in text and allowed in text and "--set n.x" in text
    assert repr(value) in text or str(value) in text


def test_unknown_parameter_lists_the_declared_ones():
    with pytest.raises(InputError, match="rate_hz, count, flag, mode, names"):
        SCHEMA.check("nonexistent", 1)


def test_spec_is_what_node_base_declares():
    spec = SCHEMA.spec()
    assert list(spec) == SCHEMA.names()
    assert spec["rate_hz"] == {"default": 100.0, "description": "a rate", "read_only": False,
                               "range": (10.0, 1000.0)}
    assert spec["count"]["read_only"] and spec["mode"]["choices"] == ["a", "b"]
    assert spec["names"]["type"] == "string_array"


def test_bad_declarations_are_refused():
    with pytest.raises(InputError, match="default"):
        Param("x", "double", 5000.0, "out of its own range", range=(0.0, 1.0))
    with pytest.raises(InputError, match="range"):
        Param("x", "string", "", "a range on a string", range=(0, 1))
    with pytest.raises(InputError, match="type"):
        Param("x", "float", 1.0, "unknown type")
    with pytest.raises(InputError, match="once"):
        Schema("n", [Param("x", "bool", True, ""), Param("x", "bool", True, "")])


def test_resolved_fills_defaults():
    assert SCHEMA.resolved({"count": 2}) == {"rate_hz": 100.0, "count": 2, "flag": False, "mode": "a", "names": []}


def test_config_dir_replaces_the_installed_files(tmp_path):
    installed = config.shipped_yaml("pusupu_force_ctrl", "link.yaml")
    copy = dict(installed, delay_s=0.002)
    (tmp_path / "pusupu_force_ctrl").mkdir()
    (tmp_path / "pusupu_force_ctrl" / "link.yaml").write_text(yaml.safe_dump(copy))
    try:
        config.set_config_dir(tmp_path)
        assert config.shipped_yaml("pusupu_force_ctrl", "link.yaml") == copy
        assert config.shipped_path("pusupu_force_ctrl", "link.yaml") == tmp_path / "pusupu_force_ctrl" / "link.yaml"
        with pytest.raises(InputError, match="force_controllers.yaml"):      # no copy: refused, not the installed one
            config.shipped_yaml("pusupu_force_ctrl", "force_controllers.yaml")
    finally:
        config.set_config_dir(None)
    assert config.shipped_yaml("pusupu_force_ctrl", "link.yaml") == installed


def test_double_array_parameter_checks_length_and_range():
    from pusupu_common.params import Param
    p = Param("band_rad_s", "double_array", [0.01, 100], "a band", range=(1e-9, 1e6), length=2)
    assert p.default == [0.01, 100.0] and all(isinstance(x, float) for x in p.default)
    assert p.spec()["type"] == "double_array" and "range" not in p.spec()      # ROS ranges are for scalars
    assert p.check([1, 2.5]) == [1.0, 2.5]
    for bad in ([1.0], [1.0, 2.0, 3.0], [0.0, 1.0], [1.0, float("nan")], "1, 2", [True, 1.0]):
        with pytest.raises(InputError, match="a list of 2 finite numbers"):
            p.check(bad)


def test_an_int_beyond_a_float_is_refused_not_an_overflow_error():
    arrays = Schema("n", [Param("band", "double_array", [1.0, 2.0], "a band", length=2)])
    for schema, name, value in ((SCHEMA, "rate_hz", 10 ** 400), (arrays, "band", [1, 10 ** 400])):
        with pytest.raises(InputError, match=f"'{name}' of node n"):
            schema.check(name, value)


# --------------------------------------------------------------------------- schema files

from pathlib import Path  # noqa: E402

from pusupu_common import param_schema as ps  # noqa: E402

NODE_FILE = """\
node: n
description: a test node
reasons:
  built: the filter is built at configuration
parameters:
  control_rate_hz: shared
  tau_s:
    type: double
    default: 0.5
    unit: s
    description: a time constant [s]
    range: [0.0, 1.0]
    read_only: built
  gain:
    type: double
    default: 2.0
    unit: "-"
    description: a gain
    range: [0.0, 10.0]
  mode:
    type: string
    default: a
    description: a mode
    choices: [a, b]
    read_only: true
"""


def node_file(tmp_path, text=NODE_FILE, name="n.yaml") -> Path:
    path = tmp_path / name
    path.write_text(text)
    return path


def test_a_node_file_reads_into_a_schema(tmp_path):
    s = ps.schema_from_file(node_file(tmp_path))
    assert s.node == "n" and s.description == "a test node" and s.names() == ["control_rate_hz", "tau_s", "gain", "mode"]
    assert s["control_rate_hz"] == ps.load_shared(ps.schema_path("pusupu_common", "shared"))[0]["control_rate_hz"]
    tau = s["tau_s"]
    assert tau.read_only and not tau.run_time and tau.unit == "s"
    assert tau.description == "a time constant [s] (fixed for a run: the filter is built at configuration)"
    assert s["gain"].run_time and not s["gain"].read_only        # not read-only: changes while running
    assert s.spec()["tau_s"] == {"default": 0.5, "description": tau.description, "read_only": True,
                                 "range": (0.0, 1.0), "unit": "s"}


@pytest.mark.parametrize("change, words", [
    (("    unit: s\n", "    unit: s\n    minimum: 0\n"), ["'minimum'", "parameters.tau_s", "range"]),   # unknown key
    (("type: double\n    default: 0.5", "type: float\n    default: 0.5"), ["type of parameter tau_s", "'float'",
                                                                           "double, integer"]),
    (("default: 0.5", "default: 5.0"), ["'tau_s'", "5.0", "[0.0, 1.0]"]),                       # outside its range
    (("default: a\n", "default: c\n"), ["'mode'", "'c'", "'a', 'b'"]),                           # not a choice
    (("read_only: built", "read_only: baked"), ["read_only of parameter tau_s", "'baked'", "built"]),
    (("    unit: s\n", ""), ["unit of parameter tau_s", "missing", "SI unit"]),
    (("control_rate_hz: shared", "control_hz: shared"), ["parameter control_hz", "control_rate_hz",
                                                         "controller_role"]),
    (("range: [0.0, 1.0]", "range: [1.0, 0.0]"), ["range of parameter tau_s", "lo <= hi"]),
    (("range: [0.0, 1.0]", "range: [0.0]"), ["range of parameter tau_s", "[lo, hi]"]),
    (("node: n\n", "node: n\ncolour: red\n"), ["'colour'", "parameters"]),
    (("    read_only: true\n", "    read_only: true\n    run_time: true\n"), ["run_time of parameter mode",
                                                                             "read-only"]),
])
def test_a_bad_schema_file_is_refused_naming_file_parameter_and_allowed(tmp_path, change, words):
    old, new = change
    assert old in NODE_FILE
    path = node_file(tmp_path, NODE_FILE.replace(old, new, 1))
    with pytest.raises(InputError) as info:
        ps.schema_from_file(path)
    text = str(info.value)
    assert str(path) in text, text
    for w in words:
        assert w in text, (w, text)


def test_editing_a_range_changes_validation_and_reference(tmp_path):
    """Validation and the reference tables are generated from the file: a range edited
    in a copy of a shipped schema is what both then say."""
    shipped = ps.schema_path("pusupu_dynamics", "planner").read_text()
    assert "range: [1, 4990]" in shipped
    before = ps.schema_from_file(node_file(tmp_path, shipped, "planner.yaml"))
    after = ps.schema_from_file(node_file(tmp_path, shipped.replace("range: [1, 4990]", "range: [1, 400]"),
                                          "planner2.yaml"))
    assert before.check("lookahead_steps", 499) == 499
    with pytest.raises(InputError, match="1 .. 400"):
        after.check("lookahead_steps", 499)
    row = next(line for line in ps.markdown_reference(after).splitlines() if line.startswith("| `lookahead_steps`"))
    assert "[1, 400]" in row and "[1, 4990]" not in row
    assert "[1, 4990]" in ps.markdown_reference(before)


def test_markdown_reference_has_a_row_per_parameter_with_every_column(tmp_path):
    s = ps.schema_from_file(node_file(tmp_path))
    text = ps.markdown_reference(s, {"gain": "--gain"})
    lines = text.splitlines()
    assert lines[0] == "### n" and "a test node" in text
    header = next(line for line in lines if line.startswith("| parameter"))
    assert header == "| parameter | type | default | unit | allowed | read-only | run time | set by | description |"
    rows = [line for line in lines if line.startswith("| `")]
    assert [r.split("|")[1].strip() for r in rows] == [f"`{n}`" for n in s.names()]
    gain = next(r for r in rows if r.startswith("| `gain`")).split(" | ")
    assert gain[1:8] == ["double", "`2.0`", "-", "[0.0, 10.0]", "no", "yes", "--gain"]
    mode = next(r for r in rows if r.startswith("| `mode`")).split(" | ")
    assert mode[4] == "`a`, `b`" and mode[5] == "yes"


def test_shared_groups_expand_in_place(tmp_path):
    text = "node: c\nparameters:\n  controller_role: shared\n"
    s = ps.schema_from_file(node_file(tmp_path, text))
    assert s.names() == list(ps.load_shared(ps.schema_path("pusupu_common", "shared"))[1]["controller_role"])


def test_a_shared_file_must_agree_with_the_code(tmp_path):
    shared = tmp_path / "shared.yaml"
    shared.write_text(ps.schema_path("pusupu_common", "shared").read_text())
    params, groups = ps.load_shared(shared)
    s = Schema("shared", params.values())
    ps.require(s, "control_rate_hz", range=(10.0, 20000.0))
    with pytest.raises(InputError, match=r"range of parameter control_rate_hz.*\[10.0, 100.0\] \(the code's\)"):
        ps.require(s, "control_rate_hz", range=(10.0, 100.0))
