"""Scenario files without the models: where the shipped ones are, which file a name
means, a file's ``kind``, and the top-level robot keys that say what a run was
(``control_rate_hz``, ``distribution``, ``redundant``), each checked here once.

:mod:`pusupu_scenarios.scenario` builds a whole scenario on top of these (geometry,
trajectory, plant: numba and scipy); reading a run back (``pusupu analyze``) needs
only this module.
"""

from __future__ import annotations

from importlib import resources
from pathlib import Path

from pusupu_common.config import read_yaml
from pusupu_common.timebase import CONTROL_RATE_RANGE_HZ
from pusupu_common.validation import InputError, in_range, one_of
from pusupu_dynamics.checks import PLANNER_METHODS

KINDS = ("robot", "single_axis")


def scenario_dir() -> Path:
    return Path(str(resources.files("pusupu_scenarios") / "config" / "scenarios"))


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


def control_rate_hz(data: dict, where: str) -> float:
    """A robot scenario's ``control_rate_hz`` [Hz], within CONTROL_RATE_RANGE_HZ."""
    return in_range("control_rate_hz", data["control_rate_hz"], *CONTROL_RATE_RANGE_HZ, where)


def distribution(data: dict, where: str) -> str:
    """A robot scenario's ``distribution``: one of the planner's methods."""
    return one_of("distribution", data["distribution"], PLANNER_METHODS, where)


def redundant(data: dict, where: str) -> bool:
    """A robot scenario's ``redundant``: true or false (false: branch 6 disconnected)."""
    if not isinstance(data["redundant"], bool):
        raise InputError("redundant", data["redundant"], "true or false", where)
    return data["redundant"]
