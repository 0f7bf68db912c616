"""``pusupu run``: the whole graph as child processes, on short scenarios.

* equivalence with the in-process engine and published == recorded on every topic;
* inspection with rclpy's graph, parameter and lifecycle clients while it runs, and a
  run-time parameter change that takes effect (the load-cell noise) or is refused;
* faults: each node killed mid-run; a NaN command rejected at the plant; SIGTERM of the
  orchestrator; a bad scenario refused before anything starts;
* real-time mode: lateness and lag reported apart; the watchdog stops a late controller;
* the graph contract: every fast-path reader accepts its publisher's bytes, the record
  blocks are rclpy's serialization, the docs' topic table is lockstep.TOPICS.

Every graph run is marked slow (each takes 10-20 s of wall time on a loaded 2-core
machine, most of it process start-up).
"""
from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
import yaml

from pusupu import cli
import pusupu_bag as bag

from pusupu_bringup import graph_params as gp
from pusupu_bringup.graph_startup import NODES, graph_defaults
from pusupu_common import contract
from pusupu_ros import lockstep as ls
from pusupu_testing.graph_runs import (LIVE_SETTLE_S, LIVE_STEPS, children_of, independent_counts, pusupu_run,
                                       run_cmd, start_run, summary_of)
from pusupu_testing.message_fields import field_value, random_field_values
from pusupu_testing.refusals import nothing_written, refused
from pusupu_testing.scenarios import IDEAL_LOAD_CELL, TINY, TINY_STEPS, write_scenario


def scenario(tmp_path, name="tiny", settle_s=0.05, **changes) -> Path:
    return write_scenario(tmp_path, name, settle_s=settle_s, **changes)


def run_main(*args) -> int:
    """``pusupu run --no-progress ARGS...`` in this process: for what is refused before
    anything starts (a process costs seconds of start-up)."""
    return cli.main(["run", "--no-progress", *map(str, args)])


# --------------------------------------------------------------------------- equivalence + counts

@pytest.mark.slow
def test_graph_equals_in_process_and_counts_match(tmp_path, ros_env):
    out = tmp_path / "run"
    r = pusupu_run("--scenario", scenario(tmp_path), "--position-controller", "three_loop",
                   "--force-controller", "pi", "--compare-inprocess", "--out", out)
    assert r.returncode == 0, r.stderr[-3000:]
    s = summary_of(out)
    assert s["engine"] == "graph" and s["nodes"] == {n: 0 for n in ("recorder", "planner", "pmac", "dsp", "plant")}
    assert s["ros_domain_id"] == ros_env                # the user's (here: the test's) domain is honoured
    diff = s["max_abs_diff_vs_inprocess"]
    assert diff["steps_graph"] == diff["steps_inprocess"] == TINY_STEPS
    # Lockstep: every node does the engine's arithmetic in the engine's order on the same
    # float64 values (CDR carries them bit for bit), so the graph is bit-exact; 1e-12 only
    # leaves room for a harmless reordering, far below any physical signal (um, mN).
    for k in ("encoder_position_m", "branch_force_N", "load_cell_N", "speed_command_rad_s", "torque_command_Nm",
              "pose_position_m", "pose_quaternion", "slider_reference_m", "branch_force_reference_N"):
        assert diff[k] is not None and diff[k] <= 1e-12, (k, diff[k])
    # counts: every topic, published (nodes' own counters) == recorded (bag), data topics = steps,
    # controller internals every state_every_n_steps-th step (graph.yaml's default)
    every = graph_defaults()["state_every_n_steps"]
    state_steps = list(range(0, TINY_STEPS, every))
    assert set(s["topics"]) == set(ls.TOPIC_TYPES)
    for topic, c in s["topics"].items():
        assert c["published"] == c["recorded"], (topic, c)
        if topic in (ls.TOPIC_PMAC_STATE, ls.TOPIC_DSP_STATE):
            assert c["recorded"] == len(state_steps), (topic, c)
        elif topic == ls.TOPIC_CLOCK:       # every clock_every_n_steps-th step (10) and the last one
            assert c["recorded"] == len(set(range(0, TINY_STEPS, 10)) | {TINY_STEPS - 1}), (topic, c)
        elif topic != ls.TOPIC_DIAGNOSTICS:
            assert c["recorded"] == TINY_STEPS, (topic, c)
    states = bag.read_bag(out / "bag", [ls.TOPIC_PMAC_STATE, ls.TOPIC_DSP_STATE])
    for topic in (ls.TOPIC_PMAC_STATE, ls.TOPIC_DSP_STATE):
        assert [m.step for _, m in states[topic]] == state_steps, topic
    # recorded counted independently by mcap's summary (the recorder's statuses included there)
    ind = independent_counts(out / "bag")
    for topic in ls.BLOCK_TOPICS:
        assert ind[topic] == s["topics"][topic]["recorded"]
    # the record topic is not in the bag: it only carries the others
    assert ls.TOPIC_RECORD not in ind
    # lockstep: its own timing keys (the plant waits: nothing is late, there is no schedule)
    t = s["timing"]
    assert set(t) == set(ls.TIMING_KEYS_LOCKSTEP) | {"mode", "steps_with_pmac_command", "steps_with_dsp_command"}
    assert t["mode"] == "lockstep" and t["ticks"] == TINY_STEPS
    assert 0 < t["round_trip_median_us"] <= t["round_trip_p99_us"] <= t["round_trip_max_us"]
    assert ind[ls.TOPIC_DIAGNOSTICS] >= s["topics"][ls.TOPIC_DIAGNOSTICS]["recorded"] >= 8
    meta = bag.read_metadata(out / "bag")
    assert meta["relative_file_paths"] == ["bag_0.mcap"]
    assert {"summary.json", "params.yaml", "position_errors.png", "branch_forces.png"} <= {p.name for p in out.iterdir()}
    assert s["position_controller"] == "three_loop" and s["steps"] == {"planned": TINY_STEPS, "in_bag": TINY_STEPS}
    # CPU per step, per process and the nodes' sum, from the CPU seconds over the steps run
    cpu, per_step = s["cpu_s_during_run"], s["cpu_us_per_step"]
    assert set(per_step) == set(cpu) | {"nodes"} and set(NODES) <= set(cpu)
    for name, c in cpu.items():
        assert per_step[name] == pytest.approx(c / TINY_STEPS * 1e6, abs=0.05), name
    assert per_step["nodes"] == pytest.approx(sum(cpu[n] for n in NODES) / TINY_STEPS * 1e6, abs=0.05)
    assert per_step["nodes"] > 0


