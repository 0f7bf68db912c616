import json
import os
from pathlib import Path

import numpy as np
import pytest

from pusupu_common.runs import new_run_dir, write_summary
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


def _make_many(args):
    root, n, barrier = args
    os.environ["PUSUPU_RUNS"] = root
    barrier.wait()                      # every process starts creating at once
    return [str(new_run_dir("race")) for _ in range(n)]


def test_run_folders_created_concurrently_are_distinct(tmp_path):
    """Several processes create folders of the same name in the same second: each gets its
    own (mkdir claims the name), none fails, and runs/latest is a link to one of them."""
    import multiprocessing as mp
    root = tmp_path / "runs"
    n_procs, n_each = 4, 150
    ctx = mp.get_context("fork")
    with ctx.Manager() as manager:
        barrier = manager.Barrier(n_procs)
        with ctx.Pool(n_procs) as pool:
            made = pool.map(_make_many, [(str(root), n_each, barrier)] * n_procs)
    paths = [p for chunk in made for p in chunk]
    assert len(paths) == len(set(paths)) == n_procs * n_each
    assert all(Path(p).is_dir() and not any(Path(p).iterdir()) for p in paths)
    latest = root / "latest"
    assert latest.is_symlink() and str(latest.resolve()) in {str(Path(p).resolve()) for p in paths}
    # no temporary links left behind
    assert sorted(p.name for p in root.iterdir() if p.name.startswith(".")) == []


def test_out_at_a_file_or_unwritable_place_is_an_input_error(tmp_path):
    a_file = tmp_path / "f"
    a_file.write_text("x")
    for out in (a_file, a_file / "sub", Path("/proc/pusupu-no-such-dir")):
        with pytest.raises(InputError, match="--out"):
            new_run_dir("x", out)
    assert a_file.read_text() == "x"
