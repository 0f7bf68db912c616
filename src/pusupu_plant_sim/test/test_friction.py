"""Rail + screw friction (friction.py, kernels.drive_substep) and the load cell's dynamics."""

import dataclasses
import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from pusupu_common.validation import InputError
from pusupu_dynamics import kinematics
from pusupu_dynamics.geometry import Geometry
from pusupu_plant_sim.drive import IX_W, DriveBank, continuous_axis_model, default_drive_params
from pusupu_plant_sim.friction import FrictionParams
from pusupu_plant_sim.plant import Plant, default_plant_config
from pusupu_plant_sim.scenario_spec import plant_config_from_scenario
from pusupu_plant_sim.sensors import LoadCell, LoadCellParams

P = default_drive_params()
IX_TH = 4
DT_SUB = 1.0e-4


def torque_axis(coulomb, breakaway, viscous=0.0, stribeck=0.0, omega0=0.0):
    bank = DriveBank([P], ["torque"], DT_SUB)
    bank.set_friction(coulomb, breakaway, viscous, stribeck)
    bank.kernel_arguments()[0][0, IX_W] = omega0
    return bank


def test_coulomb_deceleration_matches_the_ode_and_then_sticks():
    """Sliding, the friction torque is constant: the ZOH step is exact, so the speed follows
    the continuous model with T_load = T_C (solve_ivp) until it stops, within one sub-step."""
    tc, omega0 = 0.3, 20.0
    bank = torque_axis(tc, tc, omega0=omega0)
    A, B = continuous_axis_model(P)
    x0 = np.zeros(5)
    x0[IX_W] = omega0

    def stopped(t, x):
        return x[IX_W]
    stopped.terminal = True
    ref = solve_ivp(lambda t, x: A @ x + B @ np.array([0.0, tc]), (0.0, 5.0), x0, events=stopped,
                    rtol=1e-10, atol=1e-12, dense_output=True)
    t_stop = ref.t_events[0][0]
    speeds, angles = [], []
    for _ in range(int(round(1.5 * t_stop / DT_SUB))):
        bank.step([0.0], [0.0])
        speeds.append(bank.speed_rad_s[0])
        angles.append(bank.angle_rad[0])
    speeds, angles = np.array(speeds), np.array(angles)
    k_stop = int(np.argmax(speeds == 0.0))
    assert speeds[k_stop] == 0.0 and abs((k_stop + 1) * DT_SUB - t_stop) <= DT_SUB
    # before the stop: the ODE's speed
    t = (np.arange(k_stop) + 1) * DT_SUB
    assert np.max(np.abs(speeds[:k_stop] - ref.sol(t)[IX_W])) < 1e-6 * omega0
    # never reversed, never faster; after the stop: exactly at rest (no creep)
    assert np.all(speeds >= 0.0) and np.all(np.diff(speeds) <= 0.0)
    assert np.all(speeds[k_stop:] == 0.0) and np.all(angles[k_stop + 1:] == angles[k_stop + 1])


@pytest.mark.parametrize("fraction, moves", [(0.95, False), (1.05, True)])
def test_push_below_breakaway_does_not_creep(fraction, moves):
    tc, ts = 0.15, 0.2
    bank = torque_axis(tc, ts, viscous=1e-4, stribeck=3.0)
    for _ in range(20000):   # 2 s
        bank.step([fraction * ts], [0.0])
    if moves:
        assert bank.speed_rad_s[0] > 1.0
    else:
        assert bank.speed_rad_s[0] == 0.0 and bank.angle_rad[0] == 0.0


def test_friction_only_dissipates():
    """Random speeds and Stribeck parameters, no drive torque: |omega| never grows and never
    changes sign; with a spring on the shaft, the energy stays below the frictionless run's
    and the shaft ends at rest inside the stick band |theta| <= T_S / k."""
    rng = np.random.default_rng(5)
    for _ in range(5):
        tc = rng.uniform(0.05, 0.5)
        ts = tc * rng.uniform(1.0, 1.5)
        omega0 = rng.uniform(-50, 50)
        bank = torque_axis(tc, ts, rng.uniform(0, 1e-3), rng.uniform(0.5, 5.0), omega0)
        prev = omega0
        for _ in range(3000):
            bank.step([0.0], [0.0])
            w = bank.speed_rad_s[0]
            assert abs(w) <= abs(prev) and w * omega0 >= 0.0
            prev = w
    k = P.inertia_kg_m2 * 30.0 ** 2   # 30 rad/s oscillator
    runs = []
    for fric in (0.0, 0.2):
        bank = torque_axis(fric, fric, omega0=10.0)
        energy = []
        for _ in range(40000):
            th = bank.angle_rad[0]
            bank.step([0.0], [k * th])
            w, th = bank.speed_rad_s[0], bank.angle_rad[0]
            energy.append(0.5 * P.inertia_kg_m2 * w * w + 0.5 * k * th * th)
        runs.append((np.array(energy), bank))
    (e_free, _), (e_fric, bank) = runs
    assert np.all(e_fric <= e_free * (1 + 1e-9) + 1e-12)
    assert bank.speed_rad_s[0] == 0.0 and abs(bank.angle_rad[0]) <= 0.2 / k * (1 + 1e-9)
    assert e_fric[-1] < 0.01 * e_free[-1]


