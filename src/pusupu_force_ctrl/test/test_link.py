"""The PMAC -> DSP setpoint link (role.SetpointLink, scenario_spec.link_params)."""

import numpy as np
import pytest

from pusupu_common.validation import InputError
from pusupu_force_ctrl import make_force_controller
from pusupu_common.timebase import control_period_s
from pusupu_force_ctrl.role import DspRole, LinkParams, SetpointLink, delay_periods_of, link_of
from pusupu_force_ctrl.scenario_spec import link_params

DT = 0.001


def expected(ref, delay, hold):
    """Independent formula: tick k uses the setpoint of tick hold * floor((k - delay) / hold),
    the first setpoint before anything has arrived."""
    k = np.arange(len(ref))
    src = np.where(k >= delay, (np.maximum(k - delay, 0) // hold) * hold, 0)
    return ref[src]


@pytest.mark.parametrize("delay, hold", [(0, 1), (1, 1), (3, 1), (0, 4), (2, 4), (5, 3)])
def test_link_delays_and_holds_the_setpoint(delay, hold):
    ref = np.random.default_rng(1).normal(size=40) * 100.0 + 200.0
    link = SetpointLink(LinkParams(delay, hold))
    out = np.array([link.pass_setpoint(float(r)) for r in ref])
    assert np.array_equal(out, expected(ref, delay, hold))


def test_dsp_role_feeds_the_controller_the_delayed_setpoint():
    ref = np.linspace(100.0, 300.0, 50)
    meas = np.linspace(90.0, 310.0, 50)
    role = DspRole(make_force_controller("pi", DT), True, LinkParams(2, 1))
    direct = make_force_controller("pi", DT)
    delayed = expected(ref, 2, 1)
    for k in range(50):
        assert role.step(float(ref[k]), float(meas[k])) == direct.step(float(delayed[k]), float(meas[k]))
    # no link: the setpoint of the tick itself
    a, b = DspRole(make_force_controller("pi", DT)), make_force_controller("pi", DT)
    assert [a.step(float(r), 0.0) for r in ref] == [b.step(float(r), 0.0) for r in ref]


def test_dsp_role_reports_the_setpoint_it_acted_on():
    """reference_N is the link's output, the controller's input, not the setpoint sent
    for the tick (what /pusupu/dsp/state publishes as reference)."""
    ref = np.linspace(100.0, 300.0, 30)
    for delay, hold in ((0, 1), (2, 1), (1, 3)):
        role = DspRole(make_force_controller("pi", DT), True, LinkParams(delay, hold))
        used = []
        for r in ref:
            role.step(float(r), 150.0)
            used.append(role.reference_N)
        assert np.array_equal(used, expected(ref, delay, hold)), (delay, hold)
        assert delay == 0 or not np.array_equal(used, ref)


def test_shipped_default_and_a_rate():
    """The shipped 1 ms is one period at 1 kHz (the behaviour the shipped results have),
    eight at 8 kHz; the summary's report says what was applied."""
    shipped = link_params(None, "s.yaml", 1000.0, 5000)
    assert (shipped.delay_periods, shipped.hold_periods, shipped.delay_s) == (1, 1, 0.001)
    assert shipped.report(0.001) == {"delay_s": 0.001, "delay_periods": 1, "delay_applied_s": 0.001,
                                     "delay_rounding_s": 0.0, "setpoint_hold_periods": 1}
    assert link_params(None, "s.yaml", 8000.0, 5000).delay_periods == 8
    rated = link_params({"setpoint_rate_hz": 250.0, "delay_s": 0}, "s.yaml", 1000.0, 5000)
    assert (rated.delay_periods, rated.hold_periods) == (0, 4)


@pytest.mark.parametrize("rate_hz, delay_s, periods", [
    (1000.0, 0.001, 1), (8000.0, 0.001, 8), (2259.0, 0.001, 2), (1000.0, 0.0004, 0), (1000.0, 0.0005, 1),
    (1000.0, 0.0015, 2), (500.0, 0.0, 0), (1000.0, 0.003, 3), (1000.0, 0.0029, 3)])
def test_delay_in_seconds_rounds_to_the_nearest_period(rate_hz, delay_s, periods):
    """Nearest whole period, halves up; the report's rounding is applied minus asked."""
    dt = control_period_s(rate_hz)
    assert delay_periods_of(delay_s, dt) == periods
    link = link_params({"delay_s": delay_s}, "s.yaml", rate_hz, 5000)
    assert link == link_of(delay_s, 1, dt) and link.delay_periods == periods
    r = link.report(dt)
    assert r["delay_applied_s"] == periods * dt and r["delay_rounding_s"] == periods * dt - delay_s
    assert abs(r["delay_rounding_s"]) <= dt / 2 + 1e-15


@pytest.mark.parametrize("section, key, allowed", [
    ({"delay_s": -0.001}, "delay_s", "[0.0, 600.0]"),
    ({"delay_s": 601.0}, "delay_s", "[0.0, 600.0]"),
    ({"delay_s": float("nan")}, "delay_s", "finite"),
    ({"delay_s": "soon"}, "delay_s", "finite"),
    ({"delay_s": None}, "delay_s", "finite"),
    ({"delay_s": 5.0}, "delay_s", "less than the run's 5000 control periods"),
    ({"delay_s": 4.9995}, "delay_s", "is 5000 periods"),
    ({"delay_periods": 1}, "delay_periods", "delay_s"),
    ({"setpoint_rate_hz": 300.0}, "setpoint_rate_hz", "divided by a whole number"),
    ({"setpoint_rate_hz": -10.0}, "setpoint_rate_hz", "divided by a whole number"),
    ({"setpoint_rate_hz": float("inf")}, "setpoint_rate_hz", "finite"),
    ({"setpoint_rate_hz": 0.1}, "setpoint_rate_hz", "at least one setpoint"),
    ({"delay": 1}, "delay", "delay_s"),
])
def test_bad_link_refused_naming_file_key_value(section, key, allowed):
    with pytest.raises(InputError) as err:
        link_params(section, "my_scenario.yaml", 1000.0, 5000)
    text = str(err.value)
    assert "my_scenario.yaml" in text and key in text and allowed in text
