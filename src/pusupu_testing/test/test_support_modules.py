"""The shared test support works as the tests rely on it: the plugin's fixtures reach a
package's own test folder, the TINY scenario is a valid 301-step run and ``tiny`` copies
it, and each refusal check fails on what it must refuse."""
from __future__ import annotations

import os
import subprocess
import sys

import numpy as np
import pytest

from pusupu_dynamics.planner import plan_setpoints
from pusupu_scenarios.scenario import load_robot_scenario
from pusupu_testing.fixtures import kill_all
from pusupu_testing.refusals import assert_process_refused, assert_refused, exit_code, nothing_written, refused
from pusupu_testing.scenarios import MOVE, SHORT, SHORT_STEPS, TINY, TINY_STEPS, tiny, write_scenario


def test_runs_root_is_this_tests_folder(runs_root, tmp_path):
    assert runs_root == tmp_path / "runs" and os.environ["PUSUPU_RUNS"] == str(runs_root)
    assert not runs_root.exists()


def test_ros_env_gives_the_test_its_own_local_domain(ros_env):
    assert os.environ["ROS_DOMAIN_ID"] == str(ros_env)
    assert os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] == "LOCALHOST"


def test_spawn_stops_its_children_after_the_test(spawn):
    # A child inherits SIGINT's disposition: under pytest run as a shell's background job
    # (SIG_IGN) it would ignore the SIGINT and be SIGKILLed after 5 s (-9). So it sets
    # Python's own handler, then says it is up (the SIGINT comes after that).
    code = ("import signal, time; signal.signal(signal.SIGINT, signal.default_int_handler); "
            "print('up', flush=True); time.sleep(60)")
    p = spawn([sys.executable, "-c", code], stdout=subprocess.PIPE, text=True)
    assert p.stdout.readline() == "up\n"
    assert spawn.procs == [p] and p.poll() is None
    # the fixture's teardown (SIGINT, by pid) is what a test relies on; do it here to see it
    kill_all(spawn.procs)
    p.stdout.close()
    assert p.returncode == -2


@pytest.mark.parametrize("base, duration, steps, move", [
    (TINY, 0.3, TINY_STEPS, [0.01, 0.005, 0.0, 0.0, 0.005, 0.0]),     # 10 mm in x, 5 mm in y, 5 mrad about y
    (SHORT, 0.2, SHORT_STEPS, [0.005, 0.0, 0.0, 0.0, 0.0, 0.0]),
])
def test_tiny_and_short_are_robot_runs_of_their_steps(tmp_path, base, duration, steps, move):
    path = write_scenario(tmp_path, base=base)
    assert path == tmp_path / "tiny.yaml"
    scenario = load_robot_scenario(str(path))
    assert scenario.duration_s == pytest.approx(duration) and scenario.control_rate_hz == 1000
    table = plan_setpoints(scenario.geometry, scenario.trajectory, scenario.control_period_s,
                           duration_s=scenario.duration_s, method=scenario.distribution, redundant=scenario.redundant)
    assert table.n_steps == steps
    # the move is the one written
    np.testing.assert_allclose(table.pose[-1] - table.pose[0], move, atol=1e-9)


def test_tiny_copies_and_changes_only_what_it_is_given():
    t = tiny(settle_s=1.0)
    assert t["settle_s"] == 1.0 and {k: v for k, v in t.items() if k != "settle_s"} == \
        {k: v for k, v in TINY.items() if k != "settle_s"}
    t["trajectory"]["poses"][1][0] = 9.0
    assert TINY["trajectory"] is MOVE and MOVE["poses"][1][0] == 0.01
    s = tiny(SHORT, settle_s=0.0)
    assert s["settle_s"] == 0.0 and s["trajectory"] == SHORT["trajectory"] and s["load_cell"] == TINY["load_cell"]
    s["load_cell"]["seed"] = 99
    assert TINY["load_cell"]["seed"] == SHORT["load_cell"]["seed"] == 3


