"""The controllers' gains as ROS parameters of pmac and dsp:

* a run's ``--set dsp.<controller>.<gain>=...`` reaches the node, ``params.yaml`` and the
  summary's ``gains``, and ``--compare-inprocess`` runs the engine with the same gains
  (0 difference); ``pusupu simulate --set`` takes the same entries;
* while running, the dsp node applies a change of a retunable gain of its controller
  (bumplessly, ForceController.retune) and refuses the others with a reason.
"""
from __future__ import annotations

import json

import pytest
from rclpy.parameter import Parameter

from pusupu import cli
from pusupu_common.config import read_yaml
from pusupu_testing.refusals import nothing_written, refused
from pusupu_testing.graph_runs import pusupu_run, summary_of
from pusupu_testing.scenarios import write_scenario as scenario

SETS = ["--set", "dsp.pi.kp_Nm_per_N=0.02", "--set", "dsp.pi.ki_Nm_per_Ns=0.9",
        "--set", "pmac.three_loop.kp_rad_s_per_mm=12.5"]


@pytest.mark.slow
def test_set_gains_reach_run_folder_and_inprocess_engine(tmp_path, ros_env):
    out = tmp_path / "run"
    r = pusupu_run("--scenario", scenario(tmp_path), "--position-controller", "three_loop", "--force-controller", "pi",
                   *SETS, "--compare-inprocess", "--out", out)
    assert r.returncode == 0, r.stderr[-3000:]
    params = read_yaml(out / "params.yaml")
    assert params["dsp"]["ros__parameters"]["pi.kp_Nm_per_N"] == 0.02
    assert params["pmac"]["ros__parameters"]["three_loop.kp_rad_s_per_mm"] == 12.5
    # every gain of the selected controllers written, set or not
    assert params["dsp"]["ros__parameters"]["common.torque_limit_Nm"] > 0
    assert "fofpid.k_p" not in params["dsp"]["ros__parameters"]
    s = summary_of(out)
    g = s["gains"]
    assert g["force"]["controller"] == "pi" and g["force"]["values"]["pi.kp_Nm_per_N"] == 0.02
    assert g["force"]["values"]["pi.ki_Nm_per_Ns"] == 0.9
    assert g["position"] == {"controller": "three_loop", "values": {"three_loop.kp_rad_s_per_mm": 12.5},
                             "speed_limit_rad_s": g["position"]["speed_limit_rad_s"]}
    diff = s["max_abs_diff_vs_inprocess"]
    assert diff["max"] is not None and diff["max"] <= 1e-12, diff       # the engine ran the same gains


def _simulate(*args) -> int:
    """``pusupu simulate ARGS...`` in this process (the CLI's own process: test_every_command)."""
    return cli.main(["simulate", *map(str, args)])


def test_simulate_takes_the_same_sets(tmp_path, runs_root, capsys):
    sc = scenario(tmp_path)
    assert _simulate("--scenario", sc, "--position-controller", "three_loop", "--force-controller", "pi",
                     *SETS, "--out", tmp_path / "a") == 0
    s = json.loads((tmp_path / "a" / "summary.json").read_text())
    assert s["gains"]["force"]["values"]["pi.kp_Nm_per_N"] == 0.02
    assert s["gains"]["position"]["values"] == {"three_loop.kp_rad_s_per_mm": 12.5}
    assert _simulate("--scenario", sc, "--position-controller", "three_loop", "--force-controller", "pi",
                     "--out", tmp_path / "b") == 0
    d = json.loads((tmp_path / "b" / "summary.json").read_text())
    assert d["gains"]["force"]["values"]["pi.kp_Nm_per_N"] != 0.02
    assert d["position_error_mm"]["rms"] != s["position_error_mm"]["rms"]
    capsys.readouterr()
    # refused before anything runs, naming what was wrong
    code = _simulate("--scenario", sc, "--set", "dsp.fofpid.band_rad_s=[100.0, 1.0]", "--out", tmp_path / "c")
    refused(capsys, code, "band")
    code = _simulate("--scenario", sc, "--set", "dsp.fofpid.k_p=-1", "--out", tmp_path / "d")
    refused(capsys, code, "fofpid.k_p")
    nothing_written(runs_root, tmp_path / "c", tmp_path / "d")


@pytest.mark.parametrize("controller", ["pi", "fofpid"])
def test_dsp_applies_retunable_gains_and_refuses_the_others(rclpy_context, controller):
    from pusupu_force_ctrl.dsp_node import DspNode
    from pusupu_force_ctrl.dsp_params import SCHEMA, retunable
    n = DspNode(context=rclpy_context, parameter_overrides=[Parameter("controller", value=controller)])
    try:
        n.build(1e-3)
        ctrl = n.role.controller
        for _ in range(100):
            ctrl.step(300.0, 290.0)
        name = retunable(controller)[-1]                       # the integral gain
        new = 2.0 * SCHEMA.default(name)
        (res,) = n.set_parameters([Parameter(name, value=new)])
        assert res.successful, res.reason
        assert getattr(ctrl, name.partition(".")[2]) == new and n.role.controller is ctrl   # applied, same state
        # a filter order / the band: read-only, the reason in the description
        fixed = "fofpid.lambda_order" if controller == "fofpid" else "pi.kp_Nm_per_N"
        if controller == "fofpid":
            (res,) = n.set_parameters([Parameter(fixed, value=0.2)])
            assert not res.successful and res.reason
            assert "fixed for a run: a filter order" in n.describe_parameter(fixed).description
            (res,) = n.set_parameters([Parameter("fofpid.k_p", value=0.5)])
            assert not res.successful and "read-only" in res.reason
            assert "could not be taken up" in n.describe_parameter("fofpid.k_p").description
        # a gain of a controller that is not running
        other = "fuzzy_pid.k_i"
        (res,) = n.set_parameters([Parameter(other, value=1.0)])
        assert not res.successful and f"running controller {controller}" in res.reason
        # an integral gain of 0 would drop the integral part
        (res,) = n.set_parameters([Parameter(name, value=0.0)])
        assert not res.successful and "> 0" in res.reason
        assert getattr(ctrl, name.partition(".")[2]) == new
    finally:
        n.destroy_node()
