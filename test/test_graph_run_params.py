"""``pusupu run`` runs what it validated, and records what changed while it ran:

* the nodes read the copies in the run folder (scenario and every packaged configuration
  YAML), so editing the user's scenario once the run has started changes nothing (the
  graph still equals the in-process engine on the validated scenario);
* a parameter set at run time is on ``/parameter_events`` in the bag and in the
  summary (from, to, sim time).

Graph runs: marked slow.
"""
from __future__ import annotations

import pytest
import yaml

import pusupu_bag as bag

from pusupu_bringup import graph_params as gp
from pusupu_common.config import read_yaml
from pusupu_testing.graph_runs import pusupu_run, start_run, summary_of
from pusupu_testing.scenarios import write_scenario as scenario


@pytest.mark.slow
def test_run_uses_its_copies_and_records_parameter_changes(tmp_path, graph, procs):
    from rclpy.parameter import Parameter
    from rclpy.parameter_client import AsyncParameterClient

    src = scenario(tmp_path, settle_s=2.75)              # 3 s of sim time: changed while it runs
    validated = read_yaml(src)
    out = tmp_path / "run"
    # normal scheduling (--chain-priority 0): the chain shares the CPU with everything else
    p = start_run(procs, "--scenario", src, "--compare-inprocess", "--chain-priority", 0, "--out", out)
    # params.yaml is written before any node starts: from then on the user's file is
    # edited (another trajectory end, much more noise); the nodes must not see it
    graph.wait(lambda: (out / "params.yaml").exists(), 180, "the run folder's params.yaml", p)
    src.write_text(yaml.safe_dump(dict(validated, load_cell={"noise_std_N": 40.0, "seed": 9},
                                       trajectory=dict(validated["trajectory"], poses=[
                                           [0.0, 0.0, 0.30, 0.0, 0.0, 0.0], [0.02, 0.0, 0.31, 0.0, 0.0, 0.0]]))))

    graph.wait(lambda: graph.clock_ns > 50_000_000, 120, "the plant to run", p)
    plant = AsyncParameterClient(graph.node, "plant")
    assert plant.wait_for_services(timeout_sec=10)
    seen_ns = graph.clock_ns
    (res,) = graph.call(plant.set_parameters([Parameter("command_timeout_s", value=7.5)])).results
    assert res.successful, res.reason

    p.wait(timeout=240)
    assert p.returncode == 3, p.stderr.read()[-3000:]         # complete, its parameters changed
    s = summary_of(out)
    assert s["max_abs_diff_vs_inprocess"]["max"] == 0.0
    # what the nodes read: the copies, as validated
    params = {n: v["ros__parameters"] for n, v in yaml.safe_load((out / "params.yaml").read_text()).items()}
    for node in ("planner", "plant"):
        assert params[node]["scenario_file"] == str(out / "config" / gp.SCENARIO_COPY)
    for node in ("planner", "pmac", "dsp", "plant"):
        assert params[node]["config_dir"] == str(out / "config")
    assert {params[n]["realtime_priority"] for n in gp.CHAIN_NODES} == {0}
    assert s["scheduling"] == {n: "normal" for n in gp.CHAIN_NODES}
    assert read_yaml(out / "config" / gp.SCENARIO_COPY) == validated
    for (pkg, name), installed in gp.package_configs().items():
        assert (out / "config" / pkg / name).read_bytes() == installed.read_bytes()

    # the run-time change: in the bag and in the summary, with the value before
    events = bag.read_bag(out / "bag", [gp.TOPIC_PARAMETER_EVENTS])[gp.TOPIC_PARAMETER_EVENTS]
    assert any(e.node == "/plant" and [c.name for c in e.changed_parameters] == ["command_timeout_s"]
               for _, e in events)
    assert s["parameters_at_start"]["plant"]["command_timeout_s"] == 5.0
    (change,) = [c for c in s["parameter_changes"] if c["parameter"] == "command_timeout_s"]
    assert change["node"] == "plant" and change["from"] == 5.0 and change["to"] == 7.5
    # the summary's sim time is ns rounded to 1 ns in seconds: the same conversion here (the
    # change can land on the very /clock tick seen: 60000000 * 1e-9 is 0.06000000000000001)
    assert round(seen_ns * 1e-9, 9) <= change["sim_time_s"] <= s["duration_s"]


@pytest.mark.slow
def test_following_error_limits_set_reach_the_pmac_node_and_the_engine(tmp_path, ros_env):
    """The following-error limits are pmac parameters: limits set with --set are the ones
    the node checks (a limit of 1 nm stops the tiny move at once), in the graph and in the
    in-process engine given the same parameters alike."""
    from pusupu_scenarios.scenario import load_robot_scenario
    from pusupu_sim.engine import run_in_process
    src = scenario(tmp_path)
    limits = {"following_error.warning_m": 1e-9, "following_error.fatal_m": 1e-9}
    rec = run_in_process(load_robot_scenario(str(src)), "imc", "fofpid", controller_params={"pmac": limits})
    fault = rec.meta["fault"]
    assert fault is not None and fault["node"] == "pmac" and "fatal limit" in fault["reason"]
    out = tmp_path / "run"
    r = pusupu_run("--scenario", src, *[a for k, v in limits.items() for a in ("--set", f"pmac.{k}={v}")],
                   "--out", out)
    assert r.returncode == 1 and "following error" in r.stderr, r.stderr[-3000:]
    s = summary_of(out)
    assert s["fault"]["node"] == "pmac" and fault["reason"] in str(s["fault"]), (s["fault"], fault)
    assert {k: s["parameters_at_start"]["pmac"][k] for k in limits} == limits
    params = yaml.safe_load((out / "params.yaml").read_text())["pmac"]["ros__parameters"]
    assert {k: params[k] for k in limits} == limits
