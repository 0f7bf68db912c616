"""What ``pusupu run`` hands its nodes: parameters checked against the nodes' own
schemas, and the configuration files they read, copied into the run folder.

* :data:`SCHEMAS` (also :func:`schemas`): each node's :class:`pusupu_common.params.Schema`
  (the table the node declares its ROS parameters from), imported on first use: the
  schemas import their packages' controllers and plant (scipy, numba), which reading a
  bag back does not need. :func:`parse_sets` and
  :func:`check_node_params` check every ``--set`` and every option against them before
  anything starts, naming the node, the parameter, the value and what is allowed.
* :data:`RUN_PARAMS`: the one table of the parameters the run itself sets for each node
  (from the scenario, an option, the run folder or the orchestrator's settings);
  :data:`RUN_SET`, derived from it: the ones ``--set`` refuses, saying what sets them, so
  the summary and ``--compare-inprocess`` describe what ran. :func:`markdown_reference`:
  every node's parameters and the orchestrator's settings as Markdown tables, with who
  sets what (for the docs).
* :class:`ConfigSnapshot`: the scenario (and its geometry file) and every packaged
  configuration YAML the model nodes read, taken once before validation and checked
  unchanged after it; :meth:`ConfigSnapshot.write` puts them into ``<run>/config/``,
  and the nodes read those copies (``scenario_file`` and ``config_dir`` in
  ``params.yaml``), so the run is the one that was validated.
* :func:`parameter_changes`: the run-time parameter changes recorded on
  ``/parameter_events``, with their sim time, for the summary.
* the controllers' gains: the ``pmac`` and ``dsp`` schemas declare every gain and filter
  setting (defaults from the packages' controller YAMLs); :func:`controller_params`
  takes them from a run's node parameters, :func:`check_gains` builds the selected
  controllers with them before anything starts (so a combination a core refuses, e.g.
  an Oustaloup band with w_b > w_h, is refused here), :func:`gains_summary` is the
  summary's ``gains`` section, and ``pusupu simulate --set`` takes the same entries
  (:func:`parse_gain_sets`) so the in-process engine runs the same gains.
"""

from __future__ import annotations

import copy
from dataclasses import dataclass
from functools import lru_cache
from importlib import resources
from pathlib import Path
from typing import Any, Mapping

import yaml

from pusupu_common import contract
from pusupu_common.config import parse_yaml, read_yaml
from pusupu_common.param_schema import load_schema, schema_path
from pusupu_common.param_schema import markdown_reference as schema_markdown
from pusupu_common.params import Schema
from pusupu_common.validation import InputError


@lru_cache(maxsize=None)
def schemas() -> dict[str, Schema]:
    """Each node's parameter schema, by node name (imported on first use)."""
    from pusupu_dynamics.planner_params import SCHEMA as planner
    from pusupu_force_ctrl.dsp_params import SCHEMA as dsp
    from pusupu_plant_sim.plant_params import SCHEMA as plant
    from pusupu_position_ctrl.pmac_params import SCHEMA as pmac

    from pusupu_bag_transport.recorder_params import SCHEMA as recorder
    return {"recorder": recorder, "planner": planner, "pmac": pmac, "dsp": dsp, "plant": plant}


def __getattr__(name: str):
    # ``graph_params.SCHEMAS`` and ``.GAIN_MODULES``, imported when first asked for (PEP 562)
    if name == "SCHEMAS":
        return schemas()
    if name == "GAIN_MODULES":
        return gain_modules()
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")

# the critical chain (plant -> pmac, dsp -> plant): SCHED_FIFO at --chain-priority
CHAIN_NODES = contract.CHAIN_NODES
_SCENARIO = "the scenario (--scenario)"
_RUN = "pusupu run (the run folder)"
_ORCHESTRATOR = "pusupu run (graph settings; --set takes it)"