@pytest.mark.parametrize("fraction, omega0, stuck", [(1.05, 0.1, True), (2.0, 0.1, False)])
def test_a_reversal_under_torque_is_the_one_sub_step_where_friction_does_work(fraction, omega0, stuck):
    """A torque above breakaway against the motion: the shaft stops and reverses. The held
    friction torque of the sub-step holding the zero crossing (the stick torque, or the
    slide torque capped at the stopping one) pushes with the motion for the part of that
    sub-step before the crossing, so there, and only there, friction's work -T_f dtheta
    can be positive (it is for these two starts; whether it is depends on where in the
    sub-step the crossing falls): a few 1e-8 J (tools/friction_reversal_work.py sweeps it),
    against a net dissipation of order 0.1 J over the run."""
    ts = 0.2
    bank = torque_axis(0.15, ts, viscous=1e-4, stribeck=3.0)
    torque = -fraction * ts
    bank.set_equilibrium([0.0], [torque])
    x, held = bank.kernel_arguments()[:2]
    x[0, IX_W] = omega0
    work, speeds = [], []
    for _ in range(4000):
        theta = x[0, IX_TH]
        bank.step([torque], [0.0])
        work.append(-held[1] * (x[0, IX_TH] - theta))       # no load: the held load torque is T_f
        speeds.append(x[0, IX_W])
    work, speeds = np.array(work), np.array(speeds)
    crossing = int(np.argmax(speeds <= 0.0))                  # the sub-step that ends at or past 0
    assert speeds[crossing - 1] > 0.0 and speeds[-1] < -0.5   # it reversed
    assert (speeds[crossing] == 0.0) == stuck
    assert np.flatnonzero(work > 0.0).tolist() == [crossing]
    assert 0.0 < work[crossing] < 1e-6 and work.sum() < -0.01


def test_shaft_terms_reflect_rail_and_screw():
    f = FrictionParams(True, 10.0, 13.0, 50.0, 0.15, 0.2, 1e-4, 0.005)
    r = 0.01 / (2 * math.pi)
    tc, ts, b, ws = f.shaft_terms(np.full(6, r))
    assert tc == pytest.approx(np.full(6, 10.0 * r + 0.15))
    assert ts == pytest.approx(np.full(6, 13.0 * r + 0.2))
    assert b == pytest.approx(np.full(6, 50.0 * r * r + 1e-4))
    assert ws == pytest.approx(np.full(6, 0.005 / r))
    off = dataclasses.replace(f, enabled=False).shaft_terms(np.full(6, r))
    assert all(np.all(v == 0.0) for v in off)
    per = FrictionParams(True, [1, 2, 3, 4, 5, 6], [1, 2, 3, 4, 5, 6])
    assert per.shaft_terms(np.ones(6))[0].tolist() == [1, 2, 3, 4, 5, 6]


def test_plant_with_friction_holds_still_exactly():
    """The equilibrium start sticks on every axis: no creep over 0.3 s at hold commands."""
    g = Geometry.default()
    plant = Plant(g, kinematics.home_pose(g), 0.001, default_plant_config(), initial_branch_force_6_N=150.0)
    assert plant.config.friction.enabled   # shipped default
    start = plant.measure()
    torque = start.branch_force_N[5] * plant.drives.params[5].screw_m_per_rad
    for _ in range(300):
        plant.step(np.zeros(5), torque)
    end = plant.measure()
    assert np.all(plant.drives.speed_rad_s == 0.0)
    assert np.array_equal(end.encoder_position_m, start.encoder_position_m)
    # and drive 6 pushing 50 N beyond the hold is still below breakaway (~139 N): it holds
    for _ in range(100):
        plant.step(np.zeros(5), torque + 50.0 * plant.drives.params[5].screw_m_per_rad)
    assert plant.drives.speed_rad_s[5] == 0.0


def test_friction_makes_branch_6_force_loop_work_harder():
    """Drive 6 in torque mode pushes 100 N more than the hold torque: without friction the
    branch force rises by ~100 N; with the shipped friction (breakaway ~139 N at the nut)
    the screw sticks and the load cell sees nothing of it."""
    g = Geometry.default()
    rises = []
    for enabled in (False, True):
        base = default_plant_config()
        cfg = dataclasses.replace(base, friction=dataclasses.replace(base.friction, enabled=enabled))
        plant = Plant(g, kinematics.home_pose(g), 0.001, cfg, initial_branch_force_6_N=150.0)
        r = plant.drives.params[5].screw_m_per_rad
        f0 = plant.measure().branch_force_N[5]
        for _ in range(200):
            plant.step(np.zeros(5), (f0 + 100.0) * r)
        rises.append(plant.measure().branch_force_N[5] - f0)
    assert rises[0] > 50.0 and abs(rises[1]) < 1.0


