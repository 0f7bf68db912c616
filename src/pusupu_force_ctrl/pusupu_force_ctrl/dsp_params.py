"""The ``dsp`` node's parameters (no ROS): declared by the node, checked by ``pusupu run``.

Besides the node's own settings, every entry of ``config/force_controllers.yaml`` is a
parameter ``<section>.<key>`` (``fofpid.k_p``, ``common.torque_limit_Nm``, ...) whose
default is read from that file (the one source of the values; this table adds the
description, the range and whether it may change while running). The node builds the
selected controller from these parameters (:func:`controller_overrides`), and so does
the in-process engine with a run's ``--set`` values, so both run the same gains.

While running, only the integral-type and proportional-type weights may change
(``pi.kp_Nm_per_N``, ``pi.ki_Nm_per_Ns``, ``fuzzy_pid.k_p``, ``fuzzy_pid.k_i``,
``fofpid.k_i``; applied bumplessly, :meth:`ForceController.retune`); the others shape a
filter, the fuzzy surface or the comparison and are read-only, the reason in their
description.
"""

from typing import Any, Mapping

from pusupu_common.params import Param, Schema, config_param, controller_role_params, section_values

from .factory import CONTROLLERS, load_config
from .fofpid import METHODS
from .role import MAX_DELAY_S

_CFG = load_config()
_BIG = 1.0e6
_GAIN = (0.0, _BIG)
_SCALING = "a scaling factor of the fuzzy surface's inputs or output (the surface is fixed)"
_SURFACE = "the fuzzy surface is precomputed at configuration"
_FILTER = "the fractional operators' filters are built at configuration"
_COMPARE = "the same for every controller compared"
_FOFPID_P = "its step could not be taken up by the fractional integral, whose state can be rescaled but not offset"


def _g(name: str, type: str, description: str, range=None, fixed: str | None = None, **kw) -> Param:
    return config_param(_CFG, name, type, description, range=range, fixed=fixed, **kw)


def _fuzzy(c: str, ec_unit: str, i_unit: str, p_fixed: str | None) -> list[Param]:
    return [
        _g(f"{c}.k_e_per_N", "double", "K_e, error scaling [1/N]", (1e-12, _BIG), _SCALING),
        _g(f"{c}.k_ec", "double", f"K_ec, error-rate scaling [{ec_unit}]", _GAIN, _SCALING),
        _g(f"{c}.k_u_Nm", "double", "K_u, output scaling [N m]", (1e-12, _BIG), _SCALING),
        _g(f"{c}.k_p", "double", "K_P, weight of du in the command [-]", _GAIN, p_fixed),
        _g(f"{c}.k_i", "double", f"K_I, weight of the integral of du [{i_unit}] (> 0 to change it while running)",
           _GAIN),
    ]


