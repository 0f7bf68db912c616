"""Scenario files: every shipped one loads; bad ones are refused before a run,
naming the file and the key."""

import copy

import pytest
import yaml

from pusupu_scenarios.scenario import load_robot_scenario
from pusupu_scenarios.scenario_files import resolve, scenario_dir, shipped_scenarios
from pusupu_common.validation import InputError

ROBOT = ["dou_circle", "dou_circle_noise", "dou_circle_non_redundant", "tuning_waypoints"]


def base():
    return yaml.safe_load((scenario_dir() / "dou_circle.yaml").read_text())


def write(tmp_path, data, name="s.yaml"):
    path = tmp_path / name
    path.write_text(yaml.safe_dump(data))
    return path


@pytest.mark.parametrize("name", ROBOT)
def test_shipped_robot_scenarios_load(name):
    assert name in shipped_scenarios()
    sc = load_robot_scenario(name)
    assert sc.duration_s > sc.trajectory.duration_s - 1e-9


def test_noise_and_redundancy_sections():
    assert load_robot_scenario("dou_circle_noise").plant_config.load_cell.noise_std_N == 5.0
    nr = load_robot_scenario("dou_circle_non_redundant")
    assert nr.redundant is False and nr.plant_config.branch6_connected is False


def test_unknown_scenario_name_lists_the_shipped_ones():
    with pytest.raises(InputError, match="dou_circle"):
        resolve("no_such_scenario")


@pytest.mark.parametrize("mutate, match", [
    (lambda d: d.update(bogus=1), "key 'bogus'"),
    (lambda d: d.pop("trajectory"), "key 'trajectory'.*missing"),
    (lambda d: d.update(control_rate_hz=1.0), "control_rate_hz"),
    (lambda d: d.update(distribution="magic"), "distribution"),
    (lambda d: d.update(redundant="yes"), "redundant"),
    (lambda d: d["trajectory"].update(diameter_m=-0.2), "diameter_m"),
    (lambda d: d["trajectory"].update(speed=1), "key 'speed'"),
    (lambda d: d.update(load_cell={"noise_std_N": -1.0}), "noise_std_N"),
    (lambda d: d.update(load_cell={"nois_std_N": 1.0}), "key 'nois_std_N'"),
    (lambda d: d.update(disturbances={"load_torque_steps": [{"axis": 9, "time_s": 1, "torque_Nm": 1}]}), "axis"),
    (lambda d: d.update(kind="robotic"), "kind"),
])
def test_bad_scenarios_are_refused_naming_file_and_key(tmp_path, mutate, match):
    data = base()
    mutate(data)
    path = write(tmp_path, data)
    with pytest.raises(InputError, match=match) as info:
        load_robot_scenario(str(path))
    assert str(path) in str(info.value) or "kind" in match


def test_unreachable_trajectory_is_refused_before_the_run(tmp_path):
    data = base()
    data["trajectory"]["diameter_m"] = 1.5  # 0.75 m off centre: far outside the workspace
    with pytest.raises(InputError) as info:
        load_robot_scenario(str(write(tmp_path, data)))
    assert "trajectory" in str(info.value)


def test_waypoints_and_twist(tmp_path):
    data = base()
    data["trajectory"] = {"type": "waypoints", "times_s": [0.0, 1.0],
                          "poses": [[0, 0, 0.4, 0, 0, 0], [0.02, 0, 0.4, 0, 0, 0]]}
    sc = load_robot_scenario(str(write(tmp_path, data)))
    assert sc.trajectory.duration_s == 1.0
    from pusupu_dynamics.planner import plan_setpoints
    table = plan_setpoints(sc.geometry, sc.trajectory, 0.01, sc.duration_s)
    assert table.pose[-1, 0] == pytest.approx(0.02)
    twisted = copy.deepcopy(data)
    twisted["trajectory"]["poses"][1][5] = 0.05
    with pytest.raises(InputError, match="gamma.*t.yaml|t.yaml.*gamma"):
        load_robot_scenario(str(write(tmp_path, twisted, "t.yaml")))


def test_fatal_following_error_stops_the_run(tmp_path):
    """Rotors far too heavy for their drives (1 kg m^2, the bound) on axes 1-5 under a
    heave the shipped drives could follow: the axes fall behind, the following error
    exceeds the fatal limit and the run stops there with the reason, as a PMAC aborts a
    motion (a move the drives cannot follow at all is refused before the run)."""
    from pusupu_sim.engine import run_in_process
    data = base()
    data["trajectory"] = {"type": "waypoints", "times_s": [0.0, 0.5],
                          "poses": [[0, 0, 0.30, 0, 0, 0], [0, 0, 0.33, 0, 0, 0]]}
    data["disturbances"] = {"inertia_changes": [{"axis": a, "time_s": 0.0, "inertia_kg_m2": 1.0}
                                                for a in range(1, 6)]}
    data["settle_s"] = 0.0
    rec = run_in_process(load_robot_scenario(str(write(tmp_path, data))), "three_loop", "pi")
    fault = rec.meta["fault"]
    assert fault is not None and fault["node"] == "pmac" and "fatal" in fault["reason"]
    assert len(rec.t_s) == fault["step"] + 1 < 501
    assert rec.speed_command_rad_s[-1].tolist() == [0.0] * 5
