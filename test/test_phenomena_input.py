"""Plant-phenomena keys of a scenario file (friction, load cell, PMAC -> DSP link): bad values
are refused before anything starts, naming the file, the key, the value and what is allowed."""

from __future__ import annotations

import subprocess
import sys

import pytest
import yaml

from pusupu_scenarios.scenario import load_robot_scenario
from pusupu_scenarios.scenario_files import resolve
from pusupu_common.validation import InputError


def write(tmp_path, **changes):
    data = yaml.safe_load(resolve("dou_circle").read_text())
    data.update(changes)
    path = tmp_path / "phen.yaml"
    path.write_text(yaml.safe_dump(data))
    return path


@pytest.mark.parametrize("changes, key, value, allowed", [
    ({"friction": {"rail": {"viscous_N_s_m": -5.0}}}, "friction.rail.viscous_N_s_m", "-5.0", ">= 0"),
    ({"friction": {"screw": {"coulomb_Nm": float("inf")}}}, "friction.screw.coulomb_Nm", "inf", "finite"),
    ({"link": {"delay_s": 6.0}}, "delay_s", "6.0", "less than the run's"),
    ({"link": {"delay_s": -0.002}}, "delay_s", "-0.002", "[0.0, 600.0]"),
    ({"link": {"delay_s": True}}, "delay_s", "True", "a finite real number"),
    ({"link": {"delay_periods": 1}}, "delay_periods", "", "delay_s"),
    ({"load_cell": {"bandwidth_hz": -1.0}}, "load_cell.bandwidth_hz", "-1.0", "[0.0, 1000000.0]"),
    # non-finite values and a delay exactly as long as the run (5327 periods of the circle),
    # also when it only rounds to that (5326.5 periods: halves round up)
    ({"link": {"delay_s": float("nan")}}, "delay_s", "nan", "finite"),
    ({"link": {"delay_s": float("inf")}}, "delay_s", "inf", "finite"),
    ({"link": {"delay_s": 5.327}}, "delay_s", "5.327", "less than the run's 5327"),
    ({"link": {"delay_s": 5.3265}}, "delay_s", "5.3265", "5327 periods"),
    ({"friction": {"stribeck_velocity_m_s": -0.001}}, "friction.stribeck_velocity_m_s", "-0.001", ">= 0"),
    ({"friction": {"rail": {"coulomb_N": [10.0] * 5 + [float("inf")]}}}, "friction.rail.coulomb_N[5]", "inf",
     "finite"),
    ({"load_cell": {"bandwidth_hz": float("nan")}}, "load_cell.bandwidth_hz", "nan", "finite"),
])
def test_bad_phenomena_refused(tmp_path, changes, key, value, allowed):
    path = write(tmp_path, **changes)
    with pytest.raises(InputError) as err:
        load_robot_scenario(str(path))
    text = str(err.value)
    assert str(path) in text and key in text and value in text and allowed in text


def test_shipped_scenario_has_the_phenomena_on():
    sc = load_robot_scenario("dou_circle")
    assert sc.plant_config.friction.enabled and sc.plant_config.load_cell.bandwidth_hz > 0
    assert sc.link.delay_periods == 1 and sc.link.hold_periods == 1


def test_cli_exits_2_before_anything_runs(tmp_path):
    path = write(tmp_path, link={"delay_s": 10 ** 5})
    out = tmp_path / "never"
    r = subprocess.run([sys.executable, "-m", "pusupu.cli", "simulate", "--scenario", str(path),
                        "--out", str(out)], capture_output=True, text=True, timeout=120)
    assert r.returncode == 2 and "delay_s" in r.stderr and str(path) in r.stderr
    assert not out.exists()
