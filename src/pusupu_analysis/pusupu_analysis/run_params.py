"""A run's node parameters, without ROS: what ``pusupu run`` hands the nodes is checked
against these, what a run folder's ``params.yaml`` says is read back with them
(``pusupu analyze``), and ``pusupu simulate --set`` takes the controllers' gains through
them. One implementation for the graph (:mod:`pusupu_bringup.graph_params`, which adds
what a graph run sets itself), the analysis (:mod:`pusupu_analysis.results`) and the
in-process engine (:mod:`pusupu_sim.simulate`).

* :func:`schemas` (also :data:`SCHEMAS`): each node's :class:`pusupu_common.params.Schema`
  (the table the node declares its ROS parameters from), imported on first use: the
  schemas import their packages' controllers and plant (numba, scipy), which reading a
  bag back does not need. :func:`read_run_params`: a run folder's ``params.yaml``,
  checked and typed by them. :func:`split_set` and :func:`set_value`: one
  ``NODE.PARAM=VALUE`` of a ``--set`` read and checked.
* the controllers' gains: the ``pmac`` and ``dsp`` schemas declare every gain and filter
  setting (defaults from the packages' controller YAMLs); :func:`controller_params`
  takes them from a run's node parameters, :func:`check_gains` builds the selected
  controllers with them before anything starts (so a combination a core refuses, e.g.
  an Oustaloup band with w_b > w_h, is refused there), :func:`gains_summary` is the
  summary's ``gains`` section, and ``pusupu simulate --set`` takes the same entries
  (:func:`parse_gain_sets`) so the in-process engine runs the same gains.
* :func:`parameter_changes`: the run-time parameter changes recorded on
  ``/parameter_events``, with their sim time, for the summary.
"""

from __future__ import annotations

from functools import lru_cache
from pathlib import Path
from typing import Any, Mapping

from pusupu_common.config import parse_yaml, read_yaml
from pusupu_common.params import Schema
from pusupu_common.timebase import control_period_ns
from pusupu_common.validation import InputError

from pusupu_bag.recorder_params import SCHEMA as RECORDER_SCHEMA


@lru_cache(maxsize=None)
def _node_modules() -> dict:
    """The model nodes' parameter modules (their ``SCHEMA``; pmac's and dsp's
    ``GAIN_NAMES``, ``gains_used``, ...), by node name, imported on first use."""
    # each imports its package's controllers or plant, which reading a bag back does not need
    # lazy: numba and scipy, 2.3 s for the four (median of 3, timed in one process after pusupu_analysis.results)
    from pusupu_dynamics import planner_params
    from pusupu_force_ctrl import dsp_params  # lazy: with the line above, 2.3 s
    from pusupu_plant_sim import plant_params  # lazy: with the lines above, 2.3 s
    from pusupu_position_ctrl import pmac_params  # lazy: with the lines above, 2.3 s
    return {"planner": planner_params, "pmac": pmac_params, "dsp": dsp_params, "plant": plant_params}


@lru_cache(maxsize=None)
def schemas() -> dict[str, Schema]:
    """Each node's parameter schema, by node name (imported on first use)."""
    return {"recorder": RECORDER_SCHEMA, **{n: m.SCHEMA for n, m in _node_modules().items()}}


@lru_cache(maxsize=None)
def gain_modules() -> dict:
    """The pmac and dsp nodes' parameter modules (their ``GAIN_NAMES``, ``gains_used``),
    by node name (imported on first use, as :func:`schemas`)."""
    return {n: _node_modules()[n] for n in ("pmac", "dsp")}


def __getattr__(name: str):
    # ``SCHEMAS`` and ``GAIN_MODULES``, imported when first asked for (PEP 562)
    if name == "SCHEMAS":
        return schemas()
    if name == "GAIN_MODULES":
        return gain_modules()
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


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


def split_set(entry: str) -> tuple[str, str, str]:
    """One ``--set`` entry ``NODE.PARAM=VALUE`` -> ``(node, parameter, value text)``, NODE
    one of :func:`schemas` (an InputError for another form)."""
    key, sep, text = entry.partition("=")
    node, dot, name = key.partition(".")
    if not sep or not dot or node not in schemas() or not name:
        raise InputError("--set", entry, "NODE.PARAM=VALUE with NODE one of " + ", ".join(schemas()))
    return node, name, text


def set_value(node: str, name: str, text: str, where: str):
    """The value ``text`` of a ``--set`` read as YAML and checked against the node's
    schema (type, range, choices); ``name`` is one the node declares."""
    schema = schemas()[node]
    try:
        value = parse_yaml(text, where)
    except InputError as exc:
        raise InputError(f"value of parameter {name!r} of node {node}", text,
                         f"a YAML value: {schema[name].allowed()} ({exc.quantity}: {exc.value}; "
                         f"{exc.allowed})", where) from None
    return schema.check(name, value, where)


# --------------------------------------------------------------------------- controller gains

def controller_params(params: Mapping[str, Mapping[str, Any]]) -> dict:
    """``{"pmac": {gain: value}, "dsp": {gain: value}}``: every gain parameter of the two
    controller nodes (and pmac's following-error limits, which the in-process engine takes
    too) as ``params`` (a run's node parameters) set it, else its default."""
    return {node: {n: params.get(node, {}).get(n, schemas()[node].default(n)) for n in m.GAIN_NAMES + m.LIMIT_NAMES}
            for node, m in gain_modules().items()}


def check_gains(params: Mapping[str, Mapping[str, Any]], where: Mapping[tuple[str, str], str] | None = None) -> None:
    """Build the controllers ``params`` select (pmac and dsp entries, defaults for the rest)
    with their gains; the InputError of a core that refuses them names the ``--set``."""
    # lazy: the controllers' factories, with the parameter modules (_node_modules): numba and scipy, 2.3 s
    from pusupu_force_ctrl import make_force_controller
    from pusupu_position_ctrl import make_position_controller  # lazy: with the line above, 2.3 s
    from pusupu_position_ctrl.following_error import FollowingErrorLimits  # lazy: with the lines above, 2.3 s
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
    """``pusupu simulate --set``: as ``pusupu run``'s ``--set``
    (:func:`pusupu_bringup.graph_params.parse_sets`), for the controllers' gain parameters
    only (the in-process engine has no nodes; the rest are the graph's), checked by
    building the controllers that run (None: the nodes' default ones) with them."""
    gains = [f"{n}.{g}" for n, m in gain_modules().items() for g in m.GAIN_NAMES]
    for e in entries:
        key, _, text = e.partition("=")
        if key not in gains:
            raise InputError("--set", e, "NODE.PARAM=VALUE with a gain of pmac or dsp (pusupu simulate runs no "
                             "nodes): " + ", ".join(gains))
    out: dict[str, dict] = {}
    for e in entries:
        node, name, text = split_set(e)
        out.setdefault(node, {})[name] = set_value(node, name, text, f"--set {e}")
    selected = {"pmac": position_controller, "dsp": force_controller}
    check_gains({n: dict(out.get(n, {}), **({"controller": c} if c else {})) for n, c in selected.items()},
                {(n, p): f"--set {n}.{p}" for n, v in out.items() for p in v})
    return out


# --------------------------------------------------------------------------- run-time changes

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
