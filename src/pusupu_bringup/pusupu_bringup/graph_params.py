"""What ``pusupu run`` hands its nodes: parameters checked against the nodes' own
schemas, and the configuration files they read, copied into the run folder.

* the nodes' schemas (``SCHEMAS``, ``schemas``), a run folder's ``params.yaml``
  read back (:func:`read_run_params`), the controllers' gains (:func:`controller_params`,
  :func:`check_gains`, :func:`gains_summary`, :func:`parse_gain_sets`) and the run-time
  parameter changes recorded on ``/parameter_events`` (:func:`parameter_changes`) are
  ROS-free and read by the analysis and ``pusupu simulate`` too: they are in
  :mod:`pusupu_analysis.run_params`. :func:`parse_sets` and
  :func:`check_node_params` check every ``--set`` and every option against the schemas
  before anything starts, naming the node, the parameter, the value and what is allowed.
* :data:`RUN_PARAMS`: the one table of the parameters the run itself sets for each node
  (from the scenario, an option, the run folder or the orchestrator's settings);
  :data:`RUN_SET`, derived from it: the ones ``--set`` refuses, saying what sets them, so
  the summary and ``--compare-inprocess`` describe what ran. :func:`markdown_reference`:
  every node's parameters and the orchestrator's settings as Markdown tables, with who
  sets what (for the docs).
* :class:`ConfigSnapshot`: the scenario (and its geometry file) and every packaged
  configuration YAML the model nodes read, taken once before validation and checked
  unchanged after it; :meth:`ConfigSnapshot.write` puts them into ``<run>/config/``
  (the names: :data:`pusupu_common.runs.SCENARIO_COPY`, ...), and the nodes read those
  copies (``scenario_file`` and ``config_dir`` in ``params.yaml``), so the run is the one
  that was validated.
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
from pusupu_common.config import read_yaml
from pusupu_common.param_schema import load_schema, schema_path
from pusupu_common.param_schema import markdown_reference as schema_markdown
from pusupu_common.params import Schema
from pusupu_common.runs import GEOMETRY_COPY, SCENARIO_COPY, SCENARIO_COPY_HEAD
from pusupu_common.validation import InputError

# the ROS-free side of a run's parameters (schemas, params.yaml read back, gains, run-time
# changes) is pusupu_analysis.run_params; this module adds what a graph run sets itself
from pusupu_analysis.run_params import check_gains, controller_params, gain_modules, schemas, set_value, split_set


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
    names = read_yaml(schema_path("pusupu_plant_sim", "plant"), fast=True)["parameters"]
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
    and checked against the node's schema (type, range, choices); the parameters the run
    sets itself (:data:`RUN_SET`) are refused, naming what sets them."""
    out: dict[str, dict] = {}
    for e in entries:
        node, name, text = split_set(e)
        where = f"--set {e}"
        if (node, name) in RUN_SET:
            raise InputError(f"parameter {name!r} of node {node}", text,
                             f"not through --set: it is set by {RUN_SET[(node, name)]}; --set takes "
                             + ", ".join(settable()[node]), where)
        if name not in schemas()[node]:
            raise InputError(f"parameter {name!r} of node {node}", text,
                             f"one of the parameters {node} declares that --set takes: "
                             + ", ".join(settable()[node]), where)
        out.setdefault(node, {})[name] = set_value(node, name, text, where)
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

# --------------------------------------------------------------------------- config copies

#: packages whose ``config/*.yaml`` the model nodes read (planner, pmac, dsp, plant)
CONFIG_PACKAGES = ("pusupu_dynamics", "pusupu_position_ctrl", "pusupu_force_ctrl", "pusupu_plant_sim")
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


# --------------------------------------------------------------------------- run-time changes (recorded)

TOPIC_PARAMETER_EVENTS = contract.TOPIC_PARAMETER_EVENTS
PARAMETER_EVENT_TYPE = contract.PARAMETER_EVENT_TYPE
#: recorded besides lockstep.TOPIC_TYPES (not lockstep topics: no published counts)
EXTRA_TOPICS = {TOPIC_PARAMETER_EVENTS: PARAMETER_EVENT_TYPE}