@dataclass(frozen=True)
class RunSet:
    """How ``pusupu run`` sets one node parameter at every run.

    ``by``: what gives the value (the scenario, an option, the run folder); ``settable``:
    ``--set`` may replace it (the run's value is only the default), else ``--set`` refuses
    it naming ``by``; ``cfg``: the key of :func:`graph_startup.graph_defaults` the value
    comes from (its default: the node schema's), None for one the run computes."""
    by: str
    settable: bool = False
    cfg: str | None = None


#: the one table of what ``pusupu run`` sets for each node at a run: ``node_params``
#: builds exactly these (graph_startup checks it), ``--set`` refuses the ones not
#: ``settable`` (:data:`RUN_SET`), ``graph_defaults`` takes the ``cfg`` ones' defaults
#: from the nodes' schemas and the reference says who sets what (:func:`markdown_reference`)
RUN_PARAMS: dict[str, dict[str, RunSet]] = {
    "recorder": {"bag_path": RunSet(_RUN), "topics": RunSet(_RUN),
                 "block_topics": RunSet("pusupu run (the block topics of the graph contract)", settable=True)},
    "planner": {"scenario_file": RunSet(_RUN), "config_dir": RunSet(_RUN), "control_rate_hz": RunSet(_SCENARIO),
                "duration_s": RunSet(_SCENARIO),
                "lookahead_steps": RunSet(_ORCHESTRATOR + "; at least half a second in real time", True,
                                          "lookahead_steps")},
    "pmac": {"controller": RunSet("--position-controller"), "control_rate_hz": RunSet(_SCENARIO),
             "config_dir": RunSet(_RUN),
             "state_every_n_steps": RunSet(_ORCHESTRATOR, True, "state_every_n_steps"),
             "realtime_priority": RunSet("--chain-priority")},
    "dsp": {"controller": RunSet("--force-controller"), "control_rate_hz": RunSet(_SCENARIO),
            "redundant": RunSet(_SCENARIO), "config_dir": RunSet(_RUN),
            "state_every_n_steps": RunSet(_ORCHESTRATOR, True, "state_every_n_steps"),
            "link_delay_s": RunSet(_SCENARIO), "setpoint_hold_periods": RunSet(_SCENARIO),
            "realtime_priority": RunSet("--chain-priority")},
    "plant": {"scenario_file": RunSet(_RUN), "config_dir": RunSet(_RUN), "control_rate_hz": RunSet(_SCENARIO),
              "n_steps": RunSet(_SCENARIO), "command_timeout_s": RunSet("--command-timeout", cfg="command_timeout_s"),
              "load_cell_noise_std_N": RunSet("--load-cell-noise-std"), "realtime": RunSet("--realtime"),
              "lockstep_rate": RunSet("--rate", cfg="lockstep_rate"), "realtime_priority": RunSet("--chain-priority")},
}
#: what fixes the plant's physical constants (its schema's model.* and drive.* parameters)
MODEL_CONSTANT = ("the plant's schema (a physical constant of the model; a scenario's plant sections override it, "
                  "for the graph and the in-process engine alike)")
MODEL_PREFIXES = ("model.", "drive.")


def _run_set() -> dict[tuple[str, str], str]:
    out = {(n, p): r.by for n, ps in RUN_PARAMS.items() for p, r in ps.items() if not r.settable}
    # the plant's constants are read from its schema's defaults by both the node and the
    # in-process engine: a run never sets them, and --set refuses them (names from the
    # schema file, read without importing the plant)
    names = read_yaml(schema_path("pusupu_plant_sim", "plant"))["parameters"]
    out.update({("plant", p): MODEL_CONSTANT for p in names if p.startswith(MODEL_PREFIXES)})
    return out


# (node, parameter) -> what sets it in a graph run, for the ones --set refuses
RUN_SET: dict[tuple[str, str], str] = _run_set()


def node_defaults() -> dict[str, tuple[str, str]]:
    """The orchestrator's settings that are node parameters: ``{cfg key: (node, parameter)}``
    (the first node of :data:`RUN_PARAMS` that takes it gives the default)."""
    out: dict[str, tuple[str, str]] = {}
    for n, ps in RUN_PARAMS.items():
        for p, r in ps.items():
            if r.cfg is not None:
                out.setdefault(r.cfg, (n, p))
    return out


