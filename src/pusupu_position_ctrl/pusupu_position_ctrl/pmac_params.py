"""The ``pmac`` node's parameters (no ROS): the schema ``schema/pmac.yaml``, declared by
the node, checked by ``pusupu run``.

Besides the node's own settings, every entry of ``config/position_controllers.yaml`` of
the controllers the node can run is a parameter ``<controller>.<key>`` (``imc.lambda1_s``,
``three_loop.kp_rad_s_per_mm``, ...) whose default is read from that file (the cores
read it too; the schema adds the description, the range and the read-only reason), and
the following-error limits are parameters ``following_error.warning_m`` and
``following_error.fatal_m`` (defaults in the schema: :func:`following_error_limits`). The node builds the selected controller from these parameters
(:func:`controller_overrides`), and so does the in-process engine with a run's ``--set``
values. All are fixed while running: each shapes the discretized controller and filter
built at configuration.
"""

from typing import Any, Mapping

from pusupu_common.param_schema import load_schema, require
from pusupu_common.params import section_values

from .base import speed_limit_rad_s

#: the controllers the pmac node runs (imc_pid is a cross-check of the core only)
NODE_CONTROLLERS = ("three_loop", "imc")

SCHEMA = load_schema("pusupu_position_ctrl", "pmac")
require(SCHEMA, "controller", choices=NODE_CONTROLLERS)

#: the controllers' settings (defaults: config/position_controllers.yaml)
GAINS = [p for p in SCHEMA.params.values() if p.name.partition(".")[0] in NODE_CONTROLLERS]
#: the following-error limits (pusupu_position_ctrl.following_error)
LIMIT_NAMES = ("following_error.warning_m", "following_error.fatal_m")
GAIN_NAMES = tuple(p.name for p in GAINS)


def controller_overrides(controller: str, values: Mapping[str, Any]) -> dict:
    """The overrides of ``make_position_controller`` for ``controller`` from a node's
    parameter values by full name (missing ones: the defaults)."""
    return section_values(SCHEMA, controller, values)


def gains_used(controller: str, values: Mapping[str, Any]) -> dict:
    """``{"controller", "values"}``: every setting the controller ran with, by parameter
    name (with the output clamp, the drive's speed limit, which is no parameter)."""
    vals = {n: values.get(n, SCHEMA.default(n)) for n in GAIN_NAMES if n.startswith(controller + ".")}
    return {"controller": controller, "values": vals, "speed_limit_rad_s": speed_limit_rad_s()}


def following_error_limits(values: Mapping[str, Any]) -> dict:
    """``{"warning_m", "fatal_m"}`` of the following-error check from a node's parameter
    values by full name (missing ones: the schema's defaults)."""
    return section_values(SCHEMA, "following_error", values)