@pytest.mark.parametrize("code, err, words", [
    (1, "error: bad", ("bad",)),                              # not exit code 2
    (2, "Traceback (most recent call last):\n bad", ("bad",)),
    (2, "error: bad", ("bad", "missing")),
])
def test_assert_refused_fails_on_what_is_no_refusal(code, err, words):
    with pytest.raises(AssertionError):
        assert_refused(code, err, *words)


def test_the_refusal_checks_pass_a_refusal(tmp_path, capsys):
    assert_refused(2, "pusupu: error: --out x: exists", "--out", "exists")
    r = subprocess.run([sys.executable, "-c", "import sys; sys.exit('error: no such file x')"],
                       capture_output=True, text=True)
    assert r.returncode == 1
    with pytest.raises(AssertionError):
        assert_process_refused(r, "no such file")
    print("error: --scenario y refused", file=sys.stderr)
    assert refused(capsys, 2, "--scenario y") == "error: --scenario y refused\n"
    print("no error word", file=sys.stderr)
    with pytest.raises(AssertionError):
        refused(capsys, 2)


def test_exit_code_is_the_returned_or_the_raised_one():
    import argparse
    parser = argparse.ArgumentParser()
    parser.add_argument("--n", type=int)

    def main(argv):
        return 3 if parser.parse_args(argv).n == 3 else None

    assert exit_code(main, ["--n", "3"]) == 3
    assert exit_code(main, ["--n", "4"]) == 0
    assert exit_code(main, ["--n", "x"]) == 2               # argparse's refusal: SystemExit(2)


def test_nothing_written_fails_on_a_run_folder_or_an_out(tmp_path):
    root, out = tmp_path / "runs", tmp_path / "out"
    nothing_written(root, out)
    root.mkdir()
    nothing_written(root, out)                 # an empty runs folder is nothing written
    (root / "run_1").mkdir()
    with pytest.raises(AssertionError):
        nothing_written(root)
    with pytest.raises(AssertionError):
        nothing_written(tmp_path / "none", tmp_path)


def test_run_main_looks_like_a_finished_process(monkeypatch):
    import argparse
    from pusupu_testing.in_process import run_main
    parser = argparse.ArgumentParser(prog="tool")
    parser.add_argument("n", type=int)

    def main(argv):
        n = parser.parse_args(argv).n
        print(f"n={n} runs={os.environ.get('PUSUPU_RUNS')}")
        print("error: odd", file=sys.stderr)
        return n

    monkeypatch.delenv("PUSUPU_RUNS", raising=False)
    r = run_main(main, [3], env={"PUSUPU_RUNS": "/x"})
    assert (r.args, r.returncode, r.stdout, r.stderr) == (["3"], 3, "n=3 runs=/x\n", "error: odd\n")
    assert "PUSUPU_RUNS" not in os.environ                         # set for the call only
    r = run_main(main, ["three"])
    assert r.returncode == 2 and "invalid int value: 'three'" in r.stderr and r.stdout == ""


def test_run_console_runs_the_script_with_its_arguments_and_runs_folder(tmp_path, monkeypatch):
    """What run_console passes on, through a stand-in script (the real one is run by
    test_cli.py's test_console_script_is_installed and every console-script test)."""
    from pusupu_testing import commands
    assert commands.PUSUPU == os.path.join(os.path.dirname(sys.executable), "pusupu")
    stand_in = tmp_path / "pusupu"
    stand_in.write_text('#!/bin/sh\necho "$@" "runs=${PUSUPU_RUNS:-unset}"; echo "error: x" >&2; exit 2\n')
    stand_in.chmod(0o755)
    monkeypatch.setattr(commands, "PUSUPU", str(stand_in))
    monkeypatch.delenv("PUSUPU_RUNS", raising=False)
    r = commands.run_console("simulate", tmp_path / "a.yaml", runs=tmp_path / "r")
    assert r.stdout == f"simulate {tmp_path / 'a.yaml'} runs={tmp_path / 'r'}\n"
    assert_process_refused(r, "error: x")
    assert commands.run_console("dou").stdout == "dou runs=unset\n"
