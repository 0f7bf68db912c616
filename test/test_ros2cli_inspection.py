"""The default graph is inspectable with the ros2 command line, in lockstep and in real time.

ros2cli is not on PyPI, so each ``ros2`` call is what it does (pusupu_testing.ros2cli_probe):
a NEW process with a NEW rclpy node on the run's domain, the CLI's steps and its default
timeouts (``wait_for_services`` 5 s for parameters, ``--timeout`` 1 s of ``param get``;
an answer the CLI would wait for without limit is given the same 5 s). While the default
graph runs (default chain priority: SCHED_FIFO 50 in real time, normal in lockstep) it
must list all six nodes, answer ``param list`` / ``param get`` of pmac, dsp and plant,
``lifecycle get`` of every lifecycle node with ``active [3]``, and deliver one
``/pusupu/load_cell`` message to ``topic echo --once``.

One deviation, measured: the discovery spin is 4 s, not the CLI's 0.5 s
(``--spin-time``). On a busy 2-core machine a fresh node found six plain idle rclpy
nodes (no pusupu graph at all) within 0.06-3.0 s, 3 of 8 times within 0.5 s: a
participant that does not answer the new node's announcement is found at its next
periodic one, every 3 s (Fast DDS's default). The README says so (``--spin-time``, or
the ros2 daemon, which keeps what it discovered).
"""
from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time

import pytest

from pusupu_testing.graph_runs import fifo_allowed, run_cmd
from pusupu_testing.scenarios import write_scenario

PROBE = [sys.executable, "-m", "pusupu_testing.ros2cli_probe"]
NODES = {"/planner", "/plant", "/pmac", "/dsp", "/recorder", "/pusupu_orchestrator"}
LIFECYCLE = ("pmac", "dsp", "plant", "planner", "recorder")
SPIN_TIME_S = 4.0          # see the module docstring


def cli_start(*call, spin_time_s: float = SPIN_TIME_S) -> subprocess.Popen:
    """One ros2 call, as a new process."""
    return subprocess.Popen([*PROBE, "--spin-time", str(spin_time_s), *call], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, env=os.environ.copy())


def cli_result(proc: subprocess.Popen, call) -> dict:
    """A ros2 call's JSON result (a generous timeout: only against hanging)."""
    try:
        out, err = proc.communicate(timeout=300)
    except subprocess.TimeoutExpired:
        proc.kill()
        out, err = proc.communicate()
    assert out.strip(), f"{call}: no result; {err[-2000:]}"
    return json.loads(out.strip().splitlines()[-1])


def cli(*call, spin_time_s: float = SPIN_TIME_S) -> dict:
    return cli_result(cli_start(*call, spin_time_s=spin_time_s), call)


def start_graph(tmp_path, realtime: bool) -> subprocess.Popen:
    # default priority (no --chain-priority). The platform still after 0.25 s; long enough
    # to be inspected (lockstep runs up to ~4 x real time: 120 s of sim take 30 s of wall
    # or more), and stopped once it has been
    path = write_scenario(tmp_path, "still", settle_s=89.75 if realtime else 119.75)
    argv = run_cmd("--scenario", path, "--out", tmp_path / "run")
    if realtime:
        # this test is about inspection: on a machine this busy the real-time watchdog
        # (its own test: test_graph_run.py) may otherwise end the run before it is done
        argv += ["--realtime", "--set", "plant.max_consecutive_late=1000000"]
    return subprocess.Popen(argv, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            env=os.environ.copy(), start_new_session=True)


def stop(p: subprocess.Popen) -> None:
    if p.poll() is None:
        os.kill(p.pid, signal.SIGINT)          # by pid: the orchestrator stops its children
    try:
        p.communicate(timeout=120)
    except subprocess.TimeoutExpired:
        os.kill(p.pid, signal.SIGKILL)         # its children end with it (die_with_parent)
        p.communicate(timeout=10)


@pytest.mark.slow
@pytest.mark.parametrize("realtime", [False, True], ids=["lockstep", "realtime"])
def test_ros2_cli_calls_answer_on_the_default_graph(tmp_path, ros_env, realtime):
    if realtime and not fifo_allowed():
        pytest.skip("the OS refuses SCHED_FIFO here (no root, CAP_SYS_NICE or rtprio limit): the real-time "
                    "default priority cannot be applied")
    p = start_graph(tmp_path, realtime)
    try:
        end = time.monotonic() + 300
        while cli("lifecycle_get", "plant", spin_time_s=1.0).get("result") != "active [3]":
            assert p.poll() is None, f"pusupu run ended (code {p.returncode}): {p.stderr.read()[-2000:]}"
            assert time.monotonic() < end, "the plant did not become active"
        calls = [("node_list",), ("param_list", "pmac"), ("param_list", "dsp"), ("param_list", "plant"),
                 ("param_get", "pmac", "controller"), ("param_get", "dsp", "controller"),
                 ("param_get", "plant", "realtime"), *(("lifecycle_get", n) for n in LIFECYCLE),
                 ("echo_once", "/pusupu/load_cell")]
        # all at once, as several terminals would (each its own process and node)
        started = {c: cli_start(*c) for c in calls}
        results = {c: cli_result(proc, c) for c, proc in started.items()}
        assert p.poll() is None, "the run ended while it was inspected: the results do not say it was running"
    finally:
        stop(p)
    failed = {c: r for c, r in results.items() if not r["ok"]}
    assert not failed, failed
    assert NODES <= set(results[("node_list",)]["result"]), results[("node_list",)]
    for node, some in (("pmac", "imc.lambda1_s"), ("dsp", "fofpid.k_p"), ("plant", "load_cell_noise_std_N")):
        assert {some, "realtime_priority", "use_sim_time"} <= set(results[("param_list", node)]["result"]), node
    assert results[("param_get", "pmac", "controller")]["result"] == "imc"
    assert results[("param_get", "dsp", "controller")]["result"] == "fofpid"
    assert results[("param_get", "plant", "realtime")]["result"] is realtime
    for n in LIFECYCLE:
        assert results[("lifecycle_get", n)]["result"] == "active [3]", n
    assert results[("echo_once", "/pusupu/load_cell")]["result"]["type"] == "geometry_msgs/msg/WrenchStamped"
