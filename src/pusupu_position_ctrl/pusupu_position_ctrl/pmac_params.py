"""The ``pmac`` node's parameters (no ROS): declared by the node, checked by ``pusupu run``.

Besides the node's own settings, every entry of ``config/position_controllers.yaml`` of
the controllers the node can run is a parameter ``<controller>.<key>`` (``imc.lambda1_s``,
``three_loop.kp_rad_s_per_mm``, ...) whose default is read from that file (the one
source of the values; this table adds the description, the range and the read-only
reason). The node builds the selected controller from these parameters
(:func:`controller_overrides`), and so does the in-process engine with a run's ``--set``
values. All are fixed while running: each shapes the discretized controller and filter
built at configuration.
"""

from typing import Any, Mapping

from pusupu_common.params import Param, Schema, config_param, controller_role_params, section_values

from .base import shipped_config

_CFG = shipped_config()
#: the controllers the pmac node runs (imc_pid is a cross-check of the core only)
NODE_CONTROLLERS = ("three_loop", "imc")
_BIG = 1.0e6
_DISCRETE = "the discrete controller and its filters are computed from it at configuration"


def _g(name: str, description: str, fixed: str = _DISCRETE) -> Param:
    return config_param(_CFG, name, "double", description, range=(1e-12, _BIG), fixed=fixed)


GAINS: list[Param] = [
    _g("three_loop.kp_rad_s_per_mm", "G_APR = K_P, position-loop gain [(rad/s) per mm of slider error]",
       "a P gain of the three-loop baseline, held for the whole run as in Wen Table II"),
    _g("imc.lambda1_s", "2-DOF IMC tracking filter f1 time constant lambda1 [s]"),
    _g("imc.lambda2_s", "2-DOF IMC robustness filter f2 time constant lambda2 [s]"),
    _g("imc.model_K_m_per_rad", "IMC model M(s) = K / (s (T s + 1)): gain K [m/rad]"),
    _g("imc.model_T_s", "IMC model M(s) = K / (s (T s + 1)): time constant T [s]"),
]

SCHEMA = Schema("pmac", [
    Param("controller", "string", "imc", "position controller of axes 1-5", choices=NODE_CONTROLLERS,
          read_only=True),
    Param("inject_nan_at_step", "integer", -1, "TEST ONLY (fault injection): publish a NaN speed command for "
          "axis 1 at this step; -1: never", range=(-1, 100_000_000), read_only=True),
    Param("inject_stall_at_step", "integer", -1, "TEST ONLY (fault injection): stall 0.2 s of wall time before "
          "the command of this step (a late controller); -1: never", range=(-1, 100_000_000), read_only=True),
    *controller_role_params(),
    *GAINS,
])

GAIN_NAMES = tuple(p.name for p in GAINS)


def controller_overrides(controller: str, values: Mapping[str, Any]) -> dict:
    """The overrides of ``make_position_controller`` for ``controller`` from a node's
    parameter values by full name (missing ones: the defaults)."""
    return section_values(SCHEMA, controller, values)


def gains_used(controller: str, values: Mapping[str, Any]) -> dict:
    """``{"controller", "values"}``: every setting the controller ran with, by parameter
    name (with the output clamp, the drive's speed limit, which is no parameter)."""
    from .base import speed_limit_rad_s
    vals = {n: values.get(n, SCHEMA.default(n)) for n in GAIN_NAMES if n.startswith(controller + ".")}
    return {"controller": controller, "values": vals, "speed_limit_rad_s": speed_limit_rad_s()}