GAINS: list[Param] = [
    _g("common.feedforward_gain", "double", "weight of the static feedforward F_ref lead / (2 pi) (1 full, 0 off)",
       (0.0, 10.0), _COMPARE),
    _g("common.torque_limit_Nm", "double", "torque command clamp [N m] (anti-windup acts here)", (1e-9, _BIG),
       _COMPARE),
    _g("common.fuzzy_grid_points", "integer", "nodes per axis of the precomputed fuzzy surface (1 + a multiple "
       "of 12)", (13, 100_000), _SURFACE),
    _g("pi.kp_Nm_per_N", "double", "PI proportional gain [N m / N]", _GAIN),
    _g("pi.ki_Nm_per_Ns", "double", "PI integral gain [N m / (N s)] (> 0 to change it while running)", _GAIN),
    *_fuzzy("fuzzy_pid", "s/N", "1/s", None),
    _g("fuzzy_pid.ec_filter_tau_s", "double", "low-pass time constant on ec = de/dt [s]; 0: none", (0.0, _BIG),
       "a filter's coefficients are set at configuration"),
    *_fuzzy("fofpid", "s^mu/N", "1/s^lambda", _FOFPID_P),
    _g("fofpid.lambda_order", "double", "order lambda of the fractional integral s^-lambda, in (0, 1)",
       (0.0, 1.0), "a filter order: " + _FILTER),
    _g("fofpid.mu_order", "double", "order mu of the fractional derivative s^mu, in (0, 1)", (0.0, 1.0),
       "a filter order: " + _FILTER),
    _g("fofpid.method", "string", "approximation of the fractional operators", choices=METHODS,
       fixed=_FILTER),
    _g("fofpid.band_rad_s", "double_array", "Oustaloup band [w_b, w_h] [rad/s]", (1e-9, _BIG), _FILTER, length=2),
    _g("fofpid.n", "integer", "Oustaloup order N (2N+1 zero/pole pairs)", (1, 100), _FILTER),
    _g("fofpid.b", "double", "improved Oustaloup filter constant b", (1e-9, _BIG), _FILTER),
    _g("fofpid.d", "double", "improved Oustaloup filter constant d", (1e-9, _BIG), _FILTER),
    _g("fofpid.prewarp_rad_s", "double", "bilinear prewarp frequency [rad/s]; 0: plain Tustin", (0.0, _BIG),
       _FILTER),
    _g("fofpid.gl_memory_samples", "integer", "memory length of the Grunwald-Letnikov operators [samples] "
       "(method grunwald_letnikov)", (1, 10_000_000), _FILTER),
]

SCHEMA = Schema("dsp", [
    Param("controller", "string", "fofpid", "force controller of branch 6", choices=tuple(CONTROLLERS),
          read_only=True),
    Param("redundant", "bool", True, "false: branch 6 disconnected, zero torque", read_only=True),
    Param("link_delay_s", "double", 0.0, "PMAC -> DSP setpoint link: transport delay [s] (the scenario's "
          "link.delay_s), applied in the nearest whole number of control periods (the rounding is logged "
          "at configuration)", range=(0.0, MAX_DELAY_S), read_only=True),
    Param("setpoint_hold_periods", "integer", 1, "PMAC -> DSP setpoint link: a new setpoint every n control "
          "periods (control rate / the scenario's link.setpoint_rate_hz)", range=(1, 1_000_000), read_only=True),
    *controller_role_params(),
    *GAINS,
])

GAIN_NAMES = tuple(p.name for p in GAINS)


def controller_overrides(controller: str, values: Mapping[str, Any]) -> dict:
    """The factory's overrides (``make_force_controller``) of ``controller`` from a node's
    parameter values by full name (missing ones: the defaults): its section and ``common``."""
    out = section_values(SCHEMA, "common", values)
    if controller == "pi":
        out.pop("fuzzy_grid_points")           # the PI has no fuzzy surface
    out.update(section_values(SCHEMA, controller, values))
    return out


def gains_used(controller: str, values: Mapping[str, Any]) -> dict:
    """``{"controller", "values"}``: every setting the controller ran with, by parameter name."""
    prefixes = ("common.", f"{controller}.")
    vals = {n: values.get(n, SCHEMA.default(n)) for n in GAIN_NAMES if n.startswith(prefixes)}
    if controller == "pi":
        vals.pop("common.fuzzy_grid_points")
    return {"controller": controller, "values": vals}


def retunable(controller: str) -> tuple[str, ...]:
    """The parameters of ``controller`` that may change while it runs."""
    return tuple(f"{controller}.{g}" for g in CONTROLLERS[controller].retunable())


def refuse_change(controller: str, name: str, value: Any) -> str | None:
    """Why parameter ``name`` may not change to ``value`` while ``controller`` runs, or None.
    (The read-only ones are refused by ROS already, with their reason in the description.)"""
    if name not in retunable(controller):
        return (f"{name}: not a gain of the running controller {controller} that may change while it runs "
                f"(those: {', '.join(retunable(controller))})")
    if name == f"{controller}.{CONTROLLERS[controller].integral_gain}" and not value > 0.0:
        return f"{name} = {value}: the integral gain must stay > 0 while running (it carries the integral part)"
    return None
