"""Scenarios: named YAML files shipped in ``config/scenarios/``, or a user's own.

Two kinds, told apart by the ``kind`` key:

* ``robot``: the whole 6PUS-UPU (planner, pmac, dsp, plant), loaded here into
  a :class:`RobotScenario`;
* ``single_axis``: one drive with its position controller (Wen Figs. 7-9),
  run by :mod:`pusupu_bringup.single_axis`.

Loading is strict and happens before anything moves: an unknown key, a missing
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
    load_cell: {noise_std_N: 0.0, bias_N: 0.0, resolution_N: 0.01, seed: 1}   # optional keys
    disturbances:                    # optional
      load_torque_steps: [{axis: 1, time_s: 2.0, torque_Nm: 5.0}]
      inertia_changes: [{axis: 1, time_s: 0.0, inertia_kg_m2: 5.5e-3}]
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from importlib import resources
from pathlib import Path

from pusupu_common.config import check_keys, read_yaml
from pusupu_common.validation import InputError, in_range, non_negative, one_of
from pusupu_dynamics.geometry import Geometry
from pusupu_dynamics.planner import PLANNER_METHODS
from pusupu_dynamics.trajectory import DouCircle, PoseTrajectory, WaypointTrajectory
from pusupu_plant_sim.plant import InertiaChange, LoadTorqueStep, PlantConfig, default_plant_config
from pusupu_plant_sim.sensors import LoadCellParams

KINDS = ("robot", "single_axis")
ROBOT_REQUIRED = {"kind", "description", "control_rate_hz", "settle_s", "geometry", "trajectory",
                  "distribution", "redundant"}
ROBOT_OPTIONAL = {"load_cell", "disturbances"}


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

    @property
    def duration_s(self) -> float:
        return self.trajectory.duration_s + self.settle_s

    def with_changes(self, **changes) -> "RobotScenario":
        return dataclasses.replace(self, **changes)


def scenario_dir() -> Path:
    return Path(str(resources.files("pusupu_bringup") / "config" / "scenarios"))


def shipped_scenarios() -> list[str]:
    return sorted(p.stem for p in scenario_dir().glob("*.yaml"))


def resolve(name_or_path: str) -> Path:
    """A shipped scenario's name or a path to a user's YAML file."""
    candidate = Path(name_or_path)
    if candidate.suffix in (".yaml", ".yml") or candidate.exists():
        if not candidate.is_file():
            raise InputError("--scenario", name_or_path, "an existing YAML file or one of: "
                             + ", ".join(shipped_scenarios()))
        return candidate
    shipped = scenario_dir() / f"{name_or_path}.yaml"
    if not shipped.is_file():
        raise InputError("--scenario", name_or_path, "a path to a YAML file or one of: "
                         + ", ".join(shipped_scenarios()))
    return shipped


def scenario_kind(path: Path) -> tuple[str, dict]:
    data = read_yaml(path)
    if "kind" not in data:
        raise InputError("key 'kind'", "missing", "one of " + ", ".join(KINDS), str(path))
    one_of("kind", data["kind"], KINDS, str(path))
    return data["kind"], data


def load_robot_scenario(name_or_path: str) -> RobotScenario:
    path = resolve(name_or_path)
    kind, data = scenario_kind(path)
    if kind != "robot":
        raise InputError("kind", kind, "'robot' for the full robot (this file is a single-axis test)", str(path))
    return robot_scenario_from_dict(data, path)


def robot_scenario_from_dict(data: dict, path: Path) -> RobotScenario:
    where = str(path)
    check_keys(data, ROBOT_REQUIRED, ROBOT_OPTIONAL, where=where)
    rate = in_range("control_rate_hz", data["control_rate_hz"], 10.0, 20000.0, where)
    settle = non_negative("settle_s", data["settle_s"], where)
    geometry = _geometry(data["geometry"], path)
    distribution = one_of("distribution", data["distribution"], PLANNER_METHODS, where)
    redundant = data["redundant"]
    if not isinstance(redundant, bool):
        raise InputError("redundant", redundant, "true or false", where)
    trajectory = _trajectory(data["trajectory"], geometry, f"{where}: trajectory")
    trajectory.check(geometry, 1.0 / rate)
    plant = default_plant_config()
    if "load_cell" in data:
        cell = data["load_cell"]
        check_keys(cell, set(), {"noise_std_N", "bias_N", "resolution_N", "seed"}, where=f"{where}: load_cell")
        plant = dataclasses.replace(plant, load_cell=_wrap(lambda: dataclasses.replace(plant.load_cell, **cell),
                                                           f"{where}: load_cell"))
    steps, changes = (), ()
    if "disturbances" in data:
        dist = data["disturbances"]
        check_keys(dist, set(), {"load_torque_steps", "inertia_changes"}, where=f"{where}: disturbances")
        steps = tuple(_entries(dist.get("load_torque_steps", []), LoadTorqueStep,
                               {"axis", "time_s", "torque_Nm"}, f"{where}: disturbances.load_torque_steps"))
        changes = tuple(_entries(dist.get("inertia_changes", []), InertiaChange,
                                 {"axis", "time_s", "inertia_kg_m2"}, f"{where}: disturbances.inertia_changes"))
    plant = dataclasses.replace(plant, branch6_connected=redundant, load_torque_steps=steps,
                                inertia_changes=changes)
    return RobotScenario(name=path.stem, source=where, description=str(data["description"]).strip(),
                         geometry=geometry, trajectory=trajectory, control_rate_hz=rate, settle_s=settle,
                         distribution=distribution, redundant=redundant, plant_config=plant)


def _wrap(make, where):
    try:
        return make()
    except InputError as exc:
        raise InputError(exc.quantity, exc.value, exc.allowed, where) from None
    except TypeError as exc:
        raise InputError("keys", str(exc), "the documented keys", where) from None


def _entries(items, cls, keys, where):
    if not isinstance(items, list):
        raise InputError("value", items, "a list of mappings", where)
    out = []
    for i, item in enumerate(items):
        check_keys(item, keys, where=f"{where}[{i}]")
        out.append(_wrap(lambda: cls(**item), f"{where}[{i}]"))
    return out


def _geometry(value, path: Path) -> Geometry:
    if value == "default":
        return Geometry.default()
    if not isinstance(value, str):
        raise InputError("geometry", value, "'default' or a path to a geometry YAML", str(path))
    geometry_path = Path(value)
    if not geometry_path.is_absolute():
        geometry_path = path.parent / geometry_path
    return Geometry.from_yaml(geometry_path)


def _trajectory(spec, geometry: Geometry, where: str) -> PoseTrajectory:
    if not isinstance(spec, dict) or "type" not in spec:
        raise InputError("trajectory", spec, "a mapping with a 'type' (dou_circle or waypoints)", where)
    kind = one_of("type", spec["type"], ("dou_circle", "waypoints"), where)
    if kind == "dou_circle":
        check_keys(spec, {"type", "diameter_m", "acceleration_m_s2", "mean_speed_m_s"}, where=where)
        return _wrap(lambda: DouCircle(geometry, diameter_m=spec["diameter_m"],
                                       accel_m_s2=spec["acceleration_m_s2"],
                                       mean_speed_m_s=spec["mean_speed_m_s"]), where)
    check_keys(spec, {"type", "times_s", "poses"}, where=where)
    return _wrap(lambda: WaypointTrajectory(spec["times_s"], spec["poses"]), where)