# -- the load cell --------------------------------------------------------------------
@pytest.mark.parametrize("order", [1, 2])
def test_load_cell_filter_step_response_is_analytic(order):
    fc, dt = 200.0, 1.0 / 6000
    p = LoadCellParams(bandwidth_hz=fc, filter_order=order)
    Ad, Bd = p.discrete_filter(dt)
    x = np.zeros(2)
    out = []
    for _ in range(60):
        x = Ad @ x + Bd * 1.0
        out.append(x[0])
    t = (np.arange(60) + 1) * dt
    w = 2 * math.pi * fc
    if order == 1:
        ref = 1.0 - np.exp(-w * t)
    else:
        z = p.damping_ratio
        wd = w * math.sqrt(1 - z * z)
        ref = 1.0 - np.exp(-z * w * t) * (np.cos(wd * t) + z / math.sqrt(1 - z * z) * np.sin(wd * t))
    assert np.max(np.abs(np.array(out) - ref)) < 1e-12


def test_plant_load_cell_lags_through_its_filter():
    """Filtered, the reading lags the true branch-6 force; ideal, it is the force itself."""
    g = Geometry.default()
    lags = []
    for bw in (0.0, 20.0):
        base = default_plant_config()
        cfg = dataclasses.replace(base, friction=dataclasses.replace(base.friction, enabled=False),
                                  load_cell=dataclasses.replace(base.load_cell, bandwidth_hz=bw, bits=0,
                                                                bias_drift_N_s=0.0))
        plant = Plant(g, kinematics.home_pose(g), 0.001, cfg, initial_branch_force_6_N=150.0)
        m = plant.measure()
        assert m.load_cell_N == pytest.approx(150.0, abs=1e-9)   # the filter starts at rest on F_6
        r = plant.drives.params[5].screw_m_per_rad
        for _ in range(20):
            plant.step(np.zeros(5), 250.0 * r)
        m = plant.measure()
        lags.append(m.branch_force_N[5] - m.load_cell_N)
    assert abs(lags[0]) < 1e-9 and lags[1] > 10.0


def test_load_cell_bias_drift_and_bad_values():
    cell = LoadCell(LoadCellParams(bias_N=1.0, bias_drift_N_s=0.5))
    assert cell.read(10.0, 4.0) == pytest.approx(13.0)
    for key, value in (("bandwidth_hz", -1.0), ("bandwidth_hz", float("nan")), ("filter_order", 3),
                       ("damping_ratio", 0.0), ("bias_drift_N_s", float("inf"))):
        with pytest.raises(InputError, match=key):
            LoadCellParams(**{key: value})


# -- bad input from a scenario ------------------------------------------------------------
@pytest.mark.parametrize("section, key, allowed", [
    ({"rail": {"coulomb_N": -1.0}}, "friction.rail.coulomb_N", ">= 0"),
    ({"screw": {"viscous_Nm_s_rad": float("nan")}}, "friction.screw.viscous_Nm_s_rad", "finite"),
    ({"stribeck_velocity_m_s": [0.005] * 5}, "friction.stribeck_velocity_m_s", "list of six"),
    ({"screw": {"breakaway_Nm": 0.1}}, "friction.screw.breakaway_Nm", ">= friction.screw.coulomb_Nm"),
    ({"enabled": "yes"}, "friction.enabled", "true or false"),
    ({"rail": {"coulomb": 1.0}}, "coulomb", "coulomb_N"),
])
def test_bad_friction_in_a_scenario_is_refused_with_file_key_value(section, key, allowed):
    with pytest.raises(InputError) as err:
        plant_config_from_scenario({"friction": section}, "my_scenario.yaml")
    text = str(err.value)
    assert "my_scenario.yaml" in text and key in text and allowed in text


@pytest.mark.parametrize("args, name", [((-0.1, 0.2, 0.0, 1.0), "coulomb_Nm"), ((0.1, 0.2, float("nan"), 1.0),
                                        "viscous_Nm_s_rad"), ((0.3, 0.2, 0.0, 1.0), "breakaway_Nm"),
                                       ((0.1, 0.2, 0.0, -1.0), "stribeck_rad_s")])
def test_drive_bank_refuses_bad_friction(args, name):
    bank = DriveBank([P], ["torque"], DT_SUB)
    with pytest.raises(InputError, match=name):
        bank.set_friction(*args)
    assert np.all(bank.friction == 0.0)
