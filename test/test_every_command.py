"""Every user command on every shipped scenario it accepts, run as a user runs it.

The commands: ``pusupu run``, ``simulate``, ``dou``, ``compare`` (the subcommands of
``pusupu.commands``) and the two tools the README lists,
``python -m pusupu_experiments.tuning`` and ``python -m pusupu_sim.single_axis``.
Each accepted scenario runs through the real entry point (the ``pusupu`` console
script in a subprocess, or ``pusupu.cli.main`` / the tool's ``main`` in
process where a subprocess only adds start-up time) and the test checks the exit code
and the files and keys written; each scenario a command does not take is refused with
exit 2 and a message that says why, with nothing written.

Runs are short variants of the shipped scenarios (:func:`short_variant`: the same
file with the same keys and trajectory type, a shorter trajectory and settle time),
except the single-axis ``simulate`` runs, which use the shipped files as they are
(``pusupu simulate --scenario wen_axis_nominal`` was broken). The graph runs start
processes: they are marked slow and each uses its own ROS domain (``ros_env``).
"""
from __future__ import annotations

import json
import os
import subprocess
from pathlib import Path

import numpy as np
import pytest
import yaml

from pusupu import cli

from pusupu_sim import single_axis

from pusupu_experiments import tuning
from pusupu_analysis.analyze import LIVE_KEYS
from pusupu_scenarios.scenario_files import scenario_dir, shipped_scenarios

from pusupu_testing.close import assert_close
from pusupu_testing.refusals import assert_refused, nothing_written
from pusupu_testing.commands import PUSUPU



def kind_of(name: str) -> str:
    return yaml.safe_load((scenario_dir() / f"{name}.yaml").read_text())["kind"]


ROBOT = [n for n in shipped_scenarios() if kind_of(n) == "robot"]
SINGLE_AXIS = [n for n in shipped_scenarios() if kind_of(n) == "single_axis"]

ROBOT_SUMMARY_KEYS = {
    "scenario", "kind", "engine", "position_controller", "force_controller", "redundant", "distribution",
    "duration_s", "control_rate_hz", "load_cell_noise_std_N", "position_error_mm", "branch_force_error_N",
    "peak_branch_force_N", "peak_branch_force_reference_N", "max_peak_branch_force_N", "wall_time_s",
    "real_time_factor", "plant_substeps", "following_error_level", "fault", "paper", "figures"}
SINGLE_AXIS_SUMMARY_KEYS = {
    "scenario", "kind", "engine", "position_controller", "force_controller", "duration_s", "control_rate_hz",
    "position_error_mm", "branch_force_error_N", "peak_branch_force_N", "wall_time_s", "real_time_factor",
    "peak_error_mm", "peak_error_after_step_mm", "settling_time_s", "settled", "steady_state_error_mm", "fault",
    "figures"}
ROBOT_FIGURES = {"position_errors.png", "branch_forces.png", "branch_force_errors.png"}
# what pusupu analyze reproduces of a graph run's summary (the README's list)
ANALYZE_KEYS = (ROBOT_SUMMARY_KEYS - set(LIVE_KEYS)) | {
    "engine", "realtime_mode", "bag", "topics", "topics_counts_source", "timing", "steps", "parameters_at_start",
    "parameter_changes", "gains"}


def test_the_shipped_scenarios_are_the_ones_covered():
    """A scenario added to config/scenarios/ is covered here automatically, by kind."""
    assert set(ROBOT) | set(SINGLE_AXIS) == set(shipped_scenarios())
    assert ROBOT and SINGLE_AXIS


