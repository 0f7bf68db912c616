"""Node parameter schemas read from YAML (no ROS): one file per node, one format.

Each node's parameters are written once, in ``<package>/schema/<node>.yaml``; the
parameters several nodes share are written once in ``pusupu_common/schema/shared.yaml``
and named by the node files. :func:`load_schema` reads a node's file into a
:class:`pusupu_common.params.Schema`, from which everything else is generated: the
node's ROS declarations and descriptors (``Schema.spec()``, declared by
``pusupu_ros.node_base.ManagedNode``), the validation of every value ``pusupu run``
writes (``Schema.check``), the ``--set`` rules (``pusupu_bringup.graph_params``) and the
reference tables of the docs (:func:`markdown_reference`).

A node file::

    node: planner                      # the ROS node name
    description: what the node does    # optional
    reasons:                           # optional: why parameters are fixed for a run
      filter: the filters are built at configuration
    parameters:
      control_rate_hz: shared          # defined in shared.yaml (a parameter or a group)
      duration_s:
        type: double                   # double integer bool string string_array double_array
        default: 1.0
        unit: s                        # SI unit; required for double and double_array ("-": none)
        description: planned duration, trajectory plus settling [s]
        range: [0.0, 1.0e+6]           # closed; numbers (for an array: each element)
        read_only: true                # or a key of reasons: read-only, the reason in the description
        run_time: false                # a change takes effect while running (default: not read_only)
      fofpid.n:
        type: integer
        default_from: force_controllers.yaml   # instead of default: config/<file> of the package, at section.key
        ...

Other keys of a parameter: ``choices`` (strings), ``length`` (double_array). Every key
is checked: an unknown one, a wrong type, a default outside its own range or choices, a
``shared`` name that shared.yaml does not define are refused with an InputError naming
the file, the parameter and what is allowed.

``shared.yaml`` has ``parameters`` (entries as above) and ``groups`` (a name and the
list of shared parameters it stands for, such as ``controller_role``).
"""

from __future__ import annotations

from functools import lru_cache
from importlib import resources
from pathlib import Path
from typing import Any, Mapping

from pusupu_common.config import check_keys, read_yaml, shipped_yaml
from pusupu_common.params import MIN_BLOCK_STEPS, TYPES, Param, Schema
from pusupu_common.timebase import CONTROL_RATE_RANGE_HZ
from pusupu_common.validation import InputError

SCHEMA_DIR = "schema"
SHARED = "shared"
NODE_KEYS = frozenset({"node", "description", "reasons", "parameters"})
SHARED_KEYS = frozenset({"description", "reasons", "parameters", "groups"})
PARAM_REQUIRED = frozenset({"type", "description"})
PARAM_OPTIONAL = frozenset({"default", "default_from", "unit", "range", "choices", "length", "read_only",
                            "run_time"})
#: types whose parameters must say their unit
UNIT_TYPES = ("double", "double_array")


def schema_path(package: str, node: str) -> Path:
    """The installed ``<package>/schema/<node>.yaml``."""
    with resources.as_file(resources.files(package) / SCHEMA_DIR / f"{node}.yaml") as p:
        return Path(p)


def _reasons(data: Mapping, where: str) -> dict[str, str]:
    reasons = data.get("reasons", {})
    if not isinstance(reasons, Mapping) or not all(isinstance(k, str) and isinstance(v, str) and v
                                                   for k, v in reasons.items()):
        raise InputError("reasons", reasons, "a mapping of names to non-empty texts", where)
    return dict(reasons)


def _pair(value: Any, what: str, where: str) -> tuple | None:
    if value is None:
        return None
    if not isinstance(value, list) or len(value) != 2 or \
            not all(isinstance(x, (int, float)) and not isinstance(x, bool) for x in value):
        raise InputError(what, value, "[lo, hi]: two numbers", where)
    return tuple(value)


