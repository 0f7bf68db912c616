"""The small robot scenarios the tests run: one short move, written once.

``TINY``: 0.3 s of sim time at 1 kHz (0.25 s of move, 0.05 s of settling): a move of
10 mm, 5 mm and 5 mrad, within the drives' slider acceleration (a quintic peaks at
5.77 d / T^2), with a noisy load cell of a fixed seed. ``tiny(**changes)`` is a copy
with some keys changed; ``write_scenario(folder, **changes)`` writes one as YAML.
``SHORT``: TINY cut to 0.2 s (a 5 mm move in 0.15 s), for the tests that run a command
many times and check what it writes rather than what the run did.
"""
from __future__ import annotations

import copy
from pathlib import Path

import yaml

#: the move: 0.25 s from the home pose
MOVE = {"type": "waypoints", "times_s": [0.0, 0.25],
        "poses": [[0.0, 0.0, 0.30, 0.0, 0.0, 0.0], [0.01, 0.005, 0.30, 0.0, 0.005, 0.0]]}
TINY = {
    "kind": "robot", "description": "test run: 0.3 s", "control_rate_hz": 1000, "settle_s": 0.05,
    "geometry": "default", "distribution": "wls", "redundant": True,
    "trajectory": MOVE,
    "load_cell": {"noise_std_N": 0.5, "seed": 3},
}
TINY_STEPS = 301           # 0 .. 0.300 s at 1 kHz
SHORT = {**TINY, "description": "test run: 0.2 s",
         "trajectory": {"type": "waypoints", "times_s": [0.0, 0.15],
                        "poses": [[0.0, 0.0, 0.30, 0.0, 0.0, 0.0], [0.005, 0.0, 0.30, 0.0, 0.0, 0.0]]}}
SHORT_STEPS = 201          # 0 .. 0.200 s at 1 kHz
# no noise, no filter, no drift, 20 bits (0.0048 N steps): what the load cell reads is the branch force
IDEAL_LOAD_CELL = {"noise_std_N": 0.0, "bandwidth_hz": 0.0, "bias_drift_N_s": 0.0, "bits": 20}


def tiny(base: dict = TINY, **changes) -> dict:
    """A copy of ``base`` (TINY, or SHORT; nested values copied too) with the top-level
    keys ``changes`` set."""
    data = copy.deepcopy(base)
    data.update(copy.deepcopy(changes))
    return data


def write_scenario(folder: Path, name: str = "tiny", base: dict = TINY, **changes) -> Path:
    """``tiny(base, **changes)`` written to ``folder/<name>.yaml``; that path."""
    path = Path(folder) / f"{name}.yaml"
    path.write_text(yaml.safe_dump(tiny(base, **changes), sort_keys=False))
    return path
