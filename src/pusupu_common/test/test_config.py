"""Strict YAML: what is not a YAML text file of sane shape is an InputError naming the file."""

from importlib import resources
from pathlib import Path

import numpy as np
import pytest

from pusupu_common.config import MAX_DEPTH, MAX_FILE_BYTES, read_yaml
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
    """No shipped config or scenario file gives a key twice (every package's config/)."""
    files = []
    for pkg in ("pusupu_bringup", "pusupu_dynamics", "pusupu_plant_sim", "pusupu_position_ctrl",
                "pusupu_force_ctrl"):
        files += sorted(Path(str(resources.files(pkg) / "config")).rglob("*.yaml"))
    assert len(files) >= 15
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