def parse_param(name: str, entry: Any, where: str, reasons: Mapping[str, str] | None = None,
                package: str | None = None, configs: dict | None = None) -> Param:
    """One parameter's entry of a schema file as a :class:`Param` (every key checked;
    ``configs``: the package's configuration files read so far, by name)."""
    here = f"{where}: parameters.{name}"
    if not isinstance(entry, Mapping):
        raise InputError(f"parameter {name}", entry, "a mapping with type, default, description, ... "
                         "(or 'shared', for a parameter of shared.yaml)", where)
    check_keys(entry, PARAM_REQUIRED, PARAM_OPTIONAL, where=here)
    t = entry["type"]
    if t not in TYPES:
        raise InputError(f"type of parameter {name}", t, "one of " + ", ".join(TYPES), where)
    if ("default" in entry) == ("default_from" in entry):
        raise InputError(f"parameter {name}", "default" if "default" in entry else "no default",
                         "exactly one of default, default_from", where)
    if "default_from" in entry:
        section, dot, key = name.partition(".")
        source = entry["default_from"]
        if package is None or not isinstance(source, str):
            raise InputError(f"default_from of parameter {name}", source,
                             "the name of a configuration file of the node's package", where)
        configs = {} if configs is None else configs
        if source not in configs:
            configs[source] = shipped_yaml(package, source)
        data = configs[source]
        if not dot or not isinstance(data.get(section), Mapping) or key not in data[section]:
            raise InputError(f"parameter {name}", f"default_from {source}",
                             f"a name section.key of an entry of {package}/config/{source}", where)
        default = data[section][key]
        if default is None and t == "double":           # YAML null: 0 ("none")
            default = 0.0
    else:
        default = entry["default"]
    description = entry["description"]
    if not isinstance(description, str) or not description.strip():
        raise InputError(f"description of parameter {name}", description, "a non-empty text", where)
    unit = entry.get("unit")
    if unit is not None and (not isinstance(unit, str) or not unit):
        raise InputError(f"unit of parameter {name}", unit, "a non-empty text (an SI unit, '-': none)", where)
    if unit is None and t in UNIT_TYPES:
        raise InputError(f"unit of parameter {name}", "missing", f"an SI unit for a {t} ('-': dimensionless)",
                         where)
    read_only = entry.get("read_only", False)
    if isinstance(read_only, str):
        if read_only not in (reasons or {}):
            raise InputError(f"read_only of parameter {name}", read_only,
                             "true, false or one of the file's reasons: " + ", ".join(reasons or {}), where)
        description = f"{description} (fixed for a run: {reasons[read_only]})"
        read_only = True
    if not isinstance(read_only, bool):
        raise InputError(f"read_only of parameter {name}", read_only, "true, false or a reason's name", where)
    run_time = entry.get("run_time")
    if run_time is not None and not isinstance(run_time, bool):
        raise InputError(f"run_time of parameter {name}", run_time, "true or false", where)
    choices = entry.get("choices")
    if choices is not None and (not isinstance(choices, list) or not choices
                                or not all(isinstance(c, str) for c in choices)):
        raise InputError(f"choices of parameter {name}", choices, "a list of strings", where)
    length = entry.get("length")
    if length is not None and (isinstance(length, bool) or not isinstance(length, int) or length < 1):
        raise InputError(f"length of parameter {name}", length, "a whole number >= 1", where)
    try:
        return Param(name, t, default, description, range=_pair(entry.get("range"), f"range of parameter {name}",
                                                                where),
                     choices=tuple(choices) if choices is not None else None, read_only=read_only,
                     length=length, unit=unit, run_time=run_time)
    except InputError as exc:       # the default outside its range, a range on a string, ...
        raise InputError(exc.quantity, exc.value, exc.allowed, where) from None


@lru_cache(maxsize=None)
def _shared_installed() -> tuple[dict[str, Param], dict[str, tuple[str, ...]]]:
    params, groups = load_shared(schema_path("pusupu_common", SHARED))
    # the limits the code defines (shared.yaml must agree with them)
    shared = Schema(SHARED, params.values(), source=str(schema_path("pusupu_common", SHARED)))
    require(shared, "control_rate_hz", range=CONTROL_RATE_RANGE_HZ)
    if shared["record_block_steps"].range[0] != MIN_BLOCK_STEPS:
        raise InputError("range of parameter record_block_steps", list(shared["record_block_steps"].range),
                         f"from MIN_BLOCK_STEPS = {MIN_BLOCK_STEPS}", shared.source)
    return params, groups


def load_shared(path: str | Path) -> tuple[dict[str, Param], dict[str, tuple[str, ...]]]:
    """shared.yaml: its parameters by name and its groups (name -> parameter names)."""
    where = str(path)
    data = read_yaml(path, fast=True)
    check_keys(data, {"parameters"}, SHARED_KEYS - {"parameters"}, where=where)
    reasons = _reasons(data, where)
    if not isinstance(data["parameters"], Mapping):
        raise InputError("parameters", data["parameters"], "a mapping of names to entries", where)
    params = {n: parse_param(n, e, where, reasons) for n, e in data["parameters"].items()}
    groups = data.get("groups", {})
    if not isinstance(groups, Mapping):
        raise InputError("groups", groups, "a mapping of names to lists of shared parameters", where)
    out = {}
    for g, names in groups.items():
        if g in params or not isinstance(names, list) or not all(n in params for n in names):
            raise InputError(f"group {g}", names, "a list of the shared parameters ("
                             + ", ".join(params) + "), under a name that is not one of them", where)
        out[g] = tuple(names)
    return params, out


