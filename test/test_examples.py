"""Every script in ``examples/`` and the Python API guide's two scripts, run as a user runs them.

``./with-venv python examples/NAME.py ARGS`` sets up the venv and then runs this venv's
``python`` on the script from the repository root with the venv's ``bin/`` first on
PATH; the tests run exactly that command line in a subprocess (the setup step has
already run for the tests themselves). The script's output is then checked against
the run folders it wrote, read back independently (``signals.npz`` with numpy, the bag
with the ``mcap`` library's ROS 2 reader). The graph ones start ``pusupu run`` on the
test's own ROS domain (``ros_env``; the script is started with ``spawn``, which kills it
by pid afterwards). All are marked slow.
"""
from __future__ import annotations

import json
import os
import re
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[1]
EXAMPLES = ROOT / "examples"
TESTED = {"compare_force_controllers.py", "live_noise_change.py", "tabulate_runs.py"}


def user_env() -> dict:
    """What ``./with-venv`` sets before it runs the command."""
    venv_bin = Path(sys.executable).parent
    return dict(os.environ, PATH=f"{venv_bin}{os.pathsep}{os.environ.get('PATH', '')}",
                VIRTUAL_ENV=str(venv_bin.parent))


def command(script: str, *args) -> list[str]:
    return ["python", f"examples/{script}", *map(str, args)]


def run_example(script: str, *args, timeout: float = 600) -> subprocess.CompletedProcess:
    return subprocess.run(command(script, *args), cwd=ROOT, env=user_env(), capture_output=True, text=True,
                          timeout=timeout)


def table_rows(text: str) -> list[list[str]]:
    """The body rows of the first Markdown table in ``text``, as cells."""
    lines = [ln for ln in text.splitlines() if ln.startswith("|")]
    return [[c.strip() for c in ln.strip("|").split(" | ")] for ln in lines[2:]]


def test_every_example_has_its_test():
    assert {p.name for p in EXAMPLES.glob("*.py")} == TESTED


@pytest.mark.slow
def test_compare_force_controllers(tmp_path):
    out = tmp_path / "cmp"
    r = run_example("compare_force_controllers.py", "--out", out)
    assert r.returncode == 0, r.stderr[-3000:]
    rows = table_rows(r.stdout)
    assert [row[0] for row in rows] == ["1", "2", "3", "4", "5", "6"]
    assert r.stdout.splitlines()[-1] == f"output folder: {out}"
    assert (out / "table.md").read_text() in r.stdout
    for col, controller in ((1, "pi"), (2, "fofpid")):
        summary = json.loads((out / controller / "summary.json").read_text())
        assert summary["force_controller"] == controller and summary["scenario"] == "dou_circle"
        # E per branch (Wen eq. 31) recomputed here from the run's signals.npz
        with np.load(out / controller / "signals.npz") as npz:
            e = np.mean(np.abs(npz["branch_force_N"] - npz["branch_force_reference_N"]), axis=0)
        assert [float(row[col]) for row in rows] == pytest.approx(e, abs=6e-4)
    for row in rows:
        assert float(row[3]) == pytest.approx(100 * (float(row[2]) / float(row[1]) - 1), abs=0.05)
    assert sorted(p.name for p in out.iterdir()) == ["fofpid", "pi", "table.md"]


def mcap_residuals(bag_dir: Path) -> tuple[np.ndarray, np.ndarray]:
    """(stamp [s], load cell - branch force 6 [N]) per step, read with the mcap library's
    own ROS 2 reader, joined by header stamp."""
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory
    cell, force = {}, {}
    with open(next(bag_dir.glob("*.mcap")), "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        for _, channel, _, msg in reader.iter_decoded_messages(topics=["/pusupu/load_cell",
                                                                       "/pusupu/joint_states"]):
            stamp = msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec
            if channel.topic == "/pusupu/load_cell":
                cell[stamp] = msg.wrench.force.z
            else:
                force[stamp] = msg.effort[5]
    stamps = sorted(cell)
    assert stamps == sorted(force)
    return np.array(stamps) * 1e-9, np.array([cell[s] - force[s] for s in stamps])


