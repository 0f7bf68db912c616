"""The Python API on the ROS 2 graph: ``run_graph`` gives what ``simulate`` gives on the same
scenario (the graph is the in-process engine, step for step), and ``LiveGraph``'s handle
answers with the nodes' own words, ends what it started, and stops a run as Ctrl-C does.
Graph runs: marked slow; each test on its own ROS domain (``ros_env``)."""
from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import pytest

import pusupu.api as pusupu
import pusupu_bag as bag
from pusupu_ros import lockstep as ls
from pusupu_common.validation import InputError
from pusupu_testing.scenarios import TINY

SCENARIO = TINY                     # 0.3 s of sim time
PERIOD_NS = round(1e9 / SCENARIO["control_rate_hz"])


@pytest.mark.slow
def test_run_graph_gives_what_simulate_gives(tmp_path, ros_env):
    kw = dict(position_controller="three_loop", force_controller="pi", set={"dsp.pi.kp_Nm_per_N": 0.012},
              name="api_graph")
    graph = pusupu.run_graph(SCENARIO, out=tmp_path / "graph", **kw)
    assert graph.ok and graph.exit_code == 0, graph.problems
    assert graph.run_dir == tmp_path / "graph" and graph.bag == tmp_path / "graph" / "bag"
    assert graph.summary["engine"] == "graph" and graph.summary["scenario"] == "api_graph"
    assert graph.summary["ros_domain_id"] == ros_env
    assert graph.summary["parameters_at_start"]["dsp"]["pi.kp_Nm_per_N"] == 0.012
    assert graph.figures and all(p.is_file() for p in graph.figures)
    inproc = pusupu.simulate(SCENARIO, out=tmp_path / "inproc", **kw)
    assert graph.summary["branch_force_error_N"] == inproc.summary["branch_force_error_N"]
    g, s = graph.load(), inproc.load()
    # the graph's times are step * dt_ns * 1e-9, the planner's are its own: equal to the last bit or so
    np.testing.assert_allclose(g.t_s, s.t_s, rtol=0, atol=1e-15)
    # the bag has no true slider positions or motor torques; it has the pose (/pusupu/platform_pose)
    assert set(g) < set(s) and "pose" in g and g["pose"].shape == s["pose"].shape
    for k in g:
        np.testing.assert_allclose(g[k], s[k], rtol=0, atol=1e-12, err_msg=k)
    assert pusupu.to_dataframe(graph).equals(pusupu.to_dataframe(g))        # a result, as a user passes it


def _alive(pid: int) -> bool:
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except OSError:
        return False
    return state != "Z"


@pytest.mark.slow
def test_live_graph_handle(tmp_path, ros_env):
    out = tmp_path / "live"
    # 6 s of sim time: the calls below happen while it runs (ends when the block is left)
    with pusupu.LiveGraph(dict(SCENARIO, settle_s=5.75), force_controller="pi", out=out) as graph:
        assert graph.run_dir == out and out.is_dir()       # the handle chose the run folder itself
        assert graph.wait_until(0.1) >= 0.1
        assert graph.get_parameter("dsp", "controller") == "pi"
        with pytest.raises(InputError, match="load_cell_noise_std_N"):      # it lists what the node has
            graph.get_parameter("plant", "no_such_parameter")
        refused = graph.set_parameter("plant", "load_cell_noise_std_N", 5000.0)     # beyond its range
        assert not refused and refused.reason and refused.node == "plant"
        refused = graph.set_parameter("pmac", "controller", "three_loop")            # read-only
        assert not refused and "read-only" in refused.reason
        accepted = graph.set_parameter("dsp", "pi.kp_Nm_per_N", 0.02)
        assert accepted and accepted.reason == "" and accepted.sim_time_s >= 0.1
        assert graph.get_parameter("dsp", "pi.kp_Nm_per_N") == 0.02
        assert graph.set_parameter("plant", "command_timeout_s", 7)      # a whole number for a double
        assert graph.get_parameter("plant", "command_timeout_s") == 7.0
        graph_time_ns = round(graph.sim_time_s * 1e9)           # the run's sim time before subscribing
        msg = graph.latest(ls.TOPIC_JOINT_STATES)
        stamp_ns = ls.stamp_ns(msg.header.stamp)
        # stamped with its step's sim time (a whole control period), a step the run had not
        # passed when the subscription was made (the topic is volatile: no older messages)
        assert len(msg.position) == 6 and stamp_ns % PERIOD_NS == 0 and stamp_ns >= graph_time_ns, stamp_ns
        with pytest.raises(InputError, match="topic"):
            graph.latest("/no/such/topic", timeout_s=1.0)
        with pytest.raises(InputError, match="sim_time_s"):
            graph.wait_until(10.0)
        nodes = pusupu.child_processes(graph.proc.pid)
        assert len(nodes) == 5
        orchestrator = graph.proc.pid
        graph.wait_until(0.5)
    # leaving the block stopped the run as Ctrl-C does, and nothing of it is left
    assert not _alive(orchestrator) and not any(_alive(p) for p in nodes)
    result = graph.result()
    assert result.exit_code == 130 and result.fault["kind"] == "signal"
    assert result.run_dir == out and (out / "bag" / "metadata.yaml").is_file()
    assert (out / "logs" / "driver.log").is_file()          # the driver's own output, kept with the run
    changes = {(c["node"], c["parameter"]): c["to"] for c in result.summary["parameter_changes"]}
    assert changes == {("dsp", "pi.kp_Nm_per_N"): 0.02, ("plant", "command_timeout_s"): 7.0}
    # latest() gave the message the plant published at that step, as the bag recorded it
    recorded = {ls.stamp_ns(m.header.stamp): m for _, m in
                bag.read_bag(out / "bag", [ls.TOPIC_JOINT_STATES])[ls.TOPIC_JOINT_STATES]}
    assert list(recorded[stamp_ns].position) == list(msg.position)
    assert list(recorded[stamp_ns].effort) == list(msg.effort)
    with pytest.raises(RuntimeError, match="started already"):
        graph.start()
    assert os.environ["ROS_DOMAIN_ID"] == str(ros_env)


def test_bad_chain_priority_refused_before_anything_starts(tmp_path):
    with pytest.raises(InputError, match=r"--chain-priority.*99"):
        pusupu.LiveGraph(SCENARIO, chain_priority=100, out=tmp_path / "never")
    with pytest.raises(InputError, match=r"--chain-priority"):
        pusupu.run_graph(SCENARIO, chain_priority=-1, out=tmp_path / "never")
    assert not (tmp_path / "never").exists()


@pytest.mark.slow
def test_waiting_past_the_end_raises_run_ended(tmp_path, ros_env):
    with pusupu.LiveGraph(SCENARIO, out=tmp_path / "short") as graph:
        graph.wait()
        with pytest.raises(pusupu.RunEnded, match="exit code 0"):
            graph.get_parameter("plant", "load_cell_noise_std_N", timeout_s=5.0)
        with pytest.raises(pusupu.RunEnded, match="before sim time 0.1 s"):
            graph.wait_until(0.1)
    assert graph.result().ok