def schema_from_file(path: str | Path, package: str | None = None,
                     shared: tuple[dict[str, Param], dict[str, tuple[str, ...]]] | None = None) -> Schema:
    """The :class:`Schema` of a node file (``package``: where ``default_from`` files are;
    ``shared``: :func:`load_shared`'s answer, default the installed shared.yaml)."""
    where = str(path)
    data = read_yaml(path, fast=True)         # libyaml: the same rules, a tenth of the time
    check_keys(data, {"node", "parameters"}, NODE_KEYS - {"node", "parameters"}, where=where)
    if not isinstance(data["node"], str) or not data["node"]:
        raise InputError("node", data["node"], "the node's name", where)
    if not isinstance(data["parameters"], Mapping) or not data["parameters"]:
        raise InputError("parameters", data["parameters"], "a mapping of names to entries", where)
    reasons = _reasons(data, where)
    shared_params, groups = shared if shared is not None else _shared_installed()
    params: list[Param] = []
    configs: dict = {}
    for name, entry in data["parameters"].items():
        if entry == SHARED:
            if name in groups:
                params += [shared_params[n] for n in groups[name]]
            elif name in shared_params:
                params.append(shared_params[name])
            else:
                raise InputError(f"parameter {name}", SHARED, "a name shared.yaml defines: "
                                 + ", ".join([*shared_params, *groups]), where)
        else:
            params.append(parse_param(name, entry, where, reasons, package, configs))
    try:
        schema = Schema(data["node"], params)
    except InputError as exc:
        raise InputError(exc.quantity, exc.value, exc.allowed, where) from None
    description = data.get("description", "")
    if not isinstance(description, str):
        raise InputError("description", description, "a text", where)
    schema.description, schema.source = description, where
    return schema


def load_schema(package: str, node: str) -> Schema:
    """The installed schema of ``node``: ``<package>/schema/<node>.yaml``."""
    schema = schema_from_file(schema_path(package, node), package)
    if schema.node != node:
        raise InputError("node", schema.node, f"{node} (the file's name)", schema.source)
    return schema


def require(schema: Schema, name: str, *, choices=None, range=None) -> None:
    """Refuse a schema whose ``name`` does not have these choices or this range (the
    values a package's core defines: the file must agree with the code it describes)."""
    p = schema[name]
    if choices is not None and tuple(p.choices or ()) != tuple(choices):
        raise InputError(f"choices of parameter {name}", list(p.choices or ()), f"{list(choices)} (the code's)",
                         getattr(schema, "source", None))
    if range is not None and tuple(p.range or ()) != tuple(range):
        raise InputError(f"range of parameter {name}", list(p.range or ()), f"{list(range)} (the code's)",
                         getattr(schema, "source", None))


# --------------------------------------------------------------------------- reference

def _cell(text: Any) -> str:
    """A table cell: no line break, ``|`` escaped, ``<dir>`` shown as text (not HTML)."""
    return str(text).replace("|", "\\|").replace("\n", " ").replace("<", "&lt;").replace(">", "&gt;")


def _value(v: Any) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, str):
        return f'`"{v}"`' if v == "" else f"`{v}`"
    if isinstance(v, list):
        return "`[" + ", ".join(map(str, v)) + "]`"
    return f"`{v}`"


def allowed_cell(p: Param) -> str:
    """What a parameter accepts, for a table (range, choices or type)."""
    if p.choices is not None:
        return ", ".join(f"`{c}`" for c in p.choices)
    if p.range is not None:
        lo, hi = p.range
        return (f"{p.length} × " if p.length else "") + f"[{lo}, {hi}]"
    return {"bool": "true, false", "string": "text", "string_array": "list of texts",
            "double_array": "list of numbers", "double": "number", "integer": "whole number"}[p.type]


def markdown_reference(schema: Schema, set_by: Mapping[str, str] | None = None, heading: str = "###") -> str:
    """A node's parameters as a Markdown section: a heading, the node's description and
    one table row per parameter (name, type, default, unit, allowed values, read-only,
    changed at run time, description; ``set_by[name]``: what sets it at a graph run, as
    a column ``set by``)."""
    cols = ["parameter", "type", "default", "unit", "allowed", "read-only", "run time", "description"]
    if set_by is not None:
        cols.insert(-1, "set by")
    lines = [f"{heading} {schema.node}", ""]
    if getattr(schema, "description", ""):
        lines += [schema.description.strip(), ""]
    lines += ["| " + " | ".join(cols) + " |", "|" + "---|" * len(cols)]
    for p in schema.params.values():
        row = [f"`{p.name}`", p.type, _value(p.default), p.unit or "", allowed_cell(p),
               "yes" if p.read_only else "no", "yes" if p.run_time else "no", p.description]
        if set_by is not None:
            row.insert(-1, set_by.get(p.name, ""))
        lines.append("| " + " | ".join(_cell(c) for c in row) + " |")
    return "\n".join(lines) + "\n"