def test_bad_input_refused_before_anything_starts(tmp_path, runs_root, capsys):
    bad = tmp_path / "bad.yaml"
    bad.write_text(yaml.safe_dump(dict(TINY, no_such_key=1)))
    out = tmp_path / "never"
    refused(capsys, run_main("--scenario", bad, "--out", out), "no_such_key")
    refused(capsys, run_main("--scenario", scenario(tmp_path), "--set", "nosuchnode.x=1", "--out", out), "NODE.PARAM")
    refused(capsys, run_main("--scenario", scenario(tmp_path), "--chain-priority", "100", "--out", out),
            "--chain-priority", "99")
    nothing_written(runs_root, out)


# --------------------------------------------------------------------------- inspection

@pytest.mark.slow
def test_inspect_running_graph_and_change_parameters(tmp_path, graph, procs):
    from rcl_interfaces.msg import ParameterType
    from rclpy.parameter import Parameter
    from rclpy.parameter_client import AsyncParameterClient

    # noise-free scenario, long enough to inspect while it runs
    out = tmp_path / "run"
    p = start_run(procs, "--scenario", scenario(tmp_path, settle_s=LIVE_SETTLE_S, load_cell=IDEAL_LOAD_CELL),
                  "--out", out)
    graph.wait(lambda: graph.clock_ns > 50_000_000, 120, "the plant to run", p)
    # held while the test acts on it, however fast the run goes and however slowly this
    # machine lets the test go (the change below once landed after the run's last step)
    assert graph.trigger("pause")[0]
    held = graph.held_step(p)
    assert held < LIVE_STEPS - 1000

    names = set(graph.lc.node_names())
    assert {"/planner", "/pmac", "/dsp", "/plant", "/recorder"} <= names
    for n in ("planner", "pmac", "dsp", "plant", "recorder"):
        assert graph.lc.get_state(n) == "active"
    # lockstep: the critical chain at normal scheduling by default, like the rest
    # (graph.yaml lockstep_chain_priority: under SCHED_FIFO it left other programs no CPU)
    kids = children_of(p.pid)
    chain_policy = os.SCHED_OTHER
    for n in gp.CHAIN_NODES:
        tids = [int(t) for t in os.listdir(f"/proc/{kids[n]}/task")]
        assert {os.sched_getscheduler(t) for t in tids} == {chain_policy}, n
    assert {os.sched_getscheduler(kids[n]) for n in ("planner", "recorder")} == {os.SCHED_OTHER}
    types = dict(graph.node.get_topic_names_and_types())
    for topic, tname in ls.TOPIC_TYPES.items():
        assert types.get(topic) == [tname], topic
    for topic, (pub, subs) in ls.GRAPH.items():
        assert [i.node_name for i in graph.node.get_publishers_info_by_topic(topic)] == [pub]
        assert set(subs) <= {i.node_name for i in graph.node.get_subscriptions_info_by_topic(topic)}
    # the record blocks: one reader (the recorder), a writer per node that publishes per-step topics
    assert ({i.node_name for i in graph.node.get_publishers_info_by_topic(ls.TOPIC_RECORD)}
            == set(ls.RECORD_PUBLISHERS))
    assert [i.node_name for i in graph.node.get_subscriptions_info_by_topic(ls.TOPIC_RECORD)] == ["recorder"]

    plant = AsyncParameterClient(graph.node, "plant")
    assert plant.wait_for_services(timeout_sec=10)
    listed = graph.call(plant.list_parameters()).result.names
    assert {"scenario_file", "n_steps", "command_timeout_s", "load_cell_noise_std_N", "use_sim_time"} <= set(listed)
    (desc,) = graph.call(plant.describe_parameters(["load_cell_noise_std_N"])).descriptors
    assert desc.type == ParameterType.PARAMETER_DOUBLE and "noise" in desc.description and not desc.read_only
    assert desc.floating_point_range[0].to_value == 1000.0
    (rate_desc,) = graph.call(plant.describe_parameters(["control_rate_hz"])).descriptors
    assert rate_desc.read_only
    # read-only: refused with a reason
    (res,) = graph.call(plant.set_parameters([Parameter("control_rate_hz", value=500.0)])).results
    assert not res.successful and res.reason
    pmac = AsyncParameterClient(graph.node, "pmac")
    assert pmac.wait_for_services(timeout_sec=10)
    (res,) = graph.call(pmac.set_parameters([Parameter("controller", value="three_loop")])).results
    assert not res.successful and res.reason
    # out of range: refused with a reason
    (res,) = graph.call(plant.set_parameters([Parameter("load_cell_noise_std_N", value=5000.0)])).results
    assert not res.successful and res.reason
    # takes effect: load-cell noise from the next step on (the plant holds at step
    # `held`: the measurement of that step went out before the change)
    asked_at_ns = held * 1_000_000
    (res,) = graph.call(plant.set_parameters([Parameter("load_cell_noise_std_N", value=5.0)])).results
    assert res.successful, res.reason
    (val,) = graph.call(plant.get_parameters(["load_cell_noise_std_N"])).values
    assert val.double_value == 5.0

    # ERRORs on /diagnostics from nodes not of this run (one even named like ours) do not
    # end it: the orchestrator listens to its own nodes only
    from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
    pub = graph.node.create_publisher(DiagnosticArray, ls.TOPIC_DIAGNOSTICS, ls.DIAGNOSTICS_QOS)
    graph.wait(lambda: pub.get_subscription_count() >= 2, 60, "the orchestrator and recorder to match", p)
    for hw in ("/foreign_driver", "/plant"):
        pub.publish(DiagnosticArray(status=[DiagnosticStatus(level=DiagnosticStatus.ERROR, name=f"{hw}: x",
                                                             message="foreign fault", hardware_id=hw)]))

    assert graph.trigger("resume") == (True, "running")
    p.wait(timeout=180)
    assert p.returncode == 3, p.stderr.read()[-3000:]         # complete, its parameters changed
    diag = bag.read_bag(out / "bag", [ls.TOPIC_DIAGNOSTICS])[ls.TOPIC_DIAGNOSTICS]
    assert {"/foreign_driver", "/plant"} <= {st.hardware_id for _, a in diag for st in a.status
                                             if st.message == "foreign fault"}     # they were there
    msgs = bag.read_bag(out / "bag", [ls.TOPIC_JOINT_STATES, ls.TOPIC_LOAD_CELL])
    js = bag.joint_states_to_arrays(msgs[ls.TOPIC_JOINT_STATES])
    cell = bag.wrenches_to_arrays(msgs[ls.TOPIC_LOAD_CELL])
    resid = cell["force_N"][:, 2] - js["effort"][:, 5]
    t_ns = np.round(js["t_s"] * 1e9)
    # without noise the load cell only quantises (steps of 0.0048 N): every sample before
    # the request; the change is where the first larger residual is (with 5 N noise a
    # sample within 0.01 N has a probability of 0.2 %), and after it the noise is 5 N
    before = resid[t_ns <= asked_at_ns]
    assert before.size == held + 1 and np.max(np.abs(before)) <= 0.01
    noisy = np.flatnonzero(np.abs(resid) > 0.01)
    assert noisy.size and t_ns[noisy[0]] > asked_at_ns
    after = resid[noisy[0]:]
    assert after.size >= 1000            # the run was held at least 1000 steps before its end
    # sample std of n samples: 5 N +- 5 sigma, sigma = 5 / sqrt(2 n) (chi distribution)
    tol = 5 * 5.0 / np.sqrt(2 * after.size)
    assert 5.0 - tol < np.std(after) < 5.0 + tol
    # the summary reports the start value and the change with its sim time
    s = summary_of(out)
    assert s["load_cell_noise_std_N"] == 0.0
    (change,) = [c for c in s["parameter_changes"] if c["parameter"] == "load_cell_noise_std_N"]
    assert change["node"] == "plant" and change["to"] == 5.0 and round(change["sim_time_s"] * 1e9) >= asked_at_ns
    assert s["scheduling"] == {n: "normal" for n in gp.CHAIN_NODES}