@lru_cache(maxsize=None)
def graph_schema() -> Schema:
    """The orchestrator's own settings (``pusupu_bringup/schema/graph.yaml``)."""
    return load_schema("pusupu_bringup", "graph")


def settable() -> dict[str, list[str]]:
    """Per node, the parameters ``--set`` takes: every declared one the run does not set."""
    return {n: [p for p in s.names() if (n, p) not in RUN_SET] for n, s in schemas().items()}


def parse_sets(entries: list[str]) -> dict[str, dict]:
    """``["NODE.PARAM=VALUE", ...]`` -> ``{node: {param: value}}``, each value read as YAML
    and checked against the node's schema (type, range, choices)."""
    out: dict[str, dict] = {}
    for e in entries:
        key, sep, text = e.partition("=")
        node, dot, name = key.partition(".")
        where = f"--set {e}"
        if not sep or not dot or node not in schemas() or not name:
            raise InputError("--set", e, "NODE.PARAM=VALUE with NODE one of " + ", ".join(schemas()))
        schema = schemas()[node]
        if (node, name) in RUN_SET:
            raise InputError(f"parameter {name!r} of node {node}", text,
                             f"not through --set: it is set by {RUN_SET[(node, name)]}; --set takes "
                             + ", ".join(settable()[node]), where)
        if name not in schema:
            raise InputError(f"parameter {name!r} of node {node}", text,
                             f"one of the parameters {node} declares that --set takes: "
                             + ", ".join(settable()[node]), where)
        try:
            value = parse_yaml(text, where)
        except InputError as exc:
            raise InputError(f"value of parameter {name!r} of node {node}", text,
                             f"a YAML value: {schema[name].allowed()} ({exc.quantity}: {exc.value}; "
                             f"{exc.allowed})", where) from None
        out.setdefault(node, {})[name] = schema.check(name, value, where)
    return out


def check_node_params(params: Mapping[str, Mapping[str, Any]], where: Mapping[tuple[str, str], str]) -> dict:
    """Every node's values checked and typed by its schema; ``where[(node, name)]`` names
    the option or ``--set`` a value came from. The controllers the values select are built
    once with their gains (:func:`check_gains`), and the pmac and dsp entries get every
    gain parameter of their selected controller (set or default), so that ``params.yaml``
    says which gains ran."""
    unknown = sorted(set(params) - set(schemas()))
    if unknown:
        raise InputError("node", unknown[0], "one of " + ", ".join(schemas()))
    out = {node: {n: schemas()[node].check(n, v, where.get((node, n))) for n, v in values.items()}
           for node, values in params.items()}
    check_gains(out, where)
    gains = controller_params(out)
    for node, m in gain_modules().items():
        if node in out:
            controller = out[node].get("controller", schemas()[node].default("controller"))
            used = m.gains_used(controller, gains[node])["values"]
            out[node] = {**out[node], **{n: v for n, v in used.items() if n not in out[node]}}
    return out


def read_run_params(path: str | Path) -> dict[str, dict]:
    """A run folder's ``params.yaml`` read back: ``{node: {parameter: value}}``, each node
    one of :func:`schemas` under ``ros__parameters`` and each value checked and typed by
    its schema (``realtime: 'false'``, a string, is refused, not read as true); an
    InputError names the file, the node, the parameter and what is allowed."""
    where = str(path)
    data = read_yaml(path)
    out: dict[str, dict] = {}
    for node, section in data.items():
        if node not in schemas():
            raise InputError("node", node, "one of the nodes pusupu run writes parameters for: "
                             + ", ".join(schemas()), where)
        if not isinstance(section, Mapping) or set(section) != {"ros__parameters"} \
                or not isinstance(section["ros__parameters"], Mapping):
            raise InputError(f"section of node {node}",
                             f"keys {sorted(map(str, section))}" if isinstance(section, Mapping) else section,
                             "{ros__parameters: {parameter: value, ...}} as pusupu run writes it", where)
        schema = schemas()[node]
        out[node] = {name: schema.check(name, value, where) for name, value in section["ros__parameters"].items()}
    return out


