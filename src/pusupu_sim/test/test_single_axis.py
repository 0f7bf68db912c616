"""Wen's single-axis tests (Figs. 7-9): three scenarios x two position controllers."""

import math

import numpy as np
import pytest
import yaml

from pusupu_common.config import shipped_path
from pusupu_common.validation import InputError
from pusupu_sim.single_axis import SCENARIOS, load_scenario, run_single_axis
from pusupu_plant_sim.drive import default_drive_params
from pusupu_position_ctrl.base import shipped_config

CONTROLLERS = ("three_loop", "imc")


@pytest.fixture(scope="module")
def results():
    # 6 runs of 6 s at 1 kHz with 4 drive sub-steps: about 4 s in total
    return {(s, c): run_single_axis(s, c) for s in SCENARIOS for c in CONTROLLERS}


def test_all_runs_have_finite_metrics(results):
    for (s, c), r in results.items():
        for key in ("peak_error_m", "peak_error_after_event_m", "steady_state_error_m"):
            assert math.isfinite(r.metrics[key]), (s, c, key)
        # settling time: finite when settled, None (no number) when not
        assert (r.metrics["settling_time_s"] is not None) == r.metrics["settled"]
        assert np.all(np.isfinite(r.pos_m)) and r.t_s[-1] == pytest.approx(5.999)


def _three_loop_gain_1_s():
    p = default_drive_params()
    return shipped_config()["three_loop"]["kp_rad_s_per_mm"] * 1000.0 * p.screw_m_per_rad


def test_nominal_move_tracking(results):
    sc = load_scenario("wen_axis_nominal")
    ref = sc["reference"]
    v_max = 1.875 * (ref["end_m"] - ref["start_m"]) / (ref["t_end_s"] - ref["t_start_s"])  # min-jerk peak speed
    tl = results[("wen_axis_nominal", "three_loop")].metrics
    imc = results[("wen_axis_nominal", "imc")].metrics
    # a P position loop lags a ramp by v / (K_P K_s) (plus the speed loop's small lag):
    # 37.5 mm/s / 23.9 1/s = 1.57 mm; 10 % covers the speed-loop share
    assert tl["peak_error_m"] == pytest.approx(v_max / _three_loop_gain_1_s(), rel=0.1)
    # what we see: the 2-DOF IMC (integral action, l1 = 8 ms) tracks the move about ten
    # times better (0.14 mm against 1.55 mm)
    assert imc["peak_error_m"] < 0.15 * tl["peak_error_m"]
    for m in (tl, imc):
        assert m["settled"] and abs(m["steady_state_error_m"]) < 1e-6


def test_load_step_three_loop_vs_imc(results):
    p = default_drive_params()
    tl = results[("wen_axis_load_step", "three_loop")].metrics
    imc = results[("wen_axis_load_step", "imc")].metrics
    # three-loop: the 20 N m step is held by the speed P gain first, at a position error
    # T_L / (K_V * K_P) = 20 / (1 * 15) mm = 1.33 mm; its integral (T_V = 5 s) starts at
    # once, so the peak is a little lower (1.29 mm seen), 10 % band
    e0 = 20.0 / (p.speed_kp_Nm_s_rad * shipped_config()["three_loop"]["kp_rad_s_per_mm"]) * 1e-3
    assert tl["peak_error_after_event_m"] == pytest.approx(e0, rel=0.1)
    # ... and it recovers with T_V = 5 s: still about e0 * exp(-4 / 5) ~ 0.6 mm after 4 s
    assert not tl["settled"]
    assert tl["steady_state_error_m"] == pytest.approx(e0 * math.exp(-3.75 / 5.0), rel=0.15)
    # IMC: the position integrator takes the load; peak about half of three-loop's
    # (0.61 mm against 1.29 mm), back inside 20 um within 0.2 s; a slow tail of a few um
    # remains from the drive's own 5 s speed integral
    assert imc["peak_error_after_event_m"] < 0.6 * tl["peak_error_after_event_m"]
    assert imc["settled"] and imc["settling_time_s"] < 0.3
    assert abs(imc["steady_state_error_m"]) < 1e-5


def test_inertia_change_changes_little(results):
    """J 6.2e-3 -> 5.5e-3 (-11 %) moves the speed loop slightly; both controllers barely notice."""
    for c in CONTROLLERS:
        a = results[("wen_axis_load_step", c)].metrics
        b = results[("wen_axis_load_step_inertia", c)].metrics
        assert b["peak_error_after_event_m"] == pytest.approx(a["peak_error_after_event_m"], rel=0.05)
        assert b["settled"] == a["settled"]


def test_realistic_current_limit_cannot_hold_20Nm():
    """With the shipped 30 A (5 N m) limit, 20 N m back-drives the axis under both controllers."""
    sc = load_scenario("wen_axis_load_step")
    sc["drive"]["current_limit_A"] = default_drive_params().current_limit_A
    sc["duration_s"] = 2.5
    sc["metrics"]["steady_window_s"] = 0.1
    for c in CONTROLLERS:
        r = run_single_axis(sc, c)
        assert np.max(np.abs(r.current_A)) <= 30.0 * 1.05
        # net torque -15 N m on 6.2e-3 kg m^2 for 0.5 s: hundreds of mm of travel
        assert r.metrics["peak_error_after_event_m"] > 0.05


def _write(tmp_path, mutate):
    data = yaml.safe_load(shipped_path("pusupu_scenarios", "scenarios/wen_axis_load_step.yaml").read_text())
    mutate(data)
    path = tmp_path / "bad.yaml"
    path.write_text(yaml.safe_dump(data))
    return path


@pytest.mark.parametrize("mutate,key", [
    (lambda d: d.update(stray=1), "stray"),
    (lambda d: d.pop("duration_s"), "duration_s"),
    (lambda d: d["disturbance"].update(load_torque_Nm=1e4), "load_torque_Nm"),
    (lambda d: d["disturbance"].pop("load_step_time_s"), "load_step_time_s"),
    (lambda d: d["drive"].update(inertia_kg_m2=-1.0), "inertia_kg_m2"),
    (lambda d: d["reference"].update(t_end_s=100.0), "t_end_s"),
    (lambda d: d["reference"].update(kind="square"), "reference.kind"),
    (lambda d: d["metrics"].update(extra=2), "extra"),
])
def test_bad_scenario_refused_naming_file_and_key(tmp_path, mutate, key):
    path = _write(tmp_path, mutate)
    with pytest.raises(InputError) as exc:
        run_single_axis(path, "imc")
    assert str(path) in str(exc.value) and key in str(exc.value)


def test_sine_reference_and_unknown_controller(tmp_path):
    def to_sine(d):
        d["reference"] = {"kind": "sine", "offset_m": 0.0, "amplitude_m": 0.005, "frequency_hz": 1.0}
        d["duration_s"] = 1.0
        d["disturbance"]["load_step_time_s"] = 0.5
        d["metrics"]["steady_window_s"] = 0.2
    r = run_single_axis(_write(tmp_path, to_sine), "imc")
    assert np.max(np.abs(r.ref_m)) == pytest.approx(0.005, rel=1e-3)
    with pytest.raises(InputError, match="position controller"):
        run_single_axis("wen_axis_nominal", "bang_bang")
