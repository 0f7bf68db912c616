"""Build a force controller by name from the shipped YAML, with overrides.

``config/force_controllers.yaml`` has one section per controller (``pi``,
``fuzzy_pid``, ``fofpid``) and a ``common`` section shared by all. The keys of
a section are exactly the keyword arguments of that controller's constructor,
so a tuner can pass candidate parameters as ``overrides`` (a flat mapping of
keys from the controller's section or from ``common``). The screw lead of the
feedforward (``lead_m``) is drive 6's, from the drives' data (one source,
:func:`pusupu_common.config.drive_value`), not a key of this file.
"""

from __future__ import annotations

from typing import Any, Mapping

from pusupu_common.config import check_keys, drive_value, read_yaml, shipped_yaml
from pusupu_common.validation import InputError, one_of

from .base import ForceController
from .fofpid import FOFPIDForceController
from .fuzzy_pid import FuzzyPIDForceController
from .pi import PIForceController

CONFIG_FILE = "force_controllers.yaml"

CONTROLLERS: dict[str, type[ForceController]] = {
    "pi": PIForceController,
    "fuzzy_pid": FuzzyPIDForceController,
    "fofpid": FOFPIDForceController,
}

COMMON_KEYS = frozenset({"feedforward_gain", "torque_limit_Nm", "fuzzy_grid_points"})
SECTION_KEYS = {
    "pi": frozenset({"kp_Nm_per_N", "ki_Nm_per_Ns"}),
    "fuzzy_pid": frozenset({"k_e_per_N", "k_ec", "k_u_Nm", "k_p", "k_i", "ec_filter_tau_s"}),
    "fofpid": frozenset({"k_e_per_N", "k_ec", "k_u_Nm", "k_p", "k_i", "lambda_order", "mu_order", "method",
                         "band_rad_s", "n", "b", "d", "prewarp_rad_s", "gl_memory_samples"}),
}
#: common keys a controller does not take (the PI has no fuzzy surface)
_UNUSED_COMMON = {"pi": {"fuzzy_grid_points"}}


def load_config(path=None) -> dict:
    """The force-controller YAML (shipped one unless ``path``), keys checked."""
    data = shipped_yaml("pusupu_force_ctrl", CONFIG_FILE) if path is None else read_yaml(path)
    where = str(path) if path is not None else CONFIG_FILE
    check_keys(data, {"common", *CONTROLLERS}, where=where)
    check_keys(data["common"], COMMON_KEYS, where=f"{where}: common")
    for name, keys in SECTION_KEYS.items():
        check_keys(data[name], keys, where=f"{where}: {name}")
    return data


def controller_parameters(name: str, overrides: Mapping[str, Any] | None = None, config_path=None) -> dict:
    """Constructor keyword arguments (without dt_s) of controller ``name``: YAML + overrides."""
    one_of("force controller", name, CONTROLLERS, "make_force_controller")
    data = load_config(config_path)
    params = {k: v for k, v in data["common"].items() if k not in _UNUSED_COMMON.get(name, ())}
    params.update(data[name])
    params["lead_m"] = drive_value("screw_lead_m")
    if overrides:
        allowed = set(params)
        for key in overrides:
            if key not in allowed:
                raise InputError(f"override key {key!r}", overrides[key],
                                 f"a parameter of {name}: " + ", ".join(sorted(allowed)), "make_force_controller")
        params.update(overrides)
    return params


def make_force_controller(name: str, dt_s: float, overrides: Mapping[str, Any] | None = None,
                          config_path=None) -> ForceController:
    """A controller ``name`` in {pi, fuzzy_pid, fofpid} for control period ``dt_s`` [s].

    Parameters come from the shipped YAML (or ``config_path``), then ``overrides``;
    unknown names or keys raise InputError.
    """
    params = controller_parameters(name, overrides, config_path)
    return CONTROLLERS[name](dt_s=dt_s, **params)