# the summary's values that are the run's physics (the same bits whatever its pace)
RESULT_KEYS = ("position_error_mm", "branch_force_error_N", "peak_branch_force_N", "peak_branch_force_reference_N",
               "max_peak_branch_force_N", "following_error_level", "steps")


@pytest.mark.slow
def test_rate_paces_and_pause_step_resume_keep_the_results(tmp_path, graph, procs):
    """--rate R: at most R x real time. The orchestrator's ~/pause holds the plant before its
    next step (sim time stands still while wall time goes on), ~/step advances exactly
    step_size steps, ~/resume goes on; the results are those of an unpaced run, bit for bit."""
    from diagnostic_msgs.msg import DiagnosticArray
    from rclpy.parameter import Parameter
    from rclpy.parameter_client import AsyncParameterClient

    ref = tmp_path / "ref"
    r = pusupu_run("--scenario", scenario(tmp_path), "--out", ref)
    assert r.returncode == 0, r.stderr[-3000:]
    rate = 0.05                      # 0.3 s of sim in at least 6 s of wall
    out = tmp_path / "run"
    p = start_run(procs, "--scenario", scenario(tmp_path), "--rate", rate, "--out", out)
    held_statuses = []               # (step, paused) of the plant's statuses, as they come
    graph.node.create_subscription(DiagnosticArray, ls.TOPIC_DIAGNOSTICS, lambda a: held_statuses.extend(
        (int(st.values[[kv.key for kv in st.values].index(ls.KEY_STEP)].value),
         any(kv.key == ls.KEY_PAUSED and kv.value == "true" for kv in st.values))
        for st in a.status if st.hardware_id == "/plant" and any(kv.key == ls.KEY_STEP for kv in st.values)),
        ls.DIAGNOSTICS_QOS)
    graph.clock_ns = -1              # the reference run's /clock is not this one's
    graph.wait(lambda: graph.clock_ns >= 0, 120, "the plant to run", p)
    assert graph.trigger("step") == (False, "not paused: call ~/pause first")
    assert graph.trigger("pause")[0]
    k = graph.held_step(p)
    assert k < TINY_STEPS - 10
    # held: four more periodic statuses (0.25 s of wall apart) all at step k, no /clock beyond it
    n0 = len(held_statuses)
    graph.wait(lambda: len(held_statuses) >= n0 + 4, 60, "four plant statuses while paused", p)
    assert set(held_statuses[n0:]) == {(k, True)}
    assert graph.clock_ns <= k * 1_000_000
    # step: exactly step_size steps, then held again
    orch = AsyncParameterClient(graph.node, "pusupu_orchestrator")
    assert orch.wait_for_services(timeout_sec=30)
    (res,) = graph.call(orch.set_parameters([Parameter("step_size", value=7)])).results
    assert res.successful, res.reason
    ok, msg = graph.trigger("step")
    assert ok and msg.startswith("7 step(s) from paused at step"), msg
    assert graph.held_step(p, other_than=k) == k + 7
    assert graph.trigger("resume") == (True, "running")
    _, err = p.communicate(timeout=180)
    assert p.returncode == 0, err[-3000:]
    s, s_ref = summary_of(out), summary_of(ref)
    assert s["wall_time_s"] >= s["duration_s"] / rate            # paced: never faster than R x real time
    for key in RESULT_KEYS:
        assert s[key] == s_ref[key], key
    topics = [ls.TOPIC_JOINT_STATES, ls.TOPIC_LOAD_CELL, ls.TOPIC_PMAC_COMMAND, ls.TOPIC_DSP_COMMAND]
    got, want = bag.read_bag(out / "bag", topics), bag.read_bag(ref / "bag", topics)
    js, js_ref = (bag.joint_states_to_arrays(m[ls.TOPIC_JOINT_STATES]) for m in (got, want))
    for f in ("position", "velocity", "effort"):
        assert np.array_equal(js[f], js_ref[f]), f
    for topic in (ls.TOPIC_PMAC_COMMAND, ls.TOPIC_DSP_COMMAND):
        assert [list(m.command) for _, m in got[topic]] == [list(m.command) for _, m in want[topic]], topic
    # the bag says where the run was held
    diag = bag.read_bag(out / "bag", [ls.TOPIC_DIAGNOSTICS])[ls.TOPIC_DIAGNOSTICS]
    messages = [st.message for _, a in diag for st in a.status if st.hardware_id == "/plant"]
    assert messages.count(ls.STATUS_PAUSED) == 2 and messages.count(ls.STATUS_RESUMED) == 1


