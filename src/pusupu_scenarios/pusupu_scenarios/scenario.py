"""Scenarios: named YAML files shipped in ``config/scenarios/``, or a user's own.

Two kinds, told apart by the ``kind`` key:

* ``robot``: the whole 6PUS-UPU (planner, pmac, dsp, plant), loaded here into
  a :class:`RobotScenario`;
* ``single_axis``: one drive with its position controller (Wen Figs. 7-9),
  run by :mod:`pusupu_sim.single_axis`.

Each package parses its own sections (``pusupu_dynamics.scenario_spec``:
geometry and trajectory; ``pusupu_plant_sim.scenario_spec``: redundancy, load
cell, disturbances), so the planner and plant nodes read the same file the
same way. Loading is strict and happens before anything moves: an unknown key, a missing
key, a value out of range or a trajectory that leaves the stroke, the links'
reach or the well-conditioned workspace is refused with an
:class:`~pusupu_common.validation.InputError` naming the file and the key.

Robot scenario keys::

    kind: robot
    description: text
    control_rate_hz: 1000            # lockstep control rate
    settle_s: 0.5                    # hold at the end of the trajectory [s]
    geometry: default                # or a path to a geometry YAML (relative to this file)
    trajectory:                      # type dou_circle: diameter_m, acceleration_m_s2, mean_speed_m_s
      type: dou_circle               # type waypoints:  times_s [s], poses [[x, y, z, alpha, beta, gamma]]
    distribution: wls                # force setpoints: wls | minimax | non_redundant
    redundant: true                  # false: branch 6 disconnected (non-redundant robot)
    load_cell: {noise_std_N: 0.0, bias_N: 0.0, range_N: 2500.0, bits: 16, seed: 1,   # optional keys
                bandwidth_hz: 200.0, filter_order: 2, damping_ratio: 0.707, bias_drift_N_s: 0.0}
    friction: {enabled: true, rail: {...}, screw: {...}, stribeck_velocity_m_s: 0.005}   # optional
                                     # keys: pusupu_plant_sim.scenario_spec
    link: {delay_s: 0.001, setpoint_rate_hz: null}   # optional: the PMAC -> DSP setpoint path
    disturbances:                    # optional
      load_torque_steps: [{axis: 1, time_s: 2.0, torque_Nm: 5.0}]
      inertia_changes: [{axis: 1, time_s: 0.0, inertia_kg_m2: 5.5e-3}]

Limits: a run (trajectory + settle_s) lasts at most
``pusupu_common.timebase.MAX_RUN_DURATION_S`` (600 s) and ``MAX_RUN_STEPS`` control
steps; no slider may need more speed (0.5 m/s, the drives' 3000 rpm) or acceleration
than its drive can give (``pusupu_plant_sim.scenario_spec.slider_rate_limits``);
disturbances happen inside the run and within the physical bounds of
``pusupu_plant_sim.scenario_spec``.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from pathlib import Path

from pusupu_common.config import check_keys
from pusupu_common.timebase import MAX_RUN_DURATION_S, check_run_length, control_period_s
from pusupu_common.validation import InputError, in_range, located
from pusupu_dynamics.geometry import Geometry
from pusupu_dynamics.planner import check_twist
from pusupu_dynamics.scenario_spec import geometry_from_spec, trajectory_from_spec
from pusupu_dynamics.trajectory import PoseTrajectory
from pusupu_force_ctrl.role import LinkParams
from pusupu_force_ctrl.scenario_spec import link_params
from pusupu_plant_sim.plant import PlantConfig
from pusupu_plant_sim.scenario_spec import plant_config_from_scenario, slider_rate_limits

from pusupu_scenarios.scenario_files import control_rate_hz, distribution, redundant, resolve, scenario_kind

ROBOT_REQUIRED = {"kind", "description", "control_rate_hz", "settle_s", "geometry", "trajectory",
                  "distribution", "redundant"}
ROBOT_OPTIONAL = {"load_cell", "friction", "disturbances", "link"}


@dataclass(frozen=True)
class RobotScenario:
    name: str
    source: str
    description: str
    geometry: Geometry
    trajectory: PoseTrajectory
    control_rate_hz: float
    settle_s: float
    distribution: str
    redundant: bool
    plant_config: PlantConfig
    link: LinkParams = LinkParams()

    @property
    def control_period_s(self) -> float:
        """The lockstep period, a whole number of nanoseconds (pusupu_common.timebase)."""
        return control_period_s(self.control_rate_hz)

    @property
    def duration_s(self) -> float:
        return self.trajectory.duration_s + self.settle_s

    def with_changes(self, **changes) -> "RobotScenario":
        return dataclasses.replace(self, **changes)

    @property
    def load_cell_seed(self) -> int:
        """The seed of the load cell's noise generator (``load_cell.seed``, default 1)."""
        return self.plant_config.load_cell.seed

    def with_load_cell_seed(self, seed: int) -> "RobotScenario":
        """This scenario with another seed of the load cell's noise (``load_cell.seed``)."""
        cell = dataclasses.replace(self.plant_config.load_cell, seed=seed)   # validated there (integer >= 0)
        return self.with_changes(plant_config=dataclasses.replace(self.plant_config, load_cell=cell))


def load_robot_scenario(name_or_path: str) -> RobotScenario:
    path = resolve(name_or_path)
    kind, data = scenario_kind(path)
    if kind != "robot":
        raise InputError("kind", kind, "'robot' for the full robot (this file is a single-axis test)", str(path))
    return robot_scenario_from_dict(data, path)


def _robot_scenario(data: dict, path: Path) -> RobotScenario:
    """Validate a whole robot scenario; each package parses its own sections."""
    where = str(path)
    check_keys(data, ROBOT_REQUIRED, ROBOT_OPTIONAL, where=where)
    rate = control_rate_hz(data, where)
    settle = in_range("settle_s", data["settle_s"], 0.0, MAX_RUN_DURATION_S, where)
    geometry = geometry_from_spec(data["geometry"], path)
    method = distribution(data, where)
    is_redundant = redundant(data, where)
    trajectory = trajectory_from_spec(data["trajectory"], geometry, f"{where}: trajectory")
    # before any sample is made: bounds the plan's and the record's memory
    duration = check_run_length(trajectory.duration_s + settle, rate, where,
                                "run duration (trajectory + settle_s) [s]")
    dt = control_period_s(rate)
    located(f"{where}: trajectory", lambda: trajectory.check(geometry, dt))
    located(f"{where}: trajectory", lambda: trajectory.check_slider_rates(geometry, *slider_rate_limits(), dt))
    t = trajectory.times(dt)
    check_twist(t, trajectory.sample(t)[0], f"{where}: trajectory")
    plant = plant_config_from_scenario(data, where, duration_s=duration)
    return RobotScenario(name=path.stem, source=where, description=str(data["description"]).strip(),
                         geometry=geometry, trajectory=trajectory, control_rate_hz=rate, settle_s=settle,
                         distribution=method, redundant=is_redundant, plant_config=plant)


def robot_scenario_from_dict(data: dict, path: Path) -> RobotScenario:
    """Validate a whole robot scenario; each package parses its own sections (the DSP's
    ``link`` last: its delay is checked against the run's length)."""
    scenario = _robot_scenario(data, path)
    n_steps = int(math.floor(scenario.duration_s * scenario.control_rate_hz + 1e-9)) + 1
    return scenario.with_changes(link=link_params(data.get("link"), str(path), scenario.control_rate_hz, n_steps))
