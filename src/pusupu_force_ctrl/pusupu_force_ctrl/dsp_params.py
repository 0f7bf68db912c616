"""The ``dsp`` node's parameters (no ROS): the schema ``schema/dsp.yaml``, declared by
the node, checked by ``pusupu run``.

Besides the node's own settings, every entry of ``config/force_controllers.yaml`` is a
parameter ``<section>.<key>`` (``fofpid.k_p``, ``common.torque_limit_Nm``, ...) whose
default is read from that file (the cores read it too; the schema adds the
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

from pusupu_common.param_schema import load_schema, require
from pusupu_common.params import section_values

from .factory import CONTROLLERS, SECTION_KEYS
from .fofpid import METHODS
from .role import MAX_DELAY_S

SCHEMA = load_schema("pusupu_force_ctrl", "dsp")
require(SCHEMA, "controller", choices=tuple(CONTROLLERS))
require(SCHEMA, "fofpid.method", choices=METHODS)
require(SCHEMA, "link_delay_s", range=(0.0, MAX_DELAY_S))

#: the controllers' settings (defaults: config/force_controllers.yaml)
GAINS = [p for p in SCHEMA.params.values() if p.name.partition(".")[0] in ("common", *SECTION_KEYS)]
#: settings of the node's role that the in-process engine takes too (pmac has its limits)
LIMIT_NAMES: tuple[str, ...] = ()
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