def test_rate_refused_out_of_range_and_in_real_time(tmp_path, runs_root, capsys):
    out = tmp_path / "never"
    for argv, allowed in ((["--rate", "0"], "[0.01, 1000.0]"), (["--rate", "1e308"], "[0.01, 1000.0]"),
                          (["--rate", "nan"], "[0.01, 1000.0]"), (["--rate", "1", "--realtime"], "lockstep")):
        refused(capsys, run_main("--scenario", scenario(tmp_path), *argv, "--out", out), "--rate", allowed)
    nothing_written(runs_root, out)


# --------------------------------------------------------------------------- faults

@pytest.mark.slow
@pytest.mark.parametrize("victim", ["pmac", "plant", "recorder", "planner", "dsp"])
def test_killed_node_is_reported_and_bag_readable(tmp_path, graph, procs, victim):
    out = tmp_path / "run"
    p = start_run(procs, "--scenario", scenario(tmp_path, settle_s=LIVE_SETTLE_S), "--out", out, "--command-timeout", 2.0)
    graph.wait(lambda: graph.clock_ns > 200_000_000, 120, "the plant to pass 0.2 s", p)
    pid = children_of(p.pid)[victim]
    os.kill(pid, signal.SIGKILL)
    killed_at_ns = graph.clock_ns
    _, err = p.communicate(timeout=120)
    assert p.returncode == 1, err[-3000:]
    assert f"node {victim} died (exit code -9)" in err
    s = summary_of(out)
    assert s["fault"]["kind"] == "died" and s["fault"]["node"] == victim
    assert s["nodes"][victim] == -9
    assert all(c is not None for c in s["nodes"].values())          # every child stopped
    # a killed plant's unsent record block (at most record_block_steps = 50 steps;
    # lockstep.RecordBuffer) is lost, so the bag and the fault's sim time may end up to
    # 50 steps before the kill
    lost = 50 if victim == "plant" else 0
    assert s["fault"]["sim_time_s"] * 1e9 >= killed_at_ns - (lost + 1) * 1e6
    # the bag: readable up to the fault (closed properly unless the recorder was the victim)
    contents = bag.read_bag_contents(out / "bag", recover=True)    # a killed recorder: what is intact
    n = len(contents.messages.get(ls.TOPIC_JOINT_STATES, []))
    if victim == "recorder":
        # cut at the last flushed chunk (1 s period): what is intact is the run's first n
        # steps, none missing, and the run did not go on to its end
        stamps = [ls.stamp_ns(m.header.stamp) for _, m in contents.messages.get(ls.TOPIC_JOINT_STATES, [])]
        assert stamps == [k * 1_000_000 for k in range(n)] and n < LIVE_STEPS
    else:
        assert not contents.truncated and bag.has_summary(out / "bag" / "bag_0.mcap")
        assert n * 1e6 >= killed_at_ns - (lost + 1) * 1e6
        assert n < LIVE_STEPS                   # and the run did not go on
    assert s["steps"]["in_bag"] <= n


@pytest.mark.slow
def test_nan_command_rejected_at_plant(tmp_path, ros_env):
    out = tmp_path / "run"
    r = pusupu_run("--scenario", scenario(tmp_path), "--set", "pmac.inject_nan_at_step=100", "--out", out)
    assert r.returncode == 1
    assert "node plant reported an ERROR" in r.stderr and "command rejected at the plant" in r.stderr
    s = summary_of(out)
    assert s["fault"]["node"] == "plant" and s["fault"]["sim_time_s"] == pytest.approx(0.1)
    msgs = bag.read_bag(out / "bag", [ls.TOPIC_PMAC_COMMAND, ls.TOPIC_DIAGNOSTICS, ls.TOPIC_JOINT_STATES])
    cmds = {m.step: list(m.command) for _, m in msgs[ls.TOPIC_PMAC_COMMAND]}
    assert np.isnan(cmds[100][0]) and np.all(np.isfinite(cmds[99]))           # the NaN is recorded
    errors = [st for _, a in msgs[ls.TOPIC_DIAGNOSTICS] for st in a.status
              if st.hardware_id == "/plant" and st.level in (2, b"\x02")]
    assert errors and "pmac speed command" in errors[0].message               # ... and the rejection
    assert len(msgs[ls.TOPIC_JOINT_STATES]) == 101                            # nothing integrated after it


@pytest.mark.slow
def test_sigterm_stops_every_child_and_closes_bag(tmp_path, graph, procs):
    out = tmp_path / "run"
    p = start_run(procs, "--scenario", scenario(tmp_path, settle_s=LIVE_SETTLE_S), "--out", out)
    graph.wait(lambda: graph.clock_ns > 100_000_000, 120, "the plant to run", p)
    kids = children_of(p.pid)
    assert set(kids) == {"recorder", "planner", "pmac", "dsp", "plant"}
    os.kill(p.pid, signal.SIGTERM)
    _, err = p.communicate(timeout=120)
    assert p.returncode == 128 + signal.SIGTERM, err[-2000:]
    for pid in kids.values():
        assert not Path(f"/proc/{pid}").exists() or "Z" in (Path(f"/proc/{pid}/stat").read_text().split()[2])
    assert bag.has_summary(out / "bag" / "bag_0.mcap")
    s = summary_of(out)
    assert s["fault"]["kind"] == "signal" and s["nodes"]["recorder"] == 0


# --------------------------------------------------------------------------- real time