def markdown_reference(heading: str = "###") -> str:
    """The parameter reference of the docs: one Markdown table per node (every parameter
    its schema declares, with a ``set by`` column from :data:`RUN_PARAMS`: what sets it at
    a graph run, ``--set`` for the ones only ``--set`` changes) and the orchestrator's
    settings, all generated from the schemas."""
    parts = []
    for node, schema in schemas().items():
        runs = RUN_PARAMS.get(node, {})
        set_by = {p: (runs[p].by if p in runs else RUN_SET.get((node, p), "`--set`")) for p in schema.names()}
        parts.append(schema_markdown(schema, set_by, heading))
    parts.append(schema_markdown(graph_schema(), None, heading))
    return "\n".join(parts)


# --------------------------------------------------------------------------- controller gains

@lru_cache(maxsize=None)
def gain_modules() -> dict:
    """The pmac and dsp nodes' parameter modules (their ``GAIN_NAMES``, ``gains_used``),
    by node name (imported on first use, as :func:`schemas`)."""
    from pusupu_force_ctrl import dsp_params
    from pusupu_position_ctrl import pmac_params
    return {"pmac": pmac_params, "dsp": dsp_params}



def controller_params(params: Mapping[str, Mapping[str, Any]]) -> dict:
    """``{"pmac": {gain: value}, "dsp": {gain: value}}``: every gain parameter of the two
    controller nodes (and pmac's following-error limits, which the in-process engine takes
    too) as ``params`` (a run's node parameters) set it, else its default."""
    return {node: {n: params.get(node, {}).get(n, schemas()[node].default(n)) for n in m.GAIN_NAMES + m.LIMIT_NAMES}
            for node, m in gain_modules().items()}


def check_gains(params: Mapping[str, Mapping[str, Any]], where: Mapping[tuple[str, str], str] | None = None) -> None:
    """Build the controllers ``params`` select (pmac and dsp entries, defaults for the rest)
    with their gains; the InputError of a core that refuses them names the ``--set``."""
    from pusupu_common.timebase import control_period_ns
    from pusupu_force_ctrl import make_force_controller
    from pusupu_position_ctrl import make_position_controller
    from pusupu_position_ctrl.following_error import FollowingErrorLimits
    gains = controller_params(params)
    try:
        FollowingErrorLimits.from_params(gains["pmac"])
    except InputError as exc:
        set_here = sorted(w for (n, p), w in (where or {}).items() if n == "pmac" and p.startswith("following_error."))
        raise InputError(exc.quantity, exc.value, exc.allowed, "; ".join(set_here) or None) from None
    build = {"pmac": lambda c, dt, o: make_position_controller(c, dt, overrides=o),
             "dsp": lambda c, dt, o: make_force_controller(c, dt, overrides=o)}
    for node, m in gain_modules().items():
        values = params.get(node, {})
        controller = values.get("controller", schemas()[node].default("controller"))
        dt = control_period_ns(values.get("control_rate_hz", schemas()[node].default("control_rate_hz"))) * 1e-9
        for (n, p), w in (where or {}).items():
            if n == node and p in m.GAIN_NAMES and w.startswith("--set") and \
                    p.partition(".")[0] not in (controller, "common"):
                raise InputError(f"parameter {p!r} of node {node}", values.get(p),
                                 f"a gain of the controller that runs ({controller}): "
                                 + ", ".join(g for g in m.GAIN_NAMES if g.startswith((controller + ".", "common."))),
                                 w)
        try:
            build[node](controller, dt, m.controller_overrides(controller, gains[node]))
        except InputError as exc:
            set_here = sorted(w for (n, p), w in (where or {}).items() if n == node and p in m.GAIN_NAMES)
            raise InputError(exc.quantity, exc.value, exc.allowed,
                             "; ".join(filter(None, [exc.where, *set_here])) or None) from None


