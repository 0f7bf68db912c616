"""Tests of the servo-drive model (pusupu_plant_sim.drive)."""

import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from pusupu_common.validation import InputError
from pusupu_plant_sim.drive import (IX_I, IX_W, DriveBank, continuous_axis_model,
                                    default_drive_params, load_drive_config, make_drive_bank)

P = default_drive_params()


@pytest.mark.parametrize("field", ["inductance_H", "resistance_ohm", "inertia_kg_m2",
                                   "inverter_time_constant_s", "screw_lead_m", "current_ti_s"])
@pytest.mark.parametrize("value", [0.0, -1.0, float("nan")])
def test_non_positive_parameters_rejected(field, value):
    with pytest.raises(InputError, match=field):
        P.replace(**{field: value})


def test_config_unknown_and_missing_keys_rejected():
    from pusupu_plant_sim.plant_params import drive_config
    data = drive_config()
    bad = {"drive": dict(data["drive"], stray_key=1.0), "modes": data["modes"]}
    with pytest.raises(InputError, match="stray_key"):
        load_drive_config(bad)
    missing = {"drive": {k: v for k, v in data["drive"].items() if k != "resistance_ohm"},
               "modes": data["modes"]}
    with pytest.raises(InputError, match="resistance_ohm"):
        load_drive_config(missing)
    with pytest.raises(InputError, match="modes"):
        load_drive_config({"drive": data["drive"], "modes": ["speed", "position"]})


def test_shipped_modes_axes_1_5_speed_axis_6_torque():
    _, modes = load_drive_config()
    assert modes == ("speed",) * 5 + ("torque",)


def test_zoh_step_matches_accurate_ode_solution():
    """Torque mode with the current reference held: the discrete step is the exact solution."""
    p = P
    A, B = continuous_axis_model(p)
    t_cmd, t_load = 0.8, 0.3
    w = np.array([t_cmd / p.torque_constant_Nm_A, t_load])
    bank = DriveBank([p], ["torque"], 1.0e-3)
    for _ in range(5):
        bank.step([t_cmd], [t_load])
    sol = solve_ivp(lambda t, x: A @ x + B @ w, (0.0, 5.0e-3), np.zeros(5), method="Radau",
                    rtol=1e-11, atol=1e-13)
    # Radau at rtol 1e-11 is the reference; the ZOH matrix exponential is exact up to
    # floating-point, so agreement to 1e-7 relative is a loose bound for the solver.
    np.testing.assert_allclose(bank.state["x"][0], sol.y[:, -1], rtol=1e-7, atol=1e-10)


def test_sub_step_size_does_not_change_torque_mode_result():
    """Exact discretization composes: ten 0.1 ms steps = one 1 ms step (held inputs)."""
    a = DriveBank([P], ["torque"], 1.0e-3)
    b = DriveBank([P], ["torque"], 1.0e-4)
    for _ in range(20):
        a.step([0.5], [0.1])
        for _ in range(10):
            b.step([0.5], [0.1])
    np.testing.assert_allclose(a.state["x"], b.state["x"], rtol=1e-9, atol=1e-12)


def test_torque_mode_current_and_acceleration():
    bank = DriveBank([P], ["torque"], 1.0e-4)
    t_cmd = 1.0
    # The current loop takes 2/3 of a step within ~0.1 ms and the rest with its slow pole
    # near -90 rad/s (T_I = 7.5 ms, Table II); after 0.2 ms * 1000 = 0.2 s that tail is
    # e^-18. What remains is the PI's ramp error against the rising back-EMF:
    # K_e * accel / K_n / (K_I / T_I) = 7.7 mA = 0.13 % of 6 A, hence rel = 2e-3.
    for _ in range(2000):
        bank.step([t_cmd], [0.0])
    assert bank.current_A[0] == pytest.approx(t_cmd / P.torque_constant_Nm_A, rel=2e-3)
    w0 = bank.speed_rad_s[0]
    for _ in range(100):
        bank.step([t_cmd], [0.0])
    accel = (bank.speed_rad_s[0] - w0) / 0.01
    assert accel == pytest.approx(t_cmd / P.inertia_kg_m2, rel=2e-3)  # same 0.13 % current error
    # nut position follows the angle through the screw lead
    assert bank.nut_position_m[0] == pytest.approx(bank.angle_rad[0] * 0.01 / (2 * math.pi))


def test_speed_mode_step_tracks_command():
    bank = DriveBank([P], ["speed"], 2.5e-4)
    for _ in range(400):  # 0.1 s, about ten speed-loop time constants
        bank.step([10.0], [0.0])
    assert bank.speed_rad_s[0] == pytest.approx(10.0, rel=0.02)