@pytest.mark.slow
def test_realtime_mode_reports_lateness_and_lag_apart(tmp_path, ros_env):
    out = tmp_path / "run"
    # a generous watchdog: this test is about the reporting, on a machine of any load
    r = pusupu_run("--scenario", scenario(tmp_path), "--realtime", "--set", "plant.max_consecutive_late=100000",
                   "--out", out)
    assert r.returncode == 0, r.stderr[-3000:]
    s = summary_of(out)
    t = s["timing"]
    assert t["mode"] == "realtime" and set(ls.TIMING_KEYS_REALTIME) <= set(t)
    assert t["ticks"] == TINY_STEPS and 0 <= t["late_ticks"] <= TINY_STEPS
    assert t["late_pmac"] + t["late_dsp"] >= t["late_ticks"]
    assert t["lateness_median_us"] <= t["lateness_p99_us"] <= t["lateness_max_us"]
    assert 0.0 <= t["lag_s"] <= t["lag_max_s"]
    # every step still has both commands in the bag (late ones too) and the same counts
    assert t["steps_with_pmac_command"] == t["steps_with_dsp_command"] == TINY_STEPS
    assert all(c["published"] == c["recorded"] for c in s["topics"].values())
    # wall-clock stepping: the run takes about its simulated time, not as fast as possible
    assert s["wall_time_s"] >= 0.9 * s["duration_s"]


@pytest.mark.slow
def test_a_status_period_longer_than_the_stall_window_is_no_stall(tmp_path, ros_env):
    """The orchestrator sees the plant's progress in its periodic statuses: with one every
    30 s a 12 s real-time run (wall time about sim time) must still run to its end, not be
    stopped as stuck after command_timeout_s + stall_margin_s = 10 s (it was, at ~10 s)."""
    out = tmp_path / "run"
    r = pusupu_run("--scenario", scenario(tmp_path, settle_s=11.75), "--realtime",
                   "--set", "plant.status_period_s=30", "--set", "plant.max_consecutive_late=100000", "--out", out)
    assert r.returncode == 0, r.stderr[-3000:]
    s = summary_of(out)
    assert s["timing"]["ticks"] == s["steps"]["in_bag"] == 12001 and s["wall_time_s"] > 10.0


@pytest.mark.slow
def test_realtime_watchdog_stops_a_late_controller_with_a_named_fault(tmp_path, ros_env):
    """pmac stalls 0.2 s before its command of step 100: the plant holds its last command
    for each late tick and, after max_consecutive_late of them, stops with a fault that
    names the node, the step, the sim time and how late."""
    out = tmp_path / "run"
    r = pusupu_run("--scenario", scenario(tmp_path), "--realtime", "--set", "pmac.inject_stall_at_step=100",
                   "--set", "plant.max_consecutive_late=5", "--out", out)
    assert r.returncode == 1
    s = summary_of(out)
    f = s["fault"]
    assert f["node"] == "plant" and "watchdog: 5 consecutive late commands from" in f["message"], f
    assert "at step" in f["message"] and "sim time" in f["message"] and "behind" in f["message"]
    # ... and what to do about it: priority, fewer observers, or lockstep (paced to watch)
    for advice in ("--chain-priority", "observers", "lockstep", "--rate 1.0"):
        assert advice in f["message"], advice
    t = s["timing"]
    assert t["max_consecutive_late"] == 5 and t["late_ticks"] >= 5
    # the bag is complete up to the fault, and nothing was integrated after it
    assert s["steps"]["in_bag"] <= t["ticks"] < TINY_STEPS


# --------------------------------------------------------------------------- CPU fast paths (no graph)

def test_cdr_templates_give_rclpy_bytes_and_read_them_back():
    """The nodes publish lockstep topics as bytes patched into a serialized template and
    read their inputs in place (lockstep.CdrTemplate): what rclpy deserializes from those
    bytes must be the numbers put in, bit for bit, and a message of another layout must
    be refused by the fast reader (decode gives None; the nodes then raise LayoutError)."""
    import random
    from rclpy.serialization import deserialize_message, serialize_message
    rnd = random.Random(7)
    cases = {
        ls.TOPIC_JOINT_STATES: [*ls.STAMP_FIELDS, "position", "velocity", "effort"],
        ls.TOPIC_SLIDER_REFERENCE: [*ls.STAMP_FIELDS, "position", "velocity"],
        ls.TOPIC_LOAD_CELL: [*ls.STAMP_FIELDS, "wrench.force.z"],
        ls.TOPIC_FORCE_SETPOINT: [*ls.STAMP_FIELDS, "step", "method", "branch_force", "generalized_force"],
        ls.TOPIC_PMAC_COMMAND: [*ls.STAMP_FIELDS, "step", "mode", "command"],
        ls.TOPIC_DSP_COMMAND: [*ls.STAMP_FIELDS, "step", "mode", "command"],
        ls.TOPIC_PMAC_STATE: [*ls.STAMP_FIELDS, "step", "reference", "measured", "error", "output", "saturated"],
    }
    for topic, fields in cases.items():
        template = ls.layout_of(topic, controller="imc")
        tpl = ls.CdrTemplate(template, fields)
        for _ in range(20):
            values = random_field_values(template, fields, rnd)
            data = tpl.encode(*values)
            msg = deserialize_message(data, type(template))
            for f, v in zip(fields, values):
                cur = field_value(msg, f)
                assert (list(cur) if isinstance(v, list) else cur) == v, (topic, f)
            assert [list(x) if isinstance(x, tuple) else x for x in tpl.decode(serialize_message(msg))] == values
        other = ls.layout_of(topic, controller="imc")
        if hasattr(other, "header"):
            other.header.frame_id = "another_frame"
            assert tpl.decode(serialize_message(other)) is None, topic


def test_every_subscriber_fast_path_accepts_its_publishers_bytes():
    """The graph contract (lockstep.TOPICS): for every topic with a fast layout, the bytes
    its publisher's template produces are what rclpy serializes, and every reader's
    template (the same table row) reads them back by field name; a message of another
    layout is refused loudly (LayoutError), never decoded by a silent slow path."""
    import random
    from rclpy.serialization import deserialize_message, serialize_message
    rnd = random.Random(11)
    checked = 0
    for t in ls.TOPICS:
        if not t.fields:
            continue
        template = ls.layout_of(t.name, controller="imc")
        writer, reader = ls.template_of(t.name, controller="imc"), ls.template_of(t.name, controller="imc")
        values = random_field_values(template, writer.fields, rnd, bound=1e3, random_bools=False)
        data = writer.encode(*values)
        msg = deserialize_message(data, type(template))
        got = ls.decode_strict(reader, t.name, data)
        # rclpy's own serialization of what it read is accepted by the fast path too
        assert ls.decode_strict(reader, t.name, bytes(serialize_message(msg))) == got, t.name
        for f, v in zip(writer.fields, values):
            named = getattr(got, f.replace(".", "_"))
            assert (list(named) if isinstance(v, list) else named) == v, (t.name, f)
        checked += 1
        if hasattr(template, "header"):                    # a layout change fails loudly
            template.header.frame_id = template.header.frame_id + "_changed"
            with pytest.raises(ls.LayoutError, match=t.name):
                ls.decode_strict(reader, t.name, bytes(serialize_message(template)))
    assert checked == 10
    # every in-loop subscriber is a node of the graph and every fast-path reader reads a
    # topic of the table (the controllers' inputs, the plant's commands)
    from pusupu_force_ctrl.dsp_node import DspNode
    from pusupu_position_ctrl.pmac_node import PmacNode
    for cls in (PmacNode, DspNode):
        for topic in (cls.measurement_topic, cls.setpoint_topic):
            assert cls.__module__.split(".")[-1].split("_")[0] in ls.TOPIC[topic].subscribers, topic