def short_variant(name: str, folder: Path) -> tuple[Path, float]:
    """The shipped scenario ``name`` with a shorter run, written to ``folder/<name>.yaml``
    (same keys, same trajectory type and sections), and its run duration [s]."""
    data = yaml.safe_load((scenario_dir() / f"{name}.yaml").read_text())
    if data["kind"] == "single_axis":
        data["duration_s"] = 2.5            # the load step at 2 s stays inside the run
        duration = 2.5
    else:
        traj = data["trajectory"]
        if traj["type"] == "dou_circle":    # a 10 mm circle at 40 mm/s: 0.785 s
            traj.update(diameter_m=0.01, mean_speed_m_s=0.04)
            length = np.pi * 0.01
            traj_s = length / 0.04
        else:                               # the first leg of the waypoint tour
            traj["times_s"] = traj["times_s"][:2]
            traj["poses"] = traj["poses"][:2]
            traj_s = float(traj["times_s"][-1])
        data["settle_s"] = 0.05
        duration = traj_s + 0.05
    path = folder / f"{name}.yaml"
    path.write_text(yaml.safe_dump(data, sort_keys=False))
    return path, duration


def summary_of(out: Path, name: str = "summary.json") -> dict:
    return json.loads((out / name).read_text())


# --------------------------------------------------------------------------- simulate

@pytest.mark.parametrize("name", ROBOT)
def test_simulate_every_robot_scenario(tmp_path, runs_root, capsys, name):
    path, duration = short_variant(name, tmp_path)
    out = tmp_path / "out"
    assert cli.main(["simulate", "--scenario", str(path), "--out", str(out)]) == 0, capsys.readouterr().err
    assert {"summary.json", "signals.npz"} | ROBOT_FIGURES <= {p.name for p in out.iterdir()}
    s = summary_of(out)
    assert ROBOT_SUMMARY_KEYS <= set(s)
    assert s["scenario"] == name and s["kind"] == "robot" and s["engine"] == "in_process"
    assert s["duration_s"] == pytest.approx(duration, abs=1.5e-3)
    assert s["fault"] is None and s["following_error_level"] == "OK"
    assert len(s["peak_branch_force_N"]) == 6 and len(s["position_error_mm"]["rms"]) == 5
    assert s["redundant"] == (name != "dou_circle_non_redundant")
    with np.load(out / "signals.npz") as sig:
        assert sig["t_s"].shape[0] == round(duration * s["control_rate_hz"]) + 1
    assert f"run folder: {out}" in capsys.readouterr().out


@pytest.mark.parametrize("name", SINGLE_AXIS)
def test_simulate_every_single_axis_scenario_as_shipped(tmp_path, monkeypatch, capsys, name):
    """Exactly the user's command, on the shipped file: through the console script for
    wen_axis_nominal (the one that was broken), through ``cli.main`` in process for the
    others (the same command; the process adds only its start-up)."""
    out = tmp_path / "out"
    argv = ["simulate", "--scenario", name, "--position-controller", "imc", "--out", str(out)]
    if name == ("wen_axis_nominal" if "wen_axis_nominal" in SINGLE_AXIS else SINGLE_AXIS[0]):
        r = subprocess.run([PUSUPU, *argv], capture_output=True, text=True, timeout=300,
                           env=dict(os.environ, PUSUPU_RUNS=str(tmp_path)))
    else:
        monkeypatch.setenv("PUSUPU_RUNS", str(tmp_path))
        code = cli.main(argv)
        std = capsys.readouterr()
        r = subprocess.CompletedProcess(argv, code, std.out, std.err)
    assert r.returncode == 0, r.stderr[-3000:]
    assert {"summary.json", "signals.npz", "position_error.png"} <= {p.name for p in out.iterdir()}
    s = summary_of(out)
    assert SINGLE_AXIS_SUMMARY_KEYS <= set(s)
    assert s["scenario"] == name and s["kind"] == "single_axis" and s["engine"] == "in_process"
    assert s["force_controller"] == "none" and s["branch_force_error_N"] is None
    assert s["duration_s"] == pytest.approx(6.0, abs=1.5e-3) and s["control_rate_hz"] == pytest.approx(1000.0)
    assert 0.0 < s["peak_error_mm"] < 20.0 and s["peak_error_after_step_mm"] <= s["peak_error_mm"]
    assert s["figures"] == ["position_error.png"]
    with np.load(out / "signals.npz") as sig:
        assert sig["t_s"].shape == sig["error_m"].shape == (6000,)
    assert name in r.stdout and str(out) in r.stdout


# --------------------------------------------------------------------------- dou and compare

