import json

import numpy as np
import pytest

from pusupu_bringup.runs import new_run_dir, write_summary
from pusupu_common.validation import InputError


def test_new_run_dir_and_latest(tmp_path, monkeypatch):
    monkeypatch.setenv("PUSUPU_RUNS", str(tmp_path / "runs"))
    first = new_run_dir("dou")
    second = new_run_dir("dou")
    assert first != second and first.is_dir() and second.is_dir()
    latest = tmp_path / "runs" / "latest"
    assert latest.is_symlink() and latest.resolve() == second.resolve()


def test_out_must_be_empty(tmp_path):
    out = tmp_path / "o"
    assert new_run_dir("x", out) == out.absolute()
    (out / "summary.json").write_text("{}")
    with pytest.raises(InputError, match="empty"):
        new_run_dir("x", out)


def test_write_summary_numpy(tmp_path):
    path = write_summary(tmp_path, {"a": np.float64(1.5), "b": np.arange(3)})
    assert json.loads(path.read_text()) == {"a": 1.5, "b": [0, 1, 2]}
    with pytest.raises(ValueError):
        write_summary(tmp_path, {"nan": float("nan")})