def test_record_block_codec_is_rclpy_serialization():
    """The record blocks (what the recorder gets instead of one delivery per message): the
    hand encoder gives rclpy's bytes, the decoder gives every message back byte for byte."""
    from pusupu_msgs.msg import RecordBlock
    from rclpy.serialization import deserialize_message, serialize_message
    msgs = [(ls.TOPIC_JOINT_STATES, 5_000_000, bytes(range(7))), (ls.TOPIC_CLOCK, 5_000_000, b"\x01" * 12),
            (ls.TOPIC_JOINT_STATES, 6_000_000, b"xyz"), (ls.TOPIC_PLATFORM_POSE, 7_000_000, b"")]
    topics = [ls.TOPIC_JOINT_STATES, ls.TOPIC_CLOCK, ls.TOPIC_PLATFORM_POSE]
    index = [topics.index(t) for t, _, _ in msgs]
    for node in ("plant", "pmac", "dsp", "planner", "p", "pm"):       # every alignment of what follows
        for n in range(len(msgs) + 1):
            data = ls.encode_record_block(node, topics, index[:n], [m[1] for m in msgs[:n]],
                                          [len(m[2]) for m in msgs[:n]], b"".join(m[2] for m in msgs[:n]))
            ref = RecordBlock(node=node, topics=topics, topic_index=index[:n], log_time_ns=[m[1] for m in msgs[:n]],
                              size=[len(m[2]) for m in msgs[:n]], data=list(b"".join(m[2] for m in msgs[:n])))
            theirs = bytes(serialize_message(ref))
            # the same message; rclpy's bytes may end in its size estimate's padding (an
            # empty array padded as if aligned), which the decoder ignores
            assert len(theirs) - 8 <= len(data) <= len(theirs), (node, n)
            assert deserialize_message(data, RecordBlock) == ref
            assert ls.decode_record_block(data) == (node, msgs[:n])
            assert ls.decode_record_block(theirs) == (node, msgs[:n])


def test_readme_topic_table_is_the_contract():
    readme = (Path(__file__).resolve().parents[1] / "docs" / "reference" / "topics.md").read_text(encoding="utf-8")
    assert contract.topics_markdown() in readme


@pytest.mark.slow
def test_fatal_following_error_stops_graph_and_engine_alike(tmp_path, ros_env):
    """Rotors far too heavy for their drives (1 kg m^2 on axes 1-5) under a 30 mm heave
    drive the following error past the fatal limit: pmac stops as a PMAC aborts a motion,
    in the graph and in the engine. (A move beyond the drives' own speed or acceleration
    is refused before the run.)"""
    heave = {"type": "waypoints", "times_s": [0.0, 0.5],
             "poses": [[0.0, 0.0, 0.30, 0.0, 0.0, 0.0], [0.0, 0.0, 0.33, 0.0, 0.0, 0.0]]}
    heavy = {"inertia_changes": [{"axis": a, "time_s": 0.0, "inertia_kg_m2": 1.0} for a in range(1, 6)]}
    path = scenario(tmp_path, name="heavy", settle_s=0.1, trajectory=heave, disturbances=heavy)
    from pusupu_sim.engine import run_in_process
    from pusupu_scenarios.scenario import load_robot_scenario
    rec = run_in_process(load_robot_scenario(str(path)), "imc", "fofpid")
    fault = rec.meta["fault"]
    assert fault is not None and fault["node"] == "pmac" and "fatal limit" in fault["reason"]
    out = tmp_path / "run"
    r = pusupu_run("--scenario", path, "--out", out)
    assert r.returncode == 1 and "pmac" in r.stderr and "following error" in r.stderr
    s = summary_of(out)
    assert s["fault"]["node"] == "pmac"
    msgs = bag.read_bag(out / "bag", [ls.TOPIC_PMAC_COMMAND, ls.TOPIC_DIAGNOSTICS])
    errors = [st.message for _, a in msgs[ls.TOPIC_DIAGNOSTICS] for st in a.status
              if st.hardware_id == "/pmac" and st.level in (2, b"\x02")]
    assert errors and errors[0] == fault["reason"]           # the same reason, recorded
    # the last command the graph sent is the one for the step before the engine's fault
    assert max(m.step for _, m in msgs[ls.TOPIC_PMAC_COMMAND]) == fault["step"] - 1


@pytest.mark.slow
def test_internal_force_limit_stops_the_plant(tmp_path, ros_env):
    """A branch force beyond the plant's internal-force limit (set low here, 200 N: the
    tiny scenario's forces cross it within a few steps) stops the drives; the measurement
    that broke the limit is the last one recorded, the reason is on /diagnostics and the
    run exits 1."""
    out = tmp_path / "run"
    r = pusupu_run("--scenario", scenario(tmp_path), "--set", "plant.branch_force_limit_N=200.0", "--out", out)
    assert r.returncode == 1 and "internal-force limit 200 N" in r.stderr
    s = summary_of(out)
    assert s["fault"]["node"] == "plant"
    msgs = bag.read_bag(out / "bag", [ls.TOPIC_JOINT_STATES, ls.TOPIC_DIAGNOSTICS])
    peaks = [max(abs(f) for f in m.effort) for _, m in msgs[ls.TOPIC_JOINT_STATES]]
    assert peaks[-1] > 200.0 and all(p <= 200.0 for p in peaks[:-1])    # stopped at the first breach
    assert len(peaks) < TINY_STEPS
    errors = [st.message for _, a in msgs[ls.TOPIC_DIAGNOSTICS] for st in a.status
              if st.hardware_id == "/plant" and st.level in (2, b"\x02")]
    assert errors and "internal-force limit" in errors[0]


