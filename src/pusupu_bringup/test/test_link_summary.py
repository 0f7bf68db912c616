"""The PMAC -> DSP link's delay in seconds across a run: the scenario's rounding to whole
control periods, the dsp node's parameters (the graph), the in-process engine and the
summary's ``link`` report agree at a rate where the rounding is not 0."""
from __future__ import annotations

from pusupu_bringup import graph_startup as gs
from pusupu_sim.engine import run_in_process
from pusupu_analysis.results import RunContext, link_report
from pusupu_analysis.run_record import robot_summary
from pusupu_scenarios.scenario import load_robot_scenario
from pusupu_force_ctrl.role import link_of

from pusupu_testing.scenarios import write_scenario


def scenario(tmp_path, rate_hz: float):
    # TINY at another rate (the runs here are 10 ms: the link, not the move, is checked)
    return load_robot_scenario(str(write_scenario(tmp_path, f"tiny_{rate_hz:g}", control_rate_hz=rate_hz)))


def test_the_shipped_1_ms_is_rounded_to_whole_periods_and_reported_alike(tmp_path):
    """At 2259 Hz 1 ms is 2.259 periods: 2 are applied (0.885 ms), and the rounding,
    -0.115 ms, is in the summary of the engine's run and in what analyze reads from
    the dsp node's parameters; the node gets the seconds and rounds them the same way."""
    sc = scenario(tmp_path, 2259.0)
    dt = sc.control_period_s
    assert (sc.link.delay_periods, sc.link.delay_s) == (2, 0.001)
    params = gs.node_params(sc, gs.graph_defaults(), None, "imc", "pi", 10, None, False, {})["dsp"]
    assert params["link_delay_s"] == 0.001
    assert link_of(params["link_delay_s"], params["setpoint_hold_periods"], dt) == sc.link
    expected = {"delay_s": 0.001, "delay_periods": 2, "delay_applied_s": 2 * dt,
                "delay_rounding_s": 2 * dt - 0.001, "setpoint_hold_periods": 1}
    rec = run_in_process(sc, "imc", "pi", duration_s=0.01)
    assert robot_summary(rec, sc, "imc", "pi", 0.0)["link"] == expected
    assert -1.2e-4 < expected["delay_rounding_s"] < -1.1e-4
    # a run folder's context: a ScenarioFacts has no link, params.yaml has the dsp's parameters
    assert link_report(RunContext(scenario=None, node_params={"dsp": params}), dt) == expected
    assert link_report(RunContext(), dt) is None


def test_at_8_khz_the_millisecond_is_eight_periods_exactly(tmp_path):
    sc = scenario(tmp_path, 8000.0)
    report = sc.link.report(sc.control_period_s)
    assert report["delay_periods"] == 8 and report["delay_rounding_s"] == 0.0