@pytest.mark.slow
def test_live_noise_change_then_tabulate(tmp_path, spawn):
    import matplotlib.image

    out = tmp_path / "live"
    p = spawn(command("live_noise_change.py", "--out", out), cwd=ROOT, env=user_env(), stdout=subprocess.PIPE,
              stderr=subprocess.PIPE, text=True)
    stdout, stderr = p.communicate(timeout=900)
    assert p.returncode == 0, stderr[-3000:]
    # the PNG exists and decodes
    image = matplotlib.image.imread(out / "noise_change.png")
    assert image.ndim == 3 and image.shape[0] > 100 and image.shape[1] > 100
    # the read-only parameter was refused with the plant's reason
    assert re.search(r"set control_rate_hz = 500: refused: .*read-only", stdout), stdout
    # the before/after statistics, against the bag read with mcap's own reader
    summary = json.loads((out / "run" / "summary.json").read_text())
    (change,) = [c for c in summary["parameter_changes"] if c["parameter"] == "load_cell_noise_std_N"]
    assert change["to"] == 5.0 and change["sim_time_s"] >= 0.5
    assert f"change recorded at sim time {change['sim_time_s']:.3f} s" in stdout
    t, resid = mcap_residuals(out / "run" / "bag")
    before, after = resid[t <= change["sim_time_s"] + 1e-9], resid[t > change["sim_time_s"] + 1e-9]
    printed = dict(re.findall(r"^(before|after): +noise std ([0-9.]+) N over \d+ samples$", stdout, re.M))
    assert float(printed["before"]) == pytest.approx(np.std(before), abs=6e-5)
    assert float(printed["after"]) == pytest.approx(np.std(after), abs=6e-5)
    assert f"over {before.size} samples" in stdout and f"over {after.size} samples" in stdout
    # the effect: an ideal load cell only quantises (0.01 N steps) before; 5 N after
    # (sample std of n samples: 5 N +- 5 sigma, sigma = 5 / sqrt(2 n))
    assert before.size > 400 and np.max(np.abs(before)) <= 0.01
    assert after.size > 1000 and abs(np.std(after) - 5.0) < 5 * 5.0 / np.sqrt(2 * after.size)
    assert sorted(p.name for p in out.iterdir()) == ["noise_change.png", "run"]

    # the run, its bag inside it, and a copy of that bag alone: one table, three equal rows
    bare = tmp_path / "elsewhere" / "bag"
    shutil.copytree(out / "run" / "bag", bare)
    table_dir = tmp_path / "table"
    r = run_example("tabulate_runs.py", out / "run", out / "run" / "bag", bare, "--out", table_dir)
    assert r.returncode == 0, r.stderr[-3000:]
    rows = table_rows(r.stdout)
    assert [row[0] for row in rows] == [str(out / "run"), str(out / "run" / "bag"), str(bare)]
    assert rows[0][1:] == rows[1][1:] == rows[2][1:]
    steps, duration, e = int(rows[0][1]), float(rows[0][2]), [float(x) for x in rows[0][3:9]]
    assert steps == summary["steps"]["in_bag"] == 4001 and duration == pytest.approx(4.0)
    assert e == pytest.approx(summary["branch_force_error_N"]["mean_abs"], abs=6e-4)
    assert float(rows[0][9]) == pytest.approx(summary["max_peak_branch_force_N"], abs=6e-4)
    assert float(rows[0][10]) == pytest.approx(max(summary["position_error_mm"]["rms"]), abs=6e-4)
    assert (table_dir / "runs.md").read_text() in r.stdout
    assert len((table_dir / "runs.csv").read_text().splitlines()) == 4

    # the API behind it: the bare bag loads to the run's own arrays
    import pusupu
    a, b = pusupu.load_run(out / "run"), pusupu.load_run(bare)
    assert b.summary == {"control_rate_hz": 1000.0, "realtime_mode": False}
    np.testing.assert_array_equal(a.t_s, b.t_s)
    assert set(a) == set(b) and {"branch_force_N", "load_cell_N", "position_error_m"} <= set(a)
    for k in a:
        np.testing.assert_array_equal(a[k], b[k], err_msg=k)