def gains_summary(position_controller: str, force_controller: str, gains: Mapping[str, Mapping[str, Any]]) -> dict:
    """The summary's ``gains``: every setting the position and the force controller started
    with (a run-time change is listed under ``parameter_changes``)."""
    return {"position": gain_modules()["pmac"].gains_used(position_controller, gains.get("pmac", {})),
            "force": gain_modules()["dsp"].gains_used(force_controller, gains.get("dsp", {}))}


def parse_gain_sets(entries: list[str], position_controller: str | None = None,
                    force_controller: str | None = None) -> dict[str, dict]:
    """``pusupu simulate --set``: as :func:`parse_sets`, for the controllers' gain parameters only
    (the in-process engine has no nodes; the rest are the graph's), checked by building the
    controllers that run (None: the nodes' default ones) with them."""
    gains = [f"{n}.{g}" for n, m in gain_modules().items() for g in m.GAIN_NAMES]
    for e in entries:
        key, _, text = e.partition("=")
        if key not in gains:
            raise InputError("--set", e, "NODE.PARAM=VALUE with a gain of pmac or dsp (pusupu simulate runs no "
                             "nodes): " + ", ".join(gains))
    out = parse_sets(entries)
    selected = {"pmac": position_controller, "dsp": force_controller}
    check_gains({n: dict(out.get(n, {}), **({"controller": c} if c else {})) for n, c in selected.items()},
                {(n, p): f"--set {n}.{p}" for n, v in out.items() for p in v})
    return out


# --------------------------------------------------------------------------- config copies

#: packages whose ``config/*.yaml`` the model nodes read (planner, pmac, dsp, plant)
CONFIG_PACKAGES = ("pusupu_dynamics", "pusupu_position_ctrl", "pusupu_force_ctrl", "pusupu_plant_sim")
SCENARIO_COPY = "scenario.yaml"
GEOMETRY_COPY = "geometry.yaml"
# the first line of the scenario copy, followed by the path of the scenario the run was given
SCENARIO_COPY_HEAD = "# the scenario of this run, as validated: "


def scenario_source_of_copy(path: str | Path) -> Path | None:
    """The scenario file a run's ``config/scenario.yaml`` is the copy of (from its first
    line, :meth:`ConfigSnapshot.write`), or None when the file has no such line. A
    scenario's name is its file's stem, so this is where a run folder keeps it."""
    with open(path, encoding="utf-8") as f:
        first = f.readline().rstrip("\n")
    return Path(first[len(SCENARIO_COPY_HEAD):]) if first.startswith(SCENARIO_COPY_HEAD) else None


def package_configs() -> dict[tuple[str, str], Path]:
    """The shipped config YAMLs of the node packages (``CONFIG_PACKAGES``), as installed:
    ``{(package, file name): path}``."""
    out = {}
    for pkg in CONFIG_PACKAGES:
        with resources.as_file(resources.files(pkg) / "config") as d:
            for f in sorted(Path(d).glob("*.yaml")):
                out[(pkg, f.name)] = f
    return out


