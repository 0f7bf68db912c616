"""The assembled plant: equilibrium start, statics, bad commands, disturbances."""

import dataclasses

import numpy as np
import pytest

from pusupu_common.validation import InputError
from pusupu_dynamics import kane, kinematics
from pusupu_dynamics.geometry import Geometry
from pusupu_plant_sim.plant import InertiaChange, LoadTorqueStep, Plant, default_plant_config
from pusupu_plant_sim.sensors import LoadCell

DT = 0.001


@pytest.fixture(scope="module")
def geometry():
    return Geometry.default()


def make_plant(geometry, f6=150.0, **config_changes):
    """The shipped plant, without friction unless asked (these tests pin the rest of the physics)."""
    base = default_plant_config()
    config = dataclasses.replace(base, **{"friction": dataclasses.replace(base.friction, enabled=False),
                                          **config_changes})
    return Plant(geometry, kinematics.home_pose(geometry), DT, config, initial_branch_force_6_N=f6)


def hold_commands(plant):
    """Zero speed on axes 1-5; drive 6 holds its branch force."""
    lead_over_2pi = plant.drives.params[5].screw_m_per_rad
    return np.zeros(5), plant.measure().branch_force_N[5] * lead_over_2pi


def test_starts_in_static_equilibrium(geometry):
    plant = make_plant(geometry, f6=150.0)
    m = plant.measure()
    # The static distribution holds the pose: G F = h(q, 0) (gravity only).
    G = kane.force_matrix(geometry, m.pose)
    h = kane.bias_force(geometry, m.pose, np.zeros(6))
    tau = np.append(m.branch_force_N, m.constraint_torque_Nm)
    assert np.allclose(G @ tau, h, atol=1e-6)
    assert m.branch_force_N[5] == pytest.approx(150.0, abs=1e-6)
    # Along z every J_A row is 1: the branch forces carry the whole weight.
    assert m.branch_force_N.sum() == pytest.approx(h[2], rel=1e-9)


def test_holds_still_with_hold_commands(geometry):
    plant = make_plant(geometry, f6=150.0)
    start = plant.measure()
    speed, torque = hold_commands(plant)
    for _ in range(200):
        plant.step(speed, torque)
    end = plant.measure()
    # 0.2 s at rest: the pose moves by less than 1 um and the forces by < 0.5 N
    # (only the speed integrators' start-up: the equilibrium is exact).
    assert np.max(np.abs(end.pose - start.pose)) < 1e-6
    assert np.max(np.abs(end.branch_force_N - start.branch_force_N)) < 0.5
    assert end.t_s == pytest.approx(0.2)


def test_speed_command_moves_the_axis_and_the_mechanism(geometry):
    plant = make_plant(geometry)
    speed, torque = hold_commands(plant)
    speed[0] = 10.0  # rad/s on axis 1: 16 mm/s of nut travel
    for _ in range(300):
        plant.step(speed, torque)
    m = plant.measure()
    lead_over_2pi = plant.drives.params[0].screw_m_per_rad
    assert m.encoder_velocity_m_s[0] == pytest.approx(10.0 * lead_over_2pi, rel=0.05)
    assert np.max(np.abs(m.pose[:5] - kinematics.home_pose(geometry)[:5])) > 1e-4


def test_nan_command_is_refused_before_anything_moves(geometry):
    plant = make_plant(geometry)
    before = plant.measure()
    angles = plant.drives.angle_rad.copy()
    with pytest.raises(InputError, match="speed command"):
        plant.step(np.array([0.0, np.nan, 0.0, 0.0, 0.0]), 0.1)
    with pytest.raises(InputError, match="torque command"):
        plant.step(np.zeros(5), float("inf"))
    with pytest.raises(InputError, match="shape"):
        plant.step(np.zeros(6), 0.0)
    with pytest.raises(InputError, match="axis 3.*speed limit"):
        plant.step(np.array([0.0, 0.0, 400.0, 0.0, 0.0]), 0.1)
    with pytest.raises(InputError, match="current limit"):
        plant.step(np.zeros(5), -6.0)
    after = plant.measure()
    assert after.step == before.step == 0
    assert np.array_equal(after.pose, before.pose)
    assert np.array_equal(plant.drives.angle_rad, angles)


def test_non_redundant_branch_six_carries_nothing(geometry):
    plant = make_plant(geometry, f6=150.0, branch6_connected=False)
    m = plant.measure()
    assert m.branch_force_N[5] == 0.0
    G = kane.force_matrix(geometry, m.pose)
    h = kane.bias_force(geometry, m.pose, np.zeros(6))
    assert np.allclose(G @ np.append(m.branch_force_N, m.constraint_torque_Nm), h, atol=1e-6)


