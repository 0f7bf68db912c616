"""The choices every run of a robot scenario takes, on either engine, and their checks.

:data:`POSITION_CONTROLLERS`, :data:`FORCE_CONTROLLERS`, :data:`DEFAULT_SCENARIO`, the
load-cell noise bound of the plant node's schema (:func:`noise_std_limit_N`) and the
checks :func:`check_controllers` and :func:`check_noise_std` (InputError naming the
value and what is allowed), shared by ``pusupu simulate``, ``pusupu run``, ``pusupu
compare`` and the API.
"""

from __future__ import annotations

from pusupu_common.validation import in_range, one_of
from pusupu_plant_sim.plant_params import SCHEMA as PLANT_SCHEMA

POSITION_CONTROLLERS = ("three_loop", "imc")
FORCE_CONTROLLERS = ("pi", "fuzzy_pid", "fofpid")
DEFAULT_SCENARIO = "dou_circle"


def noise_std_limit_N() -> float:
    """The largest load-cell noise an option takes [N, 1 sigma]: the plant node's declared
    range (one bound for simulate, run, compare and a run-time change)."""
    return PLANT_SCHEMA["load_cell_noise_std_N"].range[1]


def check_controllers(position_controller: str, force_controller: str) -> None:
    """InputError unless both are controllers a run has (the names listed)."""
    one_of("position_controller", position_controller, POSITION_CONTROLLERS)
    one_of("force_controller", force_controller, FORCE_CONTROLLERS)


def check_noise_std(load_cell_noise_std_N: float | None) -> float | None:
    """The load-cell noise override [N, 1 sigma] in [0, :func:`noise_std_limit_N`], or None
    (the scenario's); the parameter's negative values mean "the scenario's" and are no
    option value."""
    if load_cell_noise_std_N is None:
        return None
    return in_range("--load-cell-noise-std", load_cell_noise_std_N, 0.0, noise_std_limit_N())