@pytest.mark.slow
def test_tabulate_refuses_a_folder_that_is_no_run(tmp_path):
    (tmp_path / "empty").mkdir()
    r = run_example("tabulate_runs.py", tmp_path / "empty", tmp_path / "empty", "--out", tmp_path / "never",
                    timeout=120)
    assert r.returncode == 2 and "a run folder (with summary.json) or a bag folder" in r.stderr
    assert not (tmp_path / "never").exists()


def readme_blocks() -> list[str]:
    text = (ROOT / "docs" / "guide" / "python-api.md").read_text(encoding="utf-8")
    section = text.split("\n## Two scripts to start from\n", 1)[1].split("\n## ", 1)[0]
    return re.findall(r"```python\n(.*?)```", section, re.S)


def run_readme_block(code: str, tmp_path: Path, proc_start=None) -> subprocess.CompletedProcess:
    script = tmp_path / "snippet.py"
    script.write_text(code)
    env = dict(user_env(), PUSUPU_RUNS=str(tmp_path / "runs"))
    argv = ["python", str(script)]
    if proc_start is None:
        return subprocess.run(argv, cwd=tmp_path, env=env, capture_output=True, text=True, timeout=600)
    p = proc_start(argv, cwd=tmp_path, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    out, err = p.communicate(timeout=900)
    return subprocess.CompletedProcess(argv, p.returncode, out, err)


def test_readme_has_the_two_api_blocks():
    blocks = readme_blocks()
    assert len(blocks) == 2 and "pusupu.simulate(" in blocks[0] and "pusupu.LiveGraph(" in blocks[1]


@pytest.mark.slow
def test_readme_block_in_process(tmp_path):
    r = run_readme_block(readme_blocks()[0], tmp_path)
    assert r.returncode == 0, r.stderr[-3000:]
    (run,) = [d for d in (tmp_path / "runs").iterdir() if d.name != "latest"]
    summary = json.loads((run / "summary.json").read_text())
    assert summary["force_controller"] == "pi" and summary["gains"]["force"]["values"]["pi.kp_Nm_per_N"] == 0.012
    assert r.stdout.startswith(f"{run} 0 {summary['branch_force_error_N']['mean_abs']}")
    assert "mean" in r.stdout and "std" in r.stdout            # the DataFrame's describe()


@pytest.mark.slow
def test_readme_block_live_graph(tmp_path, spawn, ros_env):
    r = run_readme_block(readme_blocks()[1], tmp_path, spawn)
    assert r.returncode == 0, r.stderr[-3000:]
    lines = r.stdout.splitlines()
    assert lines[0] == "-1.0" and lines[1] == "True "           # the scenario's noise; accepted, no reason
    float(lines[2])                                             # a load-cell reading [N]
    (run,) = [d for d in (tmp_path / "runs").iterdir() if d.name != "latest"]
    summary = json.loads((run / "summary.json").read_text())
    assert summary["ros_domain_id"] == ros_env                  # the domain this process had set
    assert summary["fault"]["kind"] == "signal" and "SIGINT" in summary["fault"]["message"]
    (change,) = summary["parameter_changes"]
    assert change["parameter"] == "load_cell_noise_std_N" and change["to"] == 5.0
    assert 0.5 <= change["sim_time_s"] <= summary["duration_s"]  # asked once /clock had passed 0.5 s
    assert lines[3].startswith(str(run))
