"""The planner's sections of a scenario file: ``geometry`` and ``trajectory``.

A scenario YAML (see ``pusupu_scenarios.scenario``) is read by several packages,
each parsing its own sections: this module turns the ``geometry`` value and the
``trajectory`` mapping into a :class:`Geometry` and a :class:`PoseTrajectory`.
Strict: unknown or missing keys are errors naming the file and the key.

``trajectory`` forms::

    {type: dou_circle, diameter_m: 0.2, acceleration_m_s2: 0.25, mean_speed_m_s: 0.125}
    {type: waypoints, times_s: [0, 1, ...], poses: [[x, y, z, alpha, beta, gamma], ...]}

A trajectory longer than ``pusupu_common.timebase.MAX_RUN_DURATION_S`` is refused
here, before any sample is made (a 1e300 m circle or a 1e-12 m/s mean speed).
"""

from __future__ import annotations

from pathlib import Path

from pusupu_common.config import check_keys
from pusupu_common.timebase import MAX_RUN_DURATION_S
from pusupu_common.validation import InputError, in_range, located, one_of

from .geometry import Geometry
from .trajectory import DouCircle, PoseTrajectory, WaypointTrajectory

TRAJECTORY_TYPES = ("dou_circle", "waypoints")


def geometry_from_spec(value, scenario_path: Path) -> Geometry:
    """``default`` or a path to a geometry YAML (relative paths: to the scenario file)."""
    if value == "default":
        return Geometry.default()
    if not isinstance(value, str):
        raise InputError("geometry", value, "'default' or a path to a geometry YAML", str(scenario_path))
    path = Path(value)
    if not path.is_absolute():
        path = Path(scenario_path).parent / path
    return Geometry.from_yaml(path)


def trajectory_from_spec(spec, geometry: Geometry, where: str) -> PoseTrajectory:
    trajectory = _trajectory(spec, geometry, where)
    if not trajectory.duration_s <= MAX_RUN_DURATION_S:
        raise InputError("trajectory duration [s]", trajectory.duration_s,
                         f"at most {MAX_RUN_DURATION_S:g} s (pusupu_common.timebase.MAX_RUN_DURATION_S)", where)
    return trajectory


def _trajectory(spec, geometry: Geometry, where: str) -> PoseTrajectory:
    if not isinstance(spec, dict) or "type" not in spec:
        raise InputError("trajectory", spec, "a mapping with a 'type' (" + " or ".join(TRAJECTORY_TYPES) + ")", where)
    kind = one_of("type", spec["type"], TRAJECTORY_TYPES, where)
    if kind == "dou_circle":
        check_keys(spec, {"type", "diameter_m", "acceleration_m_s2", "mean_speed_m_s"}, where=where)
        # bounded before use: 1e300 would overflow the profile's arithmetic to NaN
        in_range("diameter_m", spec["diameter_m"], 0.0, 10.0, where, low_open=True)
        in_range("mean_speed_m_s", spec["mean_speed_m_s"], 0.0, 10.0, where, low_open=True)
        in_range("acceleration_m_s2", spec["acceleration_m_s2"], 0.0, 100.0, where, low_open=True)
        return located(where, lambda: DouCircle(geometry, diameter_m=spec["diameter_m"],
                                                accel_m_s2=spec["acceleration_m_s2"],
                                                mean_speed_m_s=spec["mean_speed_m_s"]))
    check_keys(spec, {"type", "times_s", "poses"}, where=where)
    return located(where, lambda: WaypointTrajectory(spec["times_s"], spec["poses"]))
