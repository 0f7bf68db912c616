"""Node parameter schemas (no ROS): each node's parameters declared once.

A :class:`Schema` is the table of one node's parameters (name, type, default,
description, range or choices, read-only flag). The node declares its ROS
parameters from it (``Schema.spec()`` is the spec ``node_base.ManagedNode`` turns
into ``ParameterDescriptor``\\ s with ranges) and ``pusupu run`` checks every value it
writes into ``params.yaml`` with the same table (:meth:`Schema.check`) before any
process starts, so the two cannot disagree.

Each node's schema is written in one YAML file, ``<package>/schema/<node>.yaml``,
read by :mod:`pusupu_common.param_schema` (the format is described there); the
parameters several nodes share (the control rate, the scenario file, the configuration
directory, the ControllerState rate, ...) are written once in
``pusupu_common/schema/shared.yaml``. Each package's ``<node>_params`` module loads
its node's schema and checks it against the package's core (choices and limits the
code defines), and the orchestrator imports the five.

Types: ``double``, ``integer``, ``bool``, ``string``, ``string_array``, ``double_array``.
Ranges are closed ``(lo, hi)``, as ROS' Floating/IntegerRange (for a ``double_array``,
``range`` bounds each element and ``length`` fixes the number of elements; the node
declares no range for an array, :meth:`Param.check` enforces both).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Iterable, Mapping

from pusupu_common.validation import InputError

TYPES = ("double", "integer", "bool", "string", "string_array", "double_array")

#: depth of the KEEP_ALL history of the block topics (lockstep.RECORD_QOS: the record
#: blocks and the setpoint blocks): a publisher may have at most this many blocks not
#: yet acknowledged by every reader
RECORD_QUEUE_DEPTH = 1000
#: the fewest steps a record or setpoint block may carry (record_block_param)
MIN_BLOCK_STEPS = 10


@dataclass(frozen=True)
class Param:
    """One parameter: ``range`` for numbers, ``choices`` for strings."""
    name: str
    type: str
    default: Any
    description: str
    range: tuple | None = None
    choices: tuple | None = None
    read_only: bool = False
    length: int | None = None
    #: SI unit of a number ("-": dimensionless); None: not a quantity
    unit: str | None = None
    #: whether a change takes effect while the node runs (None: unless read-only)
    run_time: bool | None = None

    def __post_init__(self):
        if self.type not in TYPES:
            raise InputError(f"type of parameter {self.name}", self.type, "one of " + ", ".join(TYPES))
        if self.range is not None and (self.type not in ("double", "integer", "double_array") or len(self.range) != 2
                                       or not self.range[0] <= self.range[1]):
            raise InputError(f"range of parameter {self.name}", self.range,
                             "(lo, hi) with lo <= hi, for a double, integer or double_array parameter")
        if self.choices is not None and self.type != "string":
            raise InputError(f"choices of parameter {self.name}", self.choices, "only for a string parameter")
        if self.run_time is None:
            object.__setattr__(self, "run_time", not self.read_only)
        elif self.run_time and self.read_only:
            raise InputError(f"run_time of parameter {self.name}", self.run_time,
                             "false for a read-only parameter (ROS refuses every change of it)")
        # the default must pass its own checks (and gets its declared Python type)
        object.__setattr__(self, "default", self.check(self.default, "default"))
        if self.choices is not None:
            object.__setattr__(self, "choices", tuple(self.choices))

    def allowed(self) -> str:
        """What the parameter accepts, in words."""
        if self.choices is not None:
            return "one of " + ", ".join(repr(c) for c in self.choices)
        if self.type == "double":
            return "a finite number" + (f" in [{self.range[0]}, {self.range[1]}]" if self.range else "")
        if self.type == "integer":
            return "a whole number" + (f" in {self.range[0]} .. {self.range[1]}" if self.range else "")
        if self.type == "bool":
            return "true or false"
        if self.type == "string":
            return "a string"
        if self.type == "double_array":
            n = f"{self.length} " if self.length is not None else ""
            return (f"a list of {n}finite numbers"
                    + (f" in [{self.range[0]}, {self.range[1]}]" if self.range else ""))
        return "a list of strings"

    def check(self, value: Any, where: str | None = None) -> Any:
        """``value`` as this parameter's type (an int for a double becomes a float, a
        number in a string is read), or an InputError naming it and what is allowed."""
        def refuse():
            raise InputError(f"parameter {self.name!r}", value, self.allowed(), where)
        t = self.type
        if t == "double":
            if isinstance(value, str):
                try:
                    value = float(value)
                except ValueError:
                    refuse()
            if isinstance(value, bool) or not isinstance(value, (int, float)):
                refuse()
            try:
                x = float(value)
            except OverflowError:          # an int such as 10**400
                refuse()
            if not math.isfinite(x) or (self.range and not self.range[0] <= x <= self.range[1]):
                refuse()
            return x
        if t == "integer":
            if isinstance(value, float) and value.is_integer():
                value = int(value)
            if isinstance(value, bool) or not isinstance(value, int):
                refuse()
            if self.range and not self.range[0] <= value <= self.range[1]:
                refuse()
            return int(value)
        if t == "bool":
            if not isinstance(value, bool):
                refuse()
            return value
        if t == "string":
            if not isinstance(value, str) or (self.choices is not None and value not in self.choices):
                refuse()
            return value
        if t == "double_array":
            if not isinstance(value, (list, tuple)) or (self.length is not None and len(value) != self.length):
                refuse()
            if not all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in value):
                refuse()
            try:
                xs = [float(v) for v in value]
            except OverflowError:
                refuse()
            if not all(math.isfinite(x) and (not self.range or self.range[0] <= x <= self.range[1]) for x in xs):
                refuse()
            return xs
        if not isinstance(value, (list, tuple)) or not all(isinstance(v, str) for v in value):
            refuse()
        return list(value)

    def spec(self) -> dict:
        """The entry of ``node_base.ManagedNode``'s parameter spec."""
        out: dict = {"default": self.default, "description": self.description, "read_only": self.read_only}
        if self.range is not None and self.type != "double_array":
            out["range"] = self.range
        if self.choices is not None:
            out["choices"] = list(self.choices)
        if self.type in ("string_array", "double_array"):
            out["type"] = self.type
        if self.unit is not None:
            out["unit"] = self.unit
        return out


