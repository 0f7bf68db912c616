"""The ``plant`` node's parameters (no ROS): the schema ``schema/plant.yaml``, declared
by the node, checked by ``pusupu run``.

Besides the node's own settings, the plant's physical constants are parameters of the
node, with their defaults in the schema: ``model.<section>.<key>`` (compliance, encoder,
load cell, friction, integration, the internal-force limit: what
:func:`pusupu_plant_sim.plant.plant_config_from_dict` takes, :func:`model_config`) and
``drive.<key>``, ``drive.modes`` (the six servo drives: :func:`drive_config`). All are
read-only; a scenario's sections override them for a run, in the graph and in the
in-process engine alike.
"""

from typing import Any, Mapping

from pusupu_common.param_schema import load_schema

SCHEMA = load_schema("pusupu_plant_sim", "plant")

MODEL_PREFIX = "model."
DRIVE_PREFIX = "drive."
DRIVE_MODES = "drive.modes"


def _nested(prefix: str, values: Mapping[str, Any]) -> dict:
    out: dict = {}
    for name, p in SCHEMA.params.items():
        if name.startswith(prefix) and name != DRIVE_MODES:
            *path, key = name[len(prefix):].split(".")
            d = out
            for k in path:
                d = d.setdefault(k, {})
            d[key] = values.get(name, p.default)
    return out


def model_config(values: Mapping[str, Any] | None = None) -> dict:
    """The plant model's constants as a nested mapping (``{"compliance": {...},
    "friction": {"rail": {...}, ...}, "omega_dt_max": ..., ...}``) from a node's parameter
    values by full name (missing ones, or ``values`` None: the schema's defaults)."""
    return _nested(MODEL_PREFIX, values or {})


def drive_config(values: Mapping[str, Any] | None = None) -> dict:
    """``{"drive": {key: value}, "modes": [...]}`` of the six drives, as :func:`model_config`."""
    values = values or {}
    return {"drive": _nested(DRIVE_PREFIX, values), "modes": list(values.get(DRIVE_MODES, SCHEMA.default(DRIVE_MODES)))}
