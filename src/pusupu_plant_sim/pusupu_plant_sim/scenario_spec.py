"""The plant's sections of a scenario file: ``redundant``, ``load_cell``, ``friction``
and ``disturbances`` (see ``pusupu_scenarios.scenario`` for the whole file).

Strict: unknown or missing keys are errors naming the file and the key::

    redundant: true                  # false: branch 6 disconnected
    load_cell: {noise_std_N: 0.0, bias_N: 0.0, range_N: 2500.0, bits: 16, seed: 1,    # any subset
                bandwidth_hz: 200.0, filter_order: 2, damping_ratio: 0.707, bias_drift_N_s: 0.0}
    friction:                        # any subset; each number may be a list of six (branches 1-6)
      enabled: true
      rail: {coulomb_N: 10.0, breakaway_N: 13.0, viscous_N_s_m: 50.0}
      screw: {coulomb_Nm: 0.15, breakaway_Nm: 0.2, viscous_Nm_s_rad: 1.0e-4}
      stribeck_velocity_m_s: 0.005
    disturbances:
      load_torque_steps: [{axis: 1, time_s: 2.0, torque_Nm: 5.0}]
      inertia_changes: [{axis: 1, time_s: 0.0, inertia_kg_m2: 5.5e-3}]

Physical bounds (refused beyond them, naming the key): a load torque within
+-MAX_LOAD_TORQUE_NM (Wen's step is 20 N m, 20 times what drive 6 can give),
an inertia in (0, MAX_INERTIA_KG_M2], a disturbance time inside the run
[0, duration), a load-cell bias and noise within the plant's internal-force
limit (``branch_force_limit_N``, 3000 N: a reading beyond it stops the run), a range
in (0, MAX_RANGE_N], whole ``bits`` in [0, MAX_BITS] and the quantum they give,
2 range_N / 2^bits, at most MAX_LOAD_CELL_RESOLUTION_N.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

from pusupu_common.config import check_keys, read_yaml
from pusupu_common.validation import InputError, in_range, integer, located
from pusupu_dynamics.planner import initial_setpoint
from pusupu_dynamics.scenario_spec import geometry_from_spec, trajectory_from_spec

from .drive import default_drive_params
from .plant import LOAD_CELL_KEYS, InertiaChange, LoadTorqueStep, Plant, PlantConfig, default_plant_config
from .friction import KEYS as FRICTION_KEYS, RAIL_KEYS, SCREW_KEYS, FrictionParams
from .sensors import MAX_BITS, MAX_RANGE_N

#: largest load-torque disturbance on a motor shaft [N m] (single-axis scenarios too)
MAX_LOAD_TORQUE_NM = 100.0
#: largest rotor + screw inertia [kg m^2] (the drive's own is 6.2e-3)
MAX_INERTIA_KG_M2 = 1.0
#: coarsest load-cell quantum [N] (2 range_N / 2^bits)
MAX_LOAD_CELL_RESOLUTION_N = 100.0


def slider_rate_limits() -> tuple[float, float]:
    """What the shipped drive (the plant schema's drive.*) can give a slider: speed [m/s] at its
    speed limit, and acceleration [m/s^2] of the unloaded rotor at its current limit (a
    loaded one gets less, so a trajectory beyond this is out of reach for certain)."""
    p = default_drive_params()
    speed = p.speed_limit_rad_s * p.screw_m_per_rad
    accel = p.current_limit_A * p.torque_constant_Nm_A / p.inertia_kg_m2 * p.screw_m_per_rad
    return speed, accel


def _entries(items, cls, keys, where, bounds, duration_s):
    if not isinstance(items, list):
        raise InputError("value", items, "a list of mappings", where)
    out = []
    for i, item in enumerate(items):
        here = f"{where}[{i}]"
        check_keys(item, keys, where=here)
        # inside the run: a step before 0 or after the end is a mistake, not a no-op
        if duration_s is not None:
            in_range("time_s", item["time_s"], 0.0, duration_s, here, high_open=True)
        else:
            in_range("time_s", item["time_s"], 0.0, float("inf"), here)
        for key, (low, high, low_open) in bounds.items():
            in_range(key, item[key], low, high, here, low_open=low_open)
        out.append(located(here, lambda: cls(**item)))
    return tuple(out)


def plant_config_from_scenario(data: dict, where: str, duration_s: float | None = None) -> PlantConfig:
    """The PlantConfig a scenario asks for: the plant schema's model.* defaults plus its sections.
    With ``duration_s`` (the run's), disturbance times must fall inside [0, duration_s)."""
    redundant = data.get("redundant", True)
    if not isinstance(redundant, bool):
        raise InputError("redundant", redundant, "true or false", where)
    plant = default_plant_config()
    plant, data = _phenomena(plant, data, where)
    if "load_cell" in data:
        cell = data["load_cell"]
        check_keys(cell, set(), {"noise_std_N", "bias_N", "range_N", "bits", "seed"}, where=f"{where}: load_cell")
        limit = plant.branch_force_limit_N
        for key, low in (("bias_N", -limit), ("noise_std_N", 0.0)):
            if key in cell:
                in_range(key, cell[key], low, limit, f"{where}: load_cell")
        if "range_N" in cell:
            in_range("range_N", cell["range_N"], 0.0, MAX_RANGE_N, f"{where}: load_cell", low_open=True)
        if "bits" in cell:
            integer("bits", cell["bits"], 0, MAX_BITS, f"{where}: load_cell")
        load_cell = located(f"{where}: load_cell", lambda: dataclasses.replace(plant.load_cell, **cell))
        if load_cell.resolution_N > MAX_LOAD_CELL_RESOLUTION_N:
            raise InputError("quantum 2 range_N / 2^bits [N]", load_cell.resolution_N,
                             f"at most {MAX_LOAD_CELL_RESOLUTION_N:g} N (range_N {load_cell.range_N:g} N, "
                             f"bits {load_cell.bits}: more bits or a smaller range)", f"{where}: load_cell")
        plant = dataclasses.replace(plant, load_cell=load_cell)
    steps, changes = (), ()
    if "disturbances" in data:
        dist = data["disturbances"]
        check_keys(dist, set(), {"load_torque_steps", "inertia_changes"}, where=f"{where}: disturbances")
        steps = _entries(dist.get("load_torque_steps", []), LoadTorqueStep, {"axis", "time_s", "torque_Nm"},
                         f"{where}: disturbances.load_torque_steps",
                         {"torque_Nm": (-MAX_LOAD_TORQUE_NM, MAX_LOAD_TORQUE_NM, False)}, duration_s)
        changes = _entries(dist.get("inertia_changes", []), InertiaChange, {"axis", "time_s", "inertia_kg_m2"},
                           f"{where}: disturbances.inertia_changes",
                           {"inertia_kg_m2": (0.0, MAX_INERTIA_KG_M2, True)}, duration_s)
    return dataclasses.replace(plant, branch6_connected=redundant, load_torque_steps=steps,
                               inertia_changes=changes)


def plant_from_scenario_file(path, control_period_s: float, load_cell_noise_std_N: float | None = None,
                             branch_force_limit_N: float | None = None):
    """The Plant of a scenario file, started as the in-process engine starts it:
    at the trajectory's first pose, in equilibrium with branch 6's first setpoint."""
    path = Path(path)
    data = read_yaml(path)
    for key in ("geometry", "trajectory", "distribution", "redundant"):
        if key not in data:
            raise InputError(f"key {key!r}", "missing", "it is required", str(path))
    geometry = geometry_from_spec(data["geometry"], path)
    trajectory = trajectory_from_spec(data["trajectory"], geometry, f"{path}: trajectory")
    config = plant_config_from_scenario(data, str(path))
    if branch_force_limit_N is not None:
        config = dataclasses.replace(config, branch_force_limit_N=branch_force_limit_N)
    plant = start_plant(geometry, trajectory, data["distribution"], config, control_period_s, load_cell_noise_std_N)
    return plant, trajectory, data


def start_plant(geometry, trajectory, distribution: str, config, control_period_s: float,
                load_cell_noise_std_N: float | None = None):
    """The one way a run's Plant is made (in-process engine and plant node alike): at the
    trajectory's first pose, in equilibrium with branch 6's first setpoint."""
    q0, force6_0 = initial_setpoint(geometry, trajectory, distribution, config.branch6_connected)
    plant = Plant(geometry, q0, control_period_s, config, initial_branch_force_6_N=force6_0)
    if load_cell_noise_std_N is not None:
        plant.set_load_cell_noise(load_cell_noise_std_N)
    return plant


# -- plant phenomena (friction, the load cell's dynamics): docs/design.md §7.4, §7.6 --
def friction_from_scenario(section, base: FrictionParams, where: str) -> FrictionParams:
    """The scenario's ``friction`` section (any subset of the plant model's friction keys) over ``base``."""
    if not isinstance(section, dict):
        raise InputError("friction", section, "a mapping with keys " + ", ".join(sorted(FRICTION_KEYS)), where)
    check_keys(section, set(), FRICTION_KEYS, where=f"{where}: friction")
    changes = {}
    if "enabled" in section:
        changes["enabled"] = section["enabled"]
    if "stribeck_velocity_m_s" in section:
        changes["stribeck_velocity_m_s"] = section["stribeck_velocity_m_s"]
    for part, keys in (("rail", RAIL_KEYS), ("screw", SCREW_KEYS)):
        if part in section:
            sub = section[part]
            if not isinstance(sub, dict):
                raise InputError(f"friction.{part}", sub, "a mapping with keys " + ", ".join(sorted(keys)), where)
            check_keys(sub, set(), keys, where=f"{where}: friction.{part}")
            for key, value in sub.items():
                changes[f"{part}_{key}"] = value
    return located(where, lambda: dataclasses.replace(base, **changes))


LOAD_CELL_DYNAMICS_KEYS = {"bandwidth_hz", "filter_order", "damping_ratio", "bias_drift_N_s"}


def _phenomena(plant: PlantConfig, data: dict, where: str) -> tuple[PlantConfig, dict]:
    """The ``friction`` section and the load cell's dynamics keys applied to ``plant``;
    returns it with ``data`` whose ``load_cell`` keeps only the static keys."""
    if "friction" in data:
        plant = dataclasses.replace(plant, friction=friction_from_scenario(data["friction"], plant.friction, where))
    cell = data.get("load_cell")
    if isinstance(cell, dict):
        check_keys(cell, set(), LOAD_CELL_KEYS, where=f"{where}: load_cell")
        dyn = {k: v for k, v in cell.items() if k in LOAD_CELL_DYNAMICS_KEYS}
        if dyn:
            plant = dataclasses.replace(plant, load_cell=located(
                f"{where}: load_cell", lambda: dataclasses.replace(plant.load_cell, **dyn)))
            data = dict(data, load_cell={k: v for k, v in cell.items() if k not in LOAD_CELL_DYNAMICS_KEYS})
    return plant, data
