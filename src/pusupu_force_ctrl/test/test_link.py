"""The PMAC -> DSP setpoint link (role.SetpointLink, scenario_spec.link_params)."""

import numpy as np
import pytest

from pusupu_common.validation import InputError
from pusupu_force_ctrl import make_force_controller
from pusupu_force_ctrl.role import DspRole, LinkParams, SetpointLink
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


def test_shipped_default_and_a_rate():
    assert link_params(None, "s.yaml", 1000.0, 5000) == LinkParams(1, 1)
    assert link_params({"setpoint_rate_hz": 250.0, "delay_periods": 0}, "s.yaml", 1000.0, 5000) == LinkParams(0, 4)


@pytest.mark.parametrize("section, key, allowed", [
    ({"delay_periods": -1}, "delay_periods", "whole number >= 0"),
    ({"delay_periods": 1.5}, "delay_periods", "whole number >= 0"),
    ({"delay_periods": float("nan")}, "delay_periods", "whole number >= 0"),
    ({"delay_periods": 5000}, "delay_periods", "fewer than the run's 5000 control periods"),
    ({"setpoint_rate_hz": 300.0}, "setpoint_rate_hz", "divided by a whole number"),
    ({"setpoint_rate_hz": -10.0}, "setpoint_rate_hz", "divided by a whole number"),
    ({"setpoint_rate_hz": float("inf")}, "setpoint_rate_hz", "finite"),
    ({"setpoint_rate_hz": 0.1}, "setpoint_rate_hz", "at least one setpoint"),
    ({"delay": 1}, "delay", "delay_periods"),
])
def test_bad_link_refused_naming_file_key_value(section, key, allowed):
    with pytest.raises(InputError) as err:
        link_params(section, "my_scenario.yaml", 1000.0, 5000)
    text = str(err.value)
    assert "my_scenario.yaml" in text and key in text and allowed in text
