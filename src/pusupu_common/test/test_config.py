"""Strict YAML: what is not a YAML text file of sane shape is an InputError naming the file."""

from importlib import resources
from pathlib import Path

import numpy as np
import pytest

from pusupu_common.config import MAX_ALIAS_NODES, MAX_DEPTH, MAX_FILE_BYTES, parse_yaml, read_yaml
from pusupu_common.timebase import MAX_RUN_DURATION_S, MAX_RUN_STEPS, check_run_length
from pusupu_common.validation import InputError, finite_array


def write(tmp_path, content, name="f.yaml"):
    path = tmp_path / name
    (path.write_bytes if isinstance(content, bytes) else path.write_text)(content)
    return path


@pytest.mark.parametrize("text, line", [
    ("a: 1\nb: 2\na: 3\n", "lines 1 and 3"),
    ("top:\n  x: 1\n  x: 1\n", "lines 2 and 3"),
    ("a: {k: 1, k: 2}\n", "lines 1 and 1"),
    ("list:\n  - {p: 1, q: 2, p: 3}\n", "lines 2 and 2"),
])
def test_duplicate_keys_are_refused(tmp_path, text, line):
    path = write(tmp_path, text)
    with pytest.raises(InputError, match="given twice") as info:
        read_yaml(path)
    assert str(path) in str(info.value) and line in str(info.value)


def test_merge_keys_may_still_override(tmp_path):
    assert read_yaml(write(tmp_path, "a: &x {b: 1}\nc:\n  <<: *x\n  b: 2\n")) == {"a": {"b": 1}, "c": {"b": 2}}


def test_deep_nesting_is_refused_not_a_recursion_error(tmp_path):
    for text in ("[" * 20000 + "]" * 20000, "a:\n" + "".join(" " * i + "- \n" for i in range(1, 2000))):
        with pytest.raises(InputError, match="nesting depth"):
            read_yaml(write(tmp_path, text))
    ok = "[" * (MAX_DEPTH - 1) + "1" + "]" * (MAX_DEPTH - 1)
    assert read_yaml(write(tmp_path, f"a: {ok}\n"))["a"] is not None


def laughs(levels: int = 9, width: int = 9) -> str:
    """"Billion laughs": each anchor a list of ``width`` aliases of the one before
    (9 levels of 9: 4e8 values in a few hundred bytes)."""
    lines = ["l0: &l0 [" + ", ".join(["lol"] * width) + "]"]
    lines += [f"l{i}: &l{i} [" + ", ".join([f"*l{i - 1}"] * width) + "]" for i in range(1, levels)]
    return "\n".join(lines) + "\n"


@pytest.mark.parametrize("fast", [False, True])
def test_alias_expansion_is_bounded(tmp_path, fast):
    text = laughs()
    assert len(text) < 700
    with pytest.raises(InputError, match="anchors and aliases") as info:
        parse_yaml(text, "bomb.yaml", fast=fast)
    assert "bomb.yaml" in str(info.value) and str(MAX_ALIAS_NODES) in str(info.value)
    path = write(tmp_path, text)
    with pytest.raises(InputError, match="anchors and aliases") as info:
        read_yaml(path)
    assert str(path) in str(info.value)
    assert parse_yaml(laughs(3, 9) + "x: [*l2, *l2]\n", "ok.yaml", fast=fast)["x"][1][8] == [["lol"] * 9] * 9

    def aliases_of_100_nodes(n):    # a: a list of 99 scalars (100 nodes); each *a copies them
        return "a: &a [" + ", ".join(["1"] * 99) + "]\nb: [" + ", ".join(["*a"] * n) + "]\n"
    at_bound = MAX_ALIAS_NODES // 100
    assert len(parse_yaml(aliases_of_100_nodes(at_bound), "ok.yaml", fast=fast)["b"]) == at_bound
    with pytest.raises(InputError, match=f"{(at_bound + 1) * 100} nodes added"):
        parse_yaml(aliases_of_100_nodes(at_bound + 1), "over.yaml", fast=fast)


@pytest.mark.parametrize("fast", [False, True])
@pytest.mark.parametrize("text, what", [
    ("a: &a [1, *a]\n", "recursive alias"),
    ("a: &a {k: *a}\n", "recursive alias"),
    # each anchor nests the one before 5 levels down: 8 anchors, 40 levels expanded
    ("".join(f"a{i}: &a{i} " + "[" * 5 + (f"*a{i - 1}" if i else "1") + "]" * 5 + "\n" for i in range(8)),
     "nesting depth"),
])
def test_recursive_and_deepening_aliases_are_refused(text, what, fast):
    with pytest.raises(InputError, match=what) as info:
        parse_yaml(text, "f.yaml", fast=fast)
    assert "f.yaml" in str(info.value)


@pytest.mark.parametrize("fast", [False, True])
def test_parse_yaml_has_the_rules_of_read_yaml(fast):
    assert parse_yaml("a: 2.0e7\nb: [1e-3, x]\n", "t", fast=fast) == {"a": 2.0e7, "b": [1e-3, "x"]}
    assert parse_yaml("7", "t", fast=fast) == 7 and parse_yaml("", "t", fast=fast) is None
    for bad, match in (("a: 1\na: 2\n", "given twice"), ("a: [1", "valid YAML"),
                       ("[" * 40 + "]" * 40, "nesting depth")):
        with pytest.raises(InputError, match=match) as info:
            parse_yaml(bad, "--set x", fast=fast)
        assert "--set x" in str(info.value)


@pytest.mark.parametrize("content", [b"\x89PNG\r\n\x1a\n\xff\xfe", b"a: 1\n\x00\x01"])
def test_binary_files_are_refused(tmp_path, content):
    path = write(tmp_path, content)
    with pytest.raises(InputError, match="binary") as info:
        read_yaml(path)
    assert str(path) in str(info.value)


def test_oversized_file_is_refused(tmp_path):
    path = write(tmp_path, "a: [" + "0, " * (MAX_FILE_BYTES // 3) + "0]\n")
    with pytest.raises(InputError, match="file size"):
        read_yaml(path)


def test_every_shipped_yaml_reads_strictly():
    """No shipped config, schema or scenario file gives a key twice (every package's
    config/ and schema/)."""
    files = []
    for pkg in ("pusupu_common", "pusupu_bringup", "pusupu_scenarios", "pusupu_bag", "pusupu_dynamics",
                "pusupu_plant_sim", "pusupu_position_ctrl", "pusupu_force_ctrl"):
        for d in ("config", "schema"):
            files += sorted(Path(str(resources.files(pkg) / d)).rglob("*.yaml"))
    assert len(files) >= 19
    for f in files:
        assert isinstance(read_yaml(f), dict), f


@pytest.mark.parametrize("value", [[0, True], [[0.0, 1.0], [False, 2.0]], np.array([True, False]), True])
def test_booleans_are_not_numbers(value):
    with pytest.raises(InputError, match="true/false"):
        finite_array("times_s", value)
    assert finite_array("times_s", [0, 1]).tolist() == [0.0, 1.0]


def test_run_length_bounds():
    assert check_run_length(MAX_RUN_DURATION_S, 1000.0) == MAX_RUN_DURATION_S
    with pytest.raises(InputError, match="600"):
        check_run_length(MAX_RUN_DURATION_S * 1.01, 1000.0)
    with pytest.raises(InputError, match=f"{MAX_RUN_STEPS} control steps"):
        check_run_length(100.0, 20000.0)
    for bad in (float("nan"), float("inf"), -1.0, True):
        with pytest.raises(InputError):
            check_run_length(bad, 1000.0)