# --------------------------------------------------------------------------- the orchestrator's own end

def _gone(pid: int) -> bool:
    """Exited (a zombie not yet reaped by its new parent counts as exited)."""
    try:
        return Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0] == "Z"
    except (OSError, IndexError):
        return True


@pytest.mark.slow
@pytest.mark.parametrize("sig", [signal.SIGKILL, signal.SIGHUP])
def test_children_end_with_the_orchestrator(tmp_path, graph, procs, sig):
    """Whatever ends ``pusupu run`` (SIGKILL: no handler runs; SIGHUP: a closed terminal),
    its five nodes end too, within a bounded time, and the recorder closes its bag."""
    out = tmp_path / "run"
    p = start_run(procs, "--scenario", scenario(tmp_path, settle_s=LIVE_SETTLE_S), "--out", out)
    graph.wait(lambda: graph.clock_ns > 100_000_000, 120, "the plant to run", p)
    kids = children_of(p.pid)
    assert set(kids) == {"recorder", "planner", "pmac", "dsp", "plant"}
    os.kill(p.pid, sig)
    _, err = p.communicate(timeout=120)
    deadline = time.monotonic() + 60
    try:
        while not all(_gone(pid) for pid in kids.values()):
            assert time.monotonic() < deadline, {n: pid for n, pid in kids.items() if not _gone(pid)}
            time.sleep(0.1)
    finally:                 # no orphans left behind by a failing test either (by pid)
        for pid in kids.values():
            if not _gone(pid):
                os.kill(pid, signal.SIGKILL)
    assert bag.has_summary(out / "bag" / "bag_0.mcap")          # closed on the way out, not cut
    contents = bag.read_bag_contents(out / "bag")
    assert not contents.truncated and contents.counts().get(ls.TOPIC_JOINT_STATES, 0) > 100
    if sig == signal.SIGKILL:
        assert p.returncode == -signal.SIGKILL
        from pusupu_bringup.supervisor import claim_run_domain
        claim_run_domain().release()          # the next run may have the domain (the lock died with it)
    else:
        assert p.returncode == 128 + signal.SIGHUP, err[-2000:]
        s = summary_of(out)
        assert s["fault"]["kind"] == "signal" and "SIGHUP" in s["fault"]["message"]
        assert s["nodes"]["recorder"] == 0


def test_environment_checked_before_the_run_folder(tmp_path, ros_env, runs_root, monkeypatch, capsys):
    """A bad ROS_DOMAIN_ID, and a domain another pusupu run holds: exit 2, no folder."""
    from pusupu_bringup.supervisor import claim_run_domain
    out = tmp_path / "never"
    monkeypatch.setenv("ROS_DOMAIN_ID", "abc")
    refused(capsys, run_main("--scenario", scenario(tmp_path), "--out", out), "ROS_DOMAIN_ID")
    nothing_written(runs_root, out)
    monkeypatch.setenv("ROS_DOMAIN_ID", str(ros_env))
    held = claim_run_domain()                 # as another pusupu run on this domain holds it (a flock)
    try:
        code = run_main("--scenario", scenario(tmp_path), "--out", out)
    finally:
        held.release()
    refused(capsys, code, "another pusupu run")
    nothing_written(runs_root, out)


@pytest.mark.slow
def test_nodes_of_our_names_on_the_domain_refused(tmp_path, spawn):
    """A node named like one of ours already on the domain (an orphan of an old run,
    another graph): refused with the name, exit 2, nothing started or written."""
    from pusupu_bringup.supervisor import LifecycleClient
    imposter = spawn([sys.executable, "-m", "pusupu_testing.talker",
                      "--ros-args", "-r", "__node:=pmac"])
    lc = LifecycleClient(int(os.environ["ROS_DOMAIN_ID"]), node_name="probe_test")
    try:
        end = time.monotonic() + 120
        while "/pmac" not in lc.node_names():
            assert imposter.poll() is None and time.monotonic() < end, "the imposter did not come up"
            lc.executor.spin_once(timeout_sec=0.05)
    finally:
        lc.close()
    out = tmp_path / "never"
    r = pusupu_run("--scenario", scenario(tmp_path), "--out", out, timeout=120)
    assert r.returncode == 2 and "nodes named pmac" in r.stderr and "Traceback" not in r.stderr
    assert not out.exists()


@pytest.mark.slow
def test_stalled_planner_is_named(tmp_path, graph, procs):
    """The planner stops (SIGSTOP) mid-run: the plant's watchdog sees no pmac and dsp
    command; the fault names the planner that held the lockstep up."""
    out = tmp_path / "run"
    p = start_run(procs, "--scenario", scenario(tmp_path, settle_s=LIVE_SETTLE_S), "--out", out, "--command-timeout", 2.0)
    graph.wait(lambda: graph.clock_ns > 200_000_000, 120, "the plant to pass 0.2 s", p)
    os.kill(children_of(p.pid)["planner"], signal.SIGSTOP)
    _, err = p.communicate(timeout=120)
    assert p.returncode == 1, err[-3000:]
    s = summary_of(out)
    assert s["fault"]["node"] == "plant" and "command timeout" in s["fault"]["message"]
    assert s["fault"]["stalled_node"] == "planner" and "node planner is stopped" in err
    assert all(c is not None for c in s["nodes"].values())          # the stopped one too


# --------------------------------------------------------------------------- the results stage