def test_dou_writes_its_files_and_takes_no_scenario(tmp_path, runs_root, capsys):
    out = tmp_path / "out"
    assert cli.main(["dou", "--out", str(out)]) == 0
    assert {"summary.json", "peak_forces.txt", "branch_forces_non_redundant.png", "branch_forces_wls.png",
            "branch_forces_minimax.png"} <= {p.name for p in out.iterdir()}
    s = summary_of(out)
    assert s["kind"] == "dou_example" and set(s["peak_branch_force_N"]) == {"non_redundant", "wls", "minimax"}
    assert all(len(v) == 6 for v in s["per_branch_peak_N"].values())
    capsys.readouterr()
    for name in shipped_scenarios():
        # a scenario is not a geometry: refused naming a key the geometry does not have
        code = cli.main(["dou", "--geometry", str(scenario_dir() / f"{name}.yaml"), "--out", str(tmp_path / "x")])
        assert_refused(code, capsys.readouterr().err, "key", f"{name}.yaml")
        with pytest.raises(SystemExit) as info:
            cli.main(["dou", "--scenario", name])
        assert info.value.code == 2 and "unrecognized arguments: --scenario" in capsys.readouterr().err
    nothing_written(runs_root, tmp_path / "x")


def test_compare_quick_writes_its_report_and_takes_no_scenario(tmp_path, runs_root, capsys, monkeypatch):
    """``compare --quick`` serially (``--jobs 0``) on 0.05 s of the circle rather than
    --quick's 0.4 s: the same eight runs, tables and files in half the time (the figures
    are most of what is left). The user's default, one local Dask worker, on the whole
    --quick: test_cluster.py's console-script run (slow tier); Dask itself in the fast
    tier: test_cluster.py's run_jobs test."""
    from pusupu_experiments import compare
    monkeypatch.setattr(compare, "QUICK_DURATION_S", 0.05)
    out = tmp_path / "out"
    assert cli.main(["compare", "--quick", "--jobs", "0", "--out", str(out)]) == 0
    names = {p.name for p in out.iterdir()}
    assert {"compare.json", "report.md"} <= names and any(n.endswith("_force_errors.png") for n in names)
    c = summary_of(out, "compare.json")
    assert c["quick"] is True and set(c["tables"]) and all(len(r["E_N"]) == 6 for r in c["runs"].values())
    assert len(c["runs"]) == 8 and c["duration_s"] == pytest.approx(0.05, abs=1.5e-3)
    capsys.readouterr()
    for name in shipped_scenarios():
        with pytest.raises(SystemExit) as info:
            cli.main(["compare", "--scenario", name])
        assert info.value.code == 2 and "unrecognized arguments: --scenario" in capsys.readouterr().err


# --------------------------------------------------------------------------- the tools

@pytest.mark.parametrize("name", ROBOT)
def test_tuning_on_every_robot_scenario(tmp_path, runs_root, capsys, name):
    """Serially (``--jobs 0``): what is tested is the scenario through the tool; a local
    Dask worker per scenario only added its start-up (Dask: test_cluster.py)."""
    path, _ = short_variant(name, tmp_path)
    out = tmp_path / "out"
    code = tuning.main(["--scenario", str(path), "--controllers", "pi", "--budget", "2", "--explore", "0",
                        "--duration", "0.05", "--jobs", "0", "--out", str(out)])
    assert code == 0, capsys.readouterr().err
    t = summary_of(out, "tuning.json")
    (result,) = t["results"]
    assert result["controller"] == "pi" and result["n_runs"] >= 1 and np.isfinite(result["best"]["J_N"])
    assert set(result["best_gains"]) and str(path) in t["command"]


@pytest.mark.parametrize("name", SINGLE_AXIS)
def test_tuning_refuses_a_single_axis_scenario(tmp_path, runs_root, capsys, name):
    code = tuning.main(["--scenario", name, "--controllers", "pi", "--budget", "2", "--explore", "0",
                        "--out", str(tmp_path / "out")])
    assert_refused(code, capsys.readouterr().err, "single-axis", name)
    nothing_written(runs_root, tmp_path / "out")