class ConfigSnapshot:
    """The files a graph run's nodes read, taken once (before validation).

    ``data``: the scenario mapping as read (validate exactly this one). Call
    :meth:`verify` after validation (refuses a file that changed meanwhile) and
    :meth:`write` to put the copies into a run folder."""

    def __init__(self, scenario_path: str | Path):
        self.source = Path(scenario_path)
        self._files: dict[Path, bytes] = {}
        self.data = read_yaml(self.source)
        self._read(self.source)
        self.geometry_path: Path | None = None
        geometry = self.data.get("geometry")
        if isinstance(geometry, str) and geometry != "default":
            p = Path(geometry)
            self.geometry_path = p if p.is_absolute() else self.source.parent / p
            self._read(self.geometry_path)
        self.packages = {k: self._read(p) for k, p in package_configs().items()}

    def _read(self, path: Path) -> bytes:
        try:
            self._files[path] = b = path.read_bytes()
        except OSError:                     # a missing geometry file: validation names it
            b = b""
        return b

    def scenario_data(self) -> dict:
        """A copy of the scenario mapping to validate."""
        return copy.deepcopy(self.data)

    def verify(self) -> None:
        """Refuse a file that changed between the snapshot and now (after validation)."""
        for path, content in self._files.items():
            try:
                now = path.read_bytes()
            except OSError:
                now = None
            if now != content:
                raise InputError("configuration file", str(path),
                                 "unchanged while pusupu run validates it (it changed: run again)")

    def write(self, run_dir: Path) -> Path:
        """``<run_dir>/config/``: ``scenario.yaml`` (the validated mapping; a geometry file
        is copied beside it as ``geometry.yaml`` and named so), ``<package>/<file>`` for
        every packaged configuration YAML. Returns the folder."""
        out = Path(run_dir) / "config"
        out.mkdir()
        data = copy.deepcopy(self.data)
        if self.geometry_path is not None:
            (out / GEOMETRY_COPY).write_bytes(self._files[self.geometry_path])
            data["geometry"] = GEOMETRY_COPY
        text = (f"{SCENARIO_COPY_HEAD}{self.source.absolute()}"
                + (f"\n# (geometry: a copy of {self.geometry_path.absolute()})" if self.geometry_path else "")
                + "\n" + yaml.safe_dump(data, sort_keys=False))
        (out / SCENARIO_COPY).write_text(text)
        if read_yaml(out / SCENARIO_COPY) != data:       # what the nodes read back is what was validated
            raise RuntimeError(f"{out / SCENARIO_COPY}: the copy does not read back as the validated scenario")
        for (pkg, name), content in self.packages.items():
            (out / pkg).mkdir(exist_ok=True)
            (out / pkg / name).write_bytes(content)
        return out


# --------------------------------------------------------------------------- run-time changes

TOPIC_PARAMETER_EVENTS = contract.TOPIC_PARAMETER_EVENTS
PARAMETER_EVENT_TYPE = contract.PARAMETER_EVENT_TYPE
#: recorded besides lockstep.TOPIC_TYPES (not lockstep topics: no published counts)
EXTRA_TOPICS = {TOPIC_PARAMETER_EVENTS: PARAMETER_EVENT_TYPE}
# rcl_interfaces/msg/ParameterType -> the ParameterValue field that holds the value
_VALUE_FIELDS = {1: "bool_value", 2: "integer_value", 3: "double_value", 4: "string_value",
                 5: "byte_array_value", 6: "bool_array_value", 7: "integer_array_value",
                 8: "double_array_value", 9: "string_array_value"}


def parameter_changes(events, start: Mapping[str, Mapping[str, Any]], last_step_ns: int | None = None) -> list[dict]:
    """The changes of the nodes' parameters recorded on ``/parameter_events`` (decoded
    messages, in log order): ``{"node", "parameter", "from", "to", "sim_time_s",
    "took_effect"}`` each, ``from`` chained from ``start`` (``{node: {parameter: value}}``,
    the values the nodes started with). Only nodes of ``start`` and their declared
    parameters count.

    ``took_effect``: False for a change stamped at or after ``last_step_ns`` (the sim time
    of the run's last step): a node stamps it with the step it had handled last and takes
    it from its next step on, so no step of the run used it; True for one before; None
    when ``last_step_ns`` is None (not known)."""
    current = {n: dict(v) for n, v in start.items()}
    out = []
    for _, ev in events:
        node = str(ev.node).lstrip("/")
        if node not in current:
            continue
        t = int(ev.stamp.sec) * 1_000_000_000 + int(ev.stamp.nanosec)
        for p in ev.changed_parameters:
            if p.name not in current[node]:
                continue
            field = _VALUE_FIELDS.get(int(p.value.type))
            value = getattr(p.value, field) if field else None
            if isinstance(value, (list, tuple)) or hasattr(value, "tolist"):
                value = list(value)
            out.append({"node": node, "parameter": p.name, "from": current[node][p.name], "to": value,
                        "sim_time_s": round(t * 1e-9, 9),
                        "took_effect": None if last_step_ns is None else t < int(last_step_ns)})
            current[node][p.name] = value
    return out