def test_axes_are_independent_in_the_bank():
    modes = ["speed", "speed", "torque"]
    bank = DriveBank([P, P.replace(inertia_kg_m2=0.004), P], modes, 2.5e-4)
    singles = [DriveBank([P], ["speed"], 2.5e-4), DriveBank([P.replace(inertia_kg_m2=0.004)], ["speed"], 2.5e-4),
               DriveBank([P], ["torque"], 2.5e-4)]
    cmd = np.array([5.0, -3.0, 0.2])
    load = np.array([0.1, 0.0, -0.05])
    for _ in range(200):
        bank.step(cmd, load)
        for k, s in enumerate(singles):
            s.step(cmd[k:k + 1], load[k:k + 1])
    for k, s in enumerate(singles):
        np.testing.assert_allclose(bank.state["x"][k], s.state["x"][0], rtol=1e-12, atol=1e-15)


def test_current_limit_and_anti_windup():
    p = P.replace(current_limit_A=10.0)
    bank = DriveBank([p], ["speed"], 2.5e-4)
    zs = []
    for _ in range(4000):  # 1 s against a load larger than the limit can hold (20 > 1.67 N m)
        bank.step([0.0], [20.0])
        zs.append(bank.state["speed_integral_Nm"][0])
        assert abs(bank.current_reference_A[0]) <= 10.0 + 1e-12
    # the current follows the clamped reference up to the current PI's ramp error against
    # the back-EMF of the axis running away backwards: K_e |accel| / K_n / (K_I / T_I)
    accel = (20.0 - 10.0 * p.torque_constant_Nm_A) / p.inertia_kg_m2
    ramp_err = p.torque_constant_Nm_A * accel / p.inverter_gain / (p.current_kp_V_A / p.current_ti_s)
    assert abs(bank.current_A[0]) <= 10.0 + 1.05 * ramp_err
    # without anti-windup the integral would grow by K_V/T_V * |err| every second (|err|
    # reaches hundreds of rad/s); conditional integration keeps it at its first value.
    assert abs(zs[-1] - zs[100]) < 1e-9


def test_speed_command_clamped():
    bank = DriveBank([P], ["speed"], 2.5e-4)
    for _ in range(4000):
        bank.step([1.0e4], [0.0])
    assert bank.speed_rad_s[0] <= P.speed_limit_rad_s * 1.02


@pytest.mark.parametrize("bad", [float("nan"), float("inf")])
def test_nan_command_or_load_rejected_state_untouched(bad):
    bank = make_drive_bank(2.5e-4)
    for _ in range(10):
        bank.step(np.full(6, 2.0), np.zeros(6))
    before = bank.state
    with pytest.raises(InputError, match="drive command"):
        bank.step([1, 1, bad, 1, 1, 1], np.zeros(6))
    with pytest.raises(InputError, match="load torque"):
        bank.step(np.ones(6), [0, 0, 0, 0, 0, bad])
    with pytest.raises(InputError, match="shape"):
        bank.step(np.ones(5), np.zeros(6))
    after = bank.state
    np.testing.assert_array_equal(before["x"], after["x"])
    np.testing.assert_array_equal(before["speed_integral_Nm"], after["speed_integral_Nm"])


def test_set_inertia_rediscretizes():
    bank = DriveBank([P, P], ["torque", "torque"], 1.0e-4)
    bank.set_inertia(1, 0.0031)
    for _ in range(600):
        bank.step([1.0, 1.0], [0.0, 0.0])
    w = bank.speed_rad_s
    # same torque, half the inertia: twice the speed, up to the current loop's ramp error
    # against the back-EMF, which is twice as large on the lighter axis (0.13 % vs 0.26 %
    # of the current, see test_torque_mode_current_and_acceleration): rel = 5e-3
    assert w[1] / w[0] == pytest.approx(2.0, rel=5e-3)
    with pytest.raises(InputError):
        bank.set_inertia(1, -1.0)
    with pytest.raises(InputError):
        bank.set_inertia(7, 0.005)


def test_reset_returns_to_rest():
    bank = make_drive_bank(2.5e-4)
    for _ in range(50):
        bank.step(np.full(6, 3.0), np.full(6, 0.1))
    bank.reset()
    assert not bank.state["x"].any() and not bank.state["speed_integral_Nm"].any()
    assert bank.current_A[IX_I - IX_I] == 0.0 and bank.speed_rad_s[IX_W - IX_W] == 0.0


def test_set_equilibrium_is_a_fixed_point():
    from pusupu_plant_sim.drive import DriveBank, default_drive_params
    p = default_drive_params()
    bank = DriveBank([p] * 3, ["speed", "speed", "torque"], 2.5e-4)
    torque = np.array([0.5, -0.3, 0.8])
    bank.set_equilibrium(np.array([1.0, 2.0, -3.0]), torque)
    before = bank.state
    for _ in range(400):
        bank.step(np.array([0.0, 0.0, 0.8]), torque)
    after = bank.state
    # An exact steady state: nothing drifts over 0.1 s beyond rounding.
    assert np.allclose(after["x"], before["x"], rtol=1e-9, atol=1e-9)
    assert np.allclose(bank.torque_Nm, torque, rtol=1e-9)
    with pytest.raises(InputError, match="current limits"):
        bank.set_equilibrium(np.zeros(3), np.array([100.0, 0.0, 0.0]))