@pytest.fixture(scope="module")
def finished_run(tmp_path_factory):
    """One complete graph run (scenario file, run folder), for the results-stage tests."""
    from pusupu_bringup.supervisor import reserve_domain_id
    d = tmp_path_factory.mktemp("finished")
    lease = reserve_domain_id(respect_env=False)
    try:
        env = dict(os.environ, ROS_DOMAIN_ID=str(lease.domain_id), ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST")
        path = scenario(d)
        r = subprocess.run(run_cmd("--scenario", path, "--out", d / "run"), capture_output=True, text=True,
                           timeout=240, env=env)
    finally:
        lease.release()
    assert r.returncode == 0, r.stderr[-3000:]
    return path, d / "run"


def results_stage(finished_run, tmp_path):
    """A GraphRun whose nodes have stopped: its bag (a copy of a finished run's), before finish()."""
    import shutil
    from pusupu_bringup.orchestrator import NODES, GraphRun
    path, src = finished_run
    run = GraphRun(str(path), progress=False)
    run.run_dir = tmp_path / "run"
    shutil.copytree(src / "bag", run.run_dir / "bag")
    (run.run_dir / "logs").mkdir()
    run.exit_codes = {n: 0 for n in NODES}
    run.wall_s = 1.0
    return run


def _disk_full(*args, **kwargs):
    import errno
    raise OSError(errno.ENOSPC, "No space left on device")


@pytest.mark.slow
@pytest.mark.parametrize("where", ["figures", "summary", "everywhere"])
def test_full_disk_while_results_are_written(finished_run, tmp_path, monkeypatch, where):
    """ENOSPC at a write of the results stage (injected at the write itself: the stage
    is the unit) ends with a summary naming it, or, when not even that can be written,
    with the fault kept for stderr; never an OSError out of finish()."""
    from pusupu_bringup import orchestrator
    from pusupu_analysis import results
    run = results_stage(finished_run, tmp_path)
    real_write = orchestrator.write_summary
    calls = []

    def write_summary(run_dir, summary, *a, **kw):
        calls.append(summary)
        if where == "everywhere" or (where == "summary" and len(calls) == 1):
            _disk_full()
        return real_write(run_dir, summary, *a, **kw)

    monkeypatch.setattr(orchestrator, "write_summary", write_summary)
    if where in ("figures", "everywhere"):
        monkeypatch.setattr(results, "write_robot_figures", _disk_full)
    summary = run.finish()
    assert "disk is full" in run.fault["message"] and "No space left" in run.fault["message"]
    if where == "everywhere":
        assert summary is None and not (run.run_dir / "summary.json").exists()
        assert "summary.json not written either" in run.fault["message"]
    else:
        on_disk = json.loads((run.run_dir / "summary.json").read_text())
        assert on_disk["fault"] == summary["fault"] and "disk is full" in on_disk["fault"]["message"]
        assert on_disk["nodes"] == {n: 0 for n in on_disk["nodes"]}
        if where == "figures":
            assert "figures" not in on_disk
        else:                # written whole before the summary failed: kept and listed
            assert on_disk["figures"] and all((run.run_dir / f).stat().st_size > 1000 for f in on_disk["figures"])


@pytest.mark.slow
def test_a_full_filesystem_leaves_nothing_truncated(finished_run, tmp_path):
    """The results stage on a real full filesystem (a tmpfs the bag fits on, then filled):
    no empty or partial figure or summary.json is left (each goes to a temporary name and
    is renamed when whole), and the fault names every file that was not written."""
    from pusupu_testing.small_fs import fill, leftovers, tmpfs
    bag_bytes = sum(p.stat().st_size for p in (finished_run[1] / "bag").rglob("*") if p.is_file())
    with tmpfs(tmp_path / "disk", bag_bytes + (4 << 20)) as disk:
        run = results_stage(finished_run, disk)
        fill(disk)
        assert run.finish() is None                      # not even the summary fits
        message = run.fault["message"]
        assert "disk is full" in message and "summary.json not written either" in message
        for name in ("position_errors.png", "branch_forces.png", "branch_force_errors.png", "summary.json"):
            assert str(run.run_dir / name) in message, (name, message)
        assert leftovers(disk) == []
        assert not any(p.suffix in (".png", ".json") for p in run.run_dir.iterdir())


@pytest.mark.slow
def test_figures_that_do_not_fit_are_named_and_those_that_do_kept(finished_run, tmp_path):
    """A file-size limit (RLIMIT_FSIZE, in this process for the results stage only)
    between the smallest figure's size and the others': the smallest is written and
    listed in ``figures``, the others are absent and named in ``files_not_written`` and
    in the fault, and the summary is whole."""
    import resource
    src = finished_run[1]
    sizes = sorted((p.stat().st_size, p.name) for p in src.glob("*.png"))      # the same bag, the same figures
    assert len(sizes) == 3 and sizes[0][0] + 1 < sizes[1][0], sizes
    limit = sizes[0][0] + 1
    assert (src / "summary.json").stat().st_size * 2 < limit          # room for the summary
    run = results_stage(finished_run, tmp_path)
    old_limit, old_handler = resource.getrlimit(resource.RLIMIT_FSIZE), signal.signal(signal.SIGXFSZ, signal.SIG_IGN)
    resource.setrlimit(resource.RLIMIT_FSIZE, (limit, old_limit[1]))
    try:
        summary = run.finish()
    finally:
        resource.setrlimit(resource.RLIMIT_FSIZE, old_limit)
        signal.signal(signal.SIGXFSZ, old_handler)
    on_disk = json.loads((run.run_dir / "summary.json").read_text())
    lost = sorted(name for _, name in sizes[1:])
    assert on_disk == json.loads(json.dumps(summary))
    assert on_disk["figures"] == [sizes[0][1]] and sorted(on_disk["files_not_written"]) == lost
    assert {p.name for p in run.run_dir.glob("*.png")} == {sizes[0][1]}
    assert all(str(run.run_dir / name) in on_disk["fault"]["message"] for name in lost)


@pytest.mark.slow
def test_signal_while_results_are_written(finished_run, tmp_path, monkeypatch):
    """SIGTERM while the figures are drawn (the nodes have stopped): a summary that says
    so, the signal's exit code, and the handlers as they were."""
    from pusupu_analysis import results
    run = results_stage(finished_run, tmp_path)
    before = signal.getsignal(signal.SIGTERM)

    def figures(*args, **kwargs):
        os.kill(os.getpid(), signal.SIGTERM)
        time.sleep(30)                       # the handler raises out of this sleep
        raise AssertionError("SIGTERM did not stop the results stage")

    monkeypatch.setattr(results, "write_robot_figures", figures)
    summary = run.finish()
    assert run.finish_code == 128 + signal.SIGTERM
    on_disk = json.loads((run.run_dir / "summary.json").read_text())
    assert on_disk["fault"]["kind"] == "signal" and "SIGTERM" in on_disk["fault"]["message"]
    assert "after the nodes had stopped" in summary["fault"]["message"]
    assert signal.getsignal(signal.SIGTERM) == before
