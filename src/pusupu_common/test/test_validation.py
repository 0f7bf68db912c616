import math

import numpy as np
import pytest

from pusupu_common.config import check_keys, read_yaml
from pusupu_common.validation import InputError, finite, finite_array, in_range, integer, positive


def test_message_names_quantity_value_and_allowed():
    with pytest.raises(InputError) as info:
        positive("link_length_m", -0.5)
    text = str(info.value)
    assert "link_length_m" in text and "-0.5" in text and "> 0" in text


@pytest.mark.parametrize("bad", [math.nan, math.inf, -math.inf, "abc", None, True, 10 ** 400, -(10 ** 400)],
                         ids=["nan", "inf", "-inf", "text", "None", "True", "int_1e400", "int_-1e400"])
def test_finite_rejects(bad):
    with pytest.raises(InputError):
        finite("x", bad)
    with pytest.raises(InputError):
        finite_array("x", [1.0, bad])


def test_finite_array_shape_and_nan():
    assert finite_array("q", np.zeros((4, 6)), (6,)).shape == (4, 6)
    with pytest.raises(InputError, match=r"shape \(\.\.\., 6\)"):
        finite_array("q", np.zeros(5), (6,))
    q = np.zeros(6)
    q[3] = np.nan
    with pytest.raises(InputError, match="index"):
        finite_array("q", q, (6,))


def test_range_and_integer():
    assert in_range("a", 0.5, 0, 1) == 0.5
    with pytest.raises(InputError, match=r"\(0, 1\]"):
        in_range("a", 0, 0, 1, low_open=True)
    assert integer("N", 4, low=1) == 4
    with pytest.raises(InputError):
        integer("N", 0, low=1)
    with pytest.raises(InputError):
        integer("N", 2.5)


def test_check_keys_unknown_and_missing(tmp_path):
    with pytest.raises(InputError, match="file.yaml: key 'bogus'"):
        check_keys({"a": 1, "bogus": 2}, {"a"}, where="file.yaml")
    with pytest.raises(InputError, match="'b'.*missing"):
        check_keys({"a": 1}, {"a", "b"})
    bad = tmp_path / "bad.yaml"
    bad.write_text("a: [1, 2\n")
    with pytest.raises(InputError, match="valid YAML"):
        read_yaml(bad)
    bad.write_text("- 1\n- 2\n")
    with pytest.raises(InputError, match="mapping"):
        read_yaml(bad)


def test_yaml_exponent_floats(tmp_path):
    f = tmp_path / "n.yaml"
    f.write_text("a: 2.0e7\nb: 1e-3\nc: 1.5e+2\nd: 12\ne: 'x1e3'\nf: 1e3x\n")
    data = read_yaml(f)
    assert data == {"a": 2.0e7, "b": 1e-3, "c": 150.0, "d": 12, "e": "x1e3", "f": "1e3x"}
    assert isinstance(data["a"], float) and isinstance(data["d"], int)
