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
    installed = config.shipped_yaml("pusupu_plant_sim", "plant.yaml")
    copy = dict(installed, branch_force_limit_N=123.0)
    (tmp_path / "pusupu_plant_sim").mkdir()
    (tmp_path / "pusupu_plant_sim" / "plant.yaml").write_text(yaml.safe_dump(copy))
    try:
        config.set_config_dir(tmp_path)
        assert config.shipped_yaml("pusupu_plant_sim", "plant.yaml") == copy
        assert config.shipped_path("pusupu_plant_sim", "plant.yaml") == tmp_path / "pusupu_plant_sim" / "plant.yaml"
        with pytest.raises(InputError, match="drives.yaml"):      # no copy: refused, not the installed one
            config.shipped_yaml("pusupu_plant_sim", "drives.yaml")
    finally:
        config.set_config_dir(None)
    assert config.shipped_yaml("pusupu_plant_sim", "plant.yaml") == installed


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