def test_load_torque_step_and_inertia_change(geometry):
    plant = make_plant(geometry, load_torque_steps=(LoadTorqueStep(axis=2, time_s=0.05, torque_Nm=1.0),),
                       inertia_changes=(InertiaChange(axis=3, time_s=0.02, inertia_kg_m2=5.5e-3),))
    speed, torque = hold_commands(plant)
    for _ in range(20):
        plant.step(speed, torque)
    assert plant.drives.params[2].inertia_kg_m2 == 5.5e-3
    assert plant.drives.params[0].inertia_kg_m2 == 0.0062
    for _ in range(100):
        plant.step(speed, torque)
    # A 1 N m load on axis 2's shaft: its speed loop must push 1 N m more.
    m = plant.measure()
    extra = m.motor_torque_Nm[1] - m.branch_force_N[1] * plant.drives.params[1].screw_m_per_rad
    assert extra == pytest.approx(1.0, rel=0.1)


def test_substeps_follow_the_stiffness(geometry):
    soft = make_plant(geometry)
    config = default_plant_config()
    stiff_compliance = dataclasses.replace(config.compliance, stiffness_N_m=4 * config.compliance.stiffness_N_m)
    stiff = make_plant(geometry, compliance=stiff_compliance)
    # omega ~ sqrt(k): four times the stiffness needs about twice the sub-steps.
    assert stiff.n_substeps >= 2 * soft.n_substeps - 1
    with pytest.raises(InputError, match="sub-steps"):
        make_plant(geometry, compliance=dataclasses.replace(config.compliance, stiffness_N_m=1e12))


def test_internal_force_limit(geometry):
    """A 5 rad/s speed step on axis 1 (its speed PI kicks 5 N m at once) rings the branch
    compliance against the held axes: about +-350 N of transient on top of the static
    forces, beyond a 600 N limit; the plant then says why it must stop."""
    plant = make_plant(geometry, branch_force_limit_N=600.0)
    speed, torque = hold_commands(plant)
    assert plant.overload(plant.measure()) is None
    speed[0] = 5.0
    reason = None
    for _ in range(400):
        plant.step(speed, torque)
        reason = plant.overload(plant.measure())
        if reason:
            break
    assert reason is not None and "internal-force limit 600 N" in reason
    with pytest.raises(InputError, match="branch_force_limit_N"):
        make_plant(geometry, branch_force_limit_N=0.0)


def test_pose_out_of_reach_is_refused_naming_the_branch(geometry):
    # the compiled freeze only reports the reach margin; the message comes from the checked solve
    q = kinematics.home_pose(geometry) + [0.5, 0, 0, 0, 0, 0]
    with pytest.raises(InputError, match=r"rail \d to platform joint \d.*cannot reach its rail"):
        Plant(geometry, q, DT, default_plant_config())


def test_measurement_equals_the_drive_bank_and_mechanism_bit_for_bit(geometry):
    """The compiled measurement against the numpy forms it replaced (the bank's properties,
    np.round of the encoder counts, the mechanism's pose), in motion and with the shipped
    load-cell filter; and a measurement is never rewritten by a later one."""
    plant = Plant(geometry, kinematics.home_pose(geometry), DT, default_plant_config(), initial_branch_force_6_N=150.0)
    res = np.array([p.screw_lead_m for p in plant.drives.params]) / plant.config.encoder.counts_per_rev
    speed = np.array([3.0, -2.0, 1.0, 0.5, -1.5])
    assert plant.config.load_cell.filtered
    cell = LoadCell(plant.config.load_cell)   # the same seeded stream, read beside the plant's
    first = plant.measure()
    cell.read(float(plant.mechanism.record[0]["cell"][0]), first.t_s)
    kept = {name: getattr(first, name).copy() for name in ("encoder_position_m", "branch_force_N", "pose")}
    for _ in range(30):
        m = plant.measure()
        drives = plant.drives
        assert np.array_equal(m.encoder_position_m, np.round(drives.nut_position_m / res) * res)
        assert np.array_equal(m.encoder_velocity_m_s, drives.nut_velocity_m_s)
        assert np.array_equal(m.motor_torque_Nm, drives.torque_Nm)
        assert np.array_equal(m.pose, plant.mechanism.q)
        assert m.load_cell_N == cell.read(float(plant.mechanism.record[0]["cell"][0]), m.t_s)   # the filter's output
        plant.step(speed, m.branch_force_N[5] * drives.params[5].screw_m_per_rad)
    assert not np.array_equal(m.pose, first.pose)
    assert all(np.array_equal(getattr(first, name), value) for name, value in kept.items())