class Schema:
    """The parameters of one node, in declaration order."""

    def __init__(self, node: str, params: Iterable[Param], description: str = "", source: str | None = None):
        self.node = node
        #: what the node does (the reference's text); the file the schema was read from
        self.description, self.source = description, source
        self.params: dict[str, Param] = {}
        for p in params:
            if p.name in self.params:
                raise InputError(f"parameter of node {node}", p.name, "each name once")
            self.params[p.name] = p

    def __contains__(self, name: str) -> bool:
        return name in self.params

    def __getitem__(self, name: str) -> Param:
        return self.params[name]

    def names(self) -> list[str]:
        return list(self.params)

    def default(self, name: str) -> Any:
        return self.params[name].default

    def spec(self) -> dict[str, dict]:
        """``{name: {default, description, read_only, [range], [choices], [type]}}``:
        what ``ManagedNode`` declares."""
        return {n: p.spec() for n, p in self.params.items()}

    def check(self, name: str, value: Any, where: str | None = None) -> Any:
        """One value, checked and typed; an unknown name is refused too."""
        if name not in self.params:
            raise InputError(f"parameter {name!r} of node {self.node}", value,
                             f"one of the parameters {self.node} declares: " + ", ".join(self.params), where)
        try:
            return self.params[name].check(value, where)
        except InputError as exc:          # name the node too
            raise InputError(f"parameter {name!r} of node {self.node}", exc.value, exc.allowed, where) from None

    def check_all(self, values: Mapping[str, Any], where: Mapping[str, str] | None = None) -> dict:
        """Every value of ``values`` checked (``where[name]`` says where it came from)."""
        where = where or {}
        return {n: self.check(n, v, where.get(n)) for n, v in values.items()}

    def resolved(self, values: Mapping[str, Any]) -> dict:
        """The value of every parameter a node started with these values has."""
        return {n: values.get(n, p.default) for n, p in self.params.items()}


def section_values(schema: "Schema", section: str, values: Mapping[str, Any]) -> dict:
    """``{key: value}`` of the parameters ``section.key`` of ``schema``, from ``values``
    (a node's parameters, by full name; missing ones take their defaults)."""
    prefix = section + "."
    return {n[len(prefix):]: values.get(n, p.default) for n, p in schema.params.items() if n.startswith(prefix)}