def test_single_axis_tool_on_every_single_axis_scenario(tmp_path, capsys):
    paths = [short_variant(name, tmp_path)[0] for name in SINGLE_AXIS]
    assert single_axis.main(["--scenarios", *map(str, paths), "--controllers", "three_loop,imc"]) == 0
    lines = capsys.readouterr().out.splitlines()
    rows = [line.split() for line in lines[1:]]
    assert [(r[0], r[1]) for r in rows] == [(str(p), c) for p in paths for c in ("three_loop", "imc")]
    assert all(np.isfinite(float(r[2])) and float(r[2]) > 0 for r in rows)


@pytest.mark.parametrize("name", ROBOT)
def test_single_axis_tool_refuses_a_robot_scenario(capsys, name):
    assert_refused(single_axis.main(["--scenarios", name]), capsys.readouterr().err, "single_axis", name)


# --------------------------------------------------------------------------- run (the graph)

@pytest.mark.parametrize("name", SINGLE_AXIS)
def test_run_refuses_a_single_axis_scenario(tmp_path, runs_root, capsys, name):
    """Refused before any process starts: in process (nothing to start), and once through
    the console script."""
    out = tmp_path / "out"
    code = cli.main(["run", "--no-progress", "--scenario", name, "--out", str(out)])
    assert_refused(code, capsys.readouterr().err, "robot scenario", name)
    if name == SINGLE_AXIS[0]:
        r = subprocess.run([PUSUPU, "run", "--no-progress", "--scenario", name, "--out", str(out)],
                           capture_output=True, text=True, timeout=120, env=os.environ.copy())
        assert_refused(r.returncode, r.stderr, "robot scenario", name)
    nothing_written(runs_root, out)


@pytest.mark.slow
@pytest.mark.parametrize("name", ROBOT)
def test_run_every_robot_scenario_on_the_graph(tmp_path, ros_env, name):
    path, duration = short_variant(name, tmp_path)
    out = tmp_path / "out"
    r = subprocess.run([PUSUPU, "run", "--no-progress", "--scenario", str(path), "--out", str(out)],
                       capture_output=True, text=True, timeout=300, env=os.environ.copy())
    assert r.returncode == 0, r.stderr[-3000:]
    names = {p.name for p in out.iterdir()}
    before = sorted(names)
    assert {"summary.json", "params.yaml", "bag", "logs"} | ROBOT_FIGURES <= names
    assert (out / "bag" / "metadata.yaml").is_file() and (out / "bag" / "bag_0.mcap").is_file()
    s = summary_of(out)
    assert ROBOT_SUMMARY_KEYS - {"plant_substeps"} <= set(s)
    assert s["scenario"] == name and s["engine"] == "graph" and s["fault"] is None
    assert s["nodes"] == {n: 0 for n in ("recorder", "planner", "pmac", "dsp", "plant")}
    steps = round(duration * 1000) + 1
    assert s["steps"] == {"planned": steps, "in_bag": steps}
    assert s["ros_domain_id"] == ros_env
    dou = yaml.safe_load((scenario_dir() / f"{name}.yaml").read_text())["trajectory"]["type"] == "dou_circle"
    assert ("dou_example" in s) == dou and (out / "dou_example").is_dir() == dou
    if dou:
        assert set(s["dou_example"]["peak_branch_force_N"]) == {"non_redundant", "wls", "minimax"}
    # pusupu analyze: the same summary from the bag and the run folder's records, to 1e-12
    an = tmp_path / "analyzed"
    r = subprocess.run([PUSUPU, "analyze", str(out), "--out", str(an)], capture_output=True, text=True,
                       timeout=300, env=os.environ.copy())
    assert r.returncode == 0, r.stderr[-3000:]
    a = summary_of(an)
    assert ANALYZE_KEYS <= set(a) and not set(LIVE_KEYS) & set(a)
    for key in set(a) - {"analyzed_from"}:
        assert_close(a[key], s[key], key)
    assert ROBOT_FIGURES <= {p.name for p in an.iterdir()}
    assert sorted(p.name for p in out.iterdir()) == before        # the run folder is left alone
