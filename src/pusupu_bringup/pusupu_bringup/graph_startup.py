"""Starting a graph run (``pusupu run``) and taking it down again, in order.

The domain claim (a ROS domain held for this run, with no node of ours already on it),
the nodes' parameters (checked against their schemas) and the run folder, the child
processes' specs, and the lifecycle sequence of docs/design.md §11.5:
:class:`LifecycleSequence` drives a supervisor (``transition_all``, ``wait_for_nodes``,
``raise_if_died``) and reads the ROS graph of a node (``count_publishers``, ...) given
to it, so its order can be checked against a fake of both. :class:`StartupPhases` keeps
the time each phase of the start-up took, prints it as it happens and hands it to the
summary (``startup``).
"""

from __future__ import annotations

import os
import sys
import time
from pathlib import Path
from typing import Callable, TextIO

from pusupu_common import contract
from pusupu_common.validation import InputError

from pusupu_common.runs import new_run_dir
from pusupu_ros.node_base import LOCK_PARAMETERS_ENV, RUN_TOKEN_ENV, params_file_args, write_params_file

from pusupu_bringup import graph_params as gp

from pusupu_analysis import run_params
from pusupu_bringup.supervisor import ChildSpec, LifecycleClient, claim_run_domain, participants_on_domain

NODES = contract.NODES      # start order; stopped in reverse
MODULES = {"recorder": "pusupu_bag_transport.recorder_node", "planner": "pusupu_dynamics.planner_node",
           "pmac": "pusupu_position_ctrl.pmac_node", "dsp": "pusupu_force_ctrl.dsp_node",
           "plant": "pusupu_plant_sim.plant_node"}
MODEL_NODES = contract.MODEL_NODES
# node parameters the orchestrator also uses or passes (graph_params.RUN_PARAMS' cfg
# entries), with their defaults from the nodes' schemas: {setting: (node, parameter)}
NODE_DEFAULTS = gp.node_defaults()
PROBE_NODE = "pusupu_probe"


def graph_defaults() -> dict:
    """The orchestrator's settings (the defaults of ``schema/graph.yaml``) and the node
    defaults it uses (:data:`NODE_DEFAULTS`); ``chain_priority`` None: the mode's
    (:func:`chain_priority`)."""
    return {**gp.graph_schema().resolved({}), "chain_priority": None,
            **{k: run_params.SCHEMAS[n].default(p) for k, (n, p) in NODE_DEFAULTS.items()}}


def chain_priority(cfg: dict, realtime: bool) -> int:
    """The chain's SCHED_FIFO priority for a run: ``cfg["chain_priority"]`` when given
    (``--chain-priority``), else graph.yaml's for the mode (``realtime_chain_priority``,
    ``lockstep_chain_priority``)."""
    given = cfg.get("chain_priority")
    if given is not None:
        return given
    return cfg["realtime_chain_priority" if realtime else "lockstep_chain_priority"]


# --------------------------------------------------------------------------- the environment

def claim_domain(connect_timeout_s: float):
    """Hold this run's ROS domain (ROS_DOMAIN_ID when set, else a free one) and check
    that no node with one of our names is already on it (an orphan of an old run,
    another graph): returns the lease, or ``InputError`` (exit 2, nothing started or
    written, the lease released)."""
    lease = claim_run_domain()
    domain_id = lease.domain_id
    others = participants_on_domain(domain_id)      # exact: bound ports
    taken: set = set()
    if others:
        try:
            probe = LifecycleClient(domain_id, node_name=PROBE_NODE)
        except Exception:
            lease.release()
            raise
        try:
            # until the nodes of every participant there are discovered (one node at
            # least each), a name of ours is seen, or connect_timeout_s
            end = time.monotonic() + float(connect_timeout_s)
            while time.monotonic() < end and not taken:
                probe.executor.spin_once(timeout_sec=0.05)
                names = {n.rsplit("/", 1)[-1] for n in probe.node_names()} - {PROBE_NODE}
                taken = names & set(NODES)
                if len(names) >= others:
                    break
        finally:
            probe.close()
    if taken:
        lease.release()
        raise InputError("ROS_DOMAIN_ID", domain_id,
                         f"a domain without nodes named {', '.join(sorted(taken))} (they are already "
                         "running there: another graph, or processes left by an earlier run)")
    return lease


# --------------------------------------------------------------------------- files

def node_params(scenario, cfg: dict, run_dir: Path | None, position_controller: str, force_controller: str,
                n_steps: int, noise_std_N: float | None, realtime: bool, overrides: dict) -> dict:
    """The five nodes' parameters, checked against their schemas (run_params.SCHEMAS);
    with ``run_dir`` None (before the folder exists) its paths are empty. ``cfg``: the
    orchestrator's settings (:func:`graph_defaults`); ``noise_std_N`` None: the
    scenario's; ``overrides``: the ``--set`` values by node."""
    sc = scenario
    conf = "" if run_dir is None else str(run_dir / "config")
    src = "" if run_dir is None else str(run_dir / "config" / gp.SCENARIO_COPY)
    rate = float(sc.control_rate_hz)
    p = {
        "recorder": {"bag_path": "" if run_dir is None else str(run_dir / "bag"),
                     "topics": [f"{t}:{ty}" for t, ty in {**{d: contract.TOPIC_TYPES[d] for d in contract.DIRECT_TOPICS},
                                                         **gp.EXTRA_TOPICS}.items()],
                     "block_topics": [f"{t}:{contract.TOPIC_TYPES[t]}" for t in contract.BLOCK_TOPICS]},
        "planner": {"scenario_file": src, "config_dir": conf, "control_rate_hz": rate,
                    "duration_s": float(sc.duration_s), "lookahead_steps": cfg["lookahead_steps"]},
        "pmac": {"controller": position_controller, "control_rate_hz": rate, "config_dir": conf,
                 "state_every_n_steps": cfg["state_every_n_steps"]},
        "dsp": {"controller": force_controller, "control_rate_hz": rate, "redundant": bool(sc.redundant),
                "config_dir": conf, "state_every_n_steps": cfg["state_every_n_steps"],
                "link_delay_s": sc.link.report(sc.control_period_s)["delay_s"],
                "setpoint_hold_periods": sc.link.hold_periods},
        "plant": {"scenario_file": src, "config_dir": conf, "control_rate_hz": rate,
                  "n_steps": int(n_steps),
                  "command_timeout_s": cfg["command_timeout_s"],
                  "load_cell_noise_std_N": -1.0 if noise_std_N is None else noise_std_N,
                  "realtime": bool(realtime), "lockstep_rate": float(cfg["lockstep_rate"])},
    }
    # the critical chain under SCHED_FIFO in real time, normal in lockstep (graph.yaml)
    for node in gp.CHAIN_NODES:
        p[node]["realtime_priority"] = chain_priority(cfg, realtime)
    if realtime:
        # the planner runs at normal priority beside SCHED_FIFO controllers: half a
        # second of setpoints ahead, so a busy machine cannot starve pmac and dsp of them
        p["planner"]["lookahead_steps"] = max(int(cfg["lookahead_steps"]), int(0.5 * rate))
    given = {(n, k) for n, values in p.items() for k in values}
    table = {(n, k) for n, ps in gp.RUN_PARAMS.items() for k in ps}
    if given != table:            # graph_params.RUN_PARAMS is the one table of what a run sets
        raise RuntimeError(f"node_params sets {sorted(given - table)} beyond graph_params.RUN_PARAMS and "
                           f"not {sorted(table - given)} of it")
    where = {k: v for k, v in gp.RUN_SET.items() if v.startswith("--")}
    for node, values in overrides.items():
        p.setdefault(node, {}).update(values)
        where.update({(node, n): f"--set {node}.{n}" for n in values})
    return gp.check_node_params(p, where)


def prepare_run_folder(snapshot: gp.ConfigSnapshot, name: str, out: str | None,
                       params_for: Callable[[Path], dict]) -> tuple[Path, Path]:
    """A new run folder ``name`` (under runs/, or ``out``): ``config/`` (the copies the
    nodes read, from ``snapshot``) and ``params.yaml`` (``params_for(run_dir)``).
    Returns (run folder, params file)."""
    run_dir = new_run_dir(name, out)
    snapshot.write(run_dir)
    return run_dir, write_params_file(run_dir / "params.yaml", params_for(run_dir))


def child_specs(params_file: Path, run_token: str, lock_parameters: bool = False) -> list:
    """The five children (supervisor ChildSpec, in start order), each reading
    ``params_file`` and carrying ``run_token`` in its statuses; with ``lock_parameters``
    each refuses every parameter change while it runs (node_base.LOCK_PARAMETERS_ENV)."""
    env = {RUN_TOKEN_ENV: run_token, **({LOCK_PARAMETERS_ENV: "1"} if lock_parameters else {})}
    return [ChildSpec.module(n, MODULES[n], *params_file_args(params_file), env=dict(env)) for n in NODES]


# --------------------------------------------------------------------------- phases

def process_start_monotonic() -> float:
    """``time.monotonic()`` at the moment this process started (Linux: its start time in
    /proc/self/stat against CLOCK_BOOTTIME, to the kernel's clock tick, 10 ms); now when
    that cannot be read."""
    now = time.monotonic()
    try:
        ticks = int(Path("/proc/self/stat").read_text().rsplit(")", 1)[1].split()[19])
        age = time.clock_gettime(time.CLOCK_BOOTTIME) - ticks / os.sysconf("SC_CLK_TCK")
    except (OSError, IndexError, ValueError, AttributeError):
        return now
    return now - max(0.0, age)


#: the phases of a graph run's start-up, in order (summary.json ``startup``)
STARTUP_PHASES = ("checked", "domain", "run_folder", "started", "nodes_ready", "recorder_active",
                  "configured", "connected", "activated")


class StartupPhases:
    """The start-up of one run, phase by phase (:data:`STARTUP_PHASES`): :meth:`done` at
    the end of each records how long it took (from the end of the one before, the first
    from ``t0``: the process start by default) and prints ``pusupu run: TEXT (1.2 s)`` on
    ``out`` (None: nothing printed). :meth:`as_dict` is the summary's ``startup``."""

    def __init__(self, out: TextIO | None = sys.stderr, t0: float | None = None,
                 clock: Callable[[], float] = time.monotonic):
        self.out, self.clock = out, clock
        self.t0 = process_start_monotonic() if t0 is None else t0
        self.last = self.t0
        self.phases: dict[str, dict] = {}

    def done(self, phase: str, text: str) -> float:
        """Phase ``phase`` ended now; returns its duration [s]."""
        if phase not in STARTUP_PHASES:
            raise ValueError(f"unknown start-up phase {phase!r}: one of {', '.join(STARTUP_PHASES)}")
        now = self.clock()
        took = now - self.last
        self.last = now
        self.phases[phase] = {"took_s": round(took, 3), "end_s": round(now - self.t0, 3)}
        if self.out is not None:
            print(f"pusupu run: {text} ({took:.1f} s)", file=self.out, flush=True)
        return took

    def as_dict(self) -> dict:
        """``{phase: {"took_s", "end_s"}}`` of the phases done, in order (``end_s``: since
        ``t0``, the process start), and ``total_s``: the end of the last one."""
        out = {p: dict(self.phases[p]) for p in STARTUP_PHASES if p in self.phases}
        out["total_s"] = round(self.last - self.t0, 3)
        return out


# --------------------------------------------------------------------------- lifecycle

def missing_connections(node, graph: dict) -> list[str]:
    """What of ``graph`` (topic -> (publisher node or None, subscriber nodes)) the ROS
    graph seen by ``node`` does not have yet, in words; empty when all is there."""
    missing = []
    for topic, (pub, subs) in graph.items():
        pubs = {i.node_name for i in node.get_publishers_info_by_topic(topic)}
        have = {i.node_name for i in node.get_subscriptions_info_by_topic(topic)}
        if node.count_publishers(topic) < 1 or (pub is not None and pub not in pubs):
            missing.append(f"{topic} publisher {pub}")
        missing += [f"{topic} subscriber {s}" for s in subs if s not in have]
        if node.count_subscribers(topic) < len(subs):
            missing.append(f"{topic}: {node.count_subscribers(topic)} subscribers")
    return missing


class LifecycleSequence:
    """The lifecycle order of a graph run (docs/design.md §11.5).

    ``sup``: the supervisor (``wait_for_nodes``, ``transition_all``, ``raise_if_died``);
    ``node``: an rclpy node to read the ROS graph with; ``spin(seconds)``: serve the
    orchestrator's callbacks for that long; ``cfg``: the settings (:func:`graph_defaults`);
    ``phases``: where the end of each start-up phase goes (:class:`StartupPhases`; None:
    not kept)."""

    def __init__(self, sup, node, spin: Callable[[float], None], cfg: dict, phases: StartupPhases | None = None):
        self.sup, self.node, self.spin, self.cfg = sup, node, spin, cfg
        self.phases = phases if phases is not None else StartupPhases(out=None)

    def wait_for_nodes(self) -> None:
        self.sup.wait_for_nodes(self.cfg["startup_timeout_s"])
        self.phases.done("nodes_ready", f"{len(NODES)} nodes in the graph, their lifecycle services ready")

    def _transition(self, transition: str, names, at_once: bool = False) -> None:
        self.sup.transition_all(transition, list(names), self.cfg["transition_timeout_s"], at_once=at_once)

    def wait_connected(self, graph: dict, settle: bool = True) -> None:
        """Until every (publisher node, subscriber nodes) pair of ``graph`` is visible,
        then ``settle_s`` more (unless ``settle`` is False) for the pairs to match;
        ``TimeoutError`` naming what is missing after ``connect_timeout_s``."""
        deadline = time.monotonic() + self.cfg["connect_timeout_s"]
        while True:
            self.sup.raise_if_died()
            missing = missing_connections(self.node, graph)
            if not missing:
                break
            if time.monotonic() > deadline:
                raise TimeoutError(f"graph not connected after {self.cfg['connect_timeout_s']} s: "
                                   + "; ".join(missing))
            self.spin(0.05)
        if settle:
            self.spin(self.cfg["settle_s"])

    def start_recorder(self) -> None:
        """``recorder`` configured and activated first: it records every status the
        others publish from their configure on."""
        self._transition("configure", ["recorder"])
        self._transition("activate", ["recorder"])

    def configure_model_nodes(self, check_errors: Callable[[], None]) -> None:
        """planner, pmac, dsp, plant configured, all at once (each process plans or builds
        its part side by side with the others), once their /diagnostics writers are seen
        by the recorder and the orchestrator; then ``check_errors()`` (an ERROR status
        ends the run there)."""
        # The model nodes report on /diagnostics when they configure. Its writers and
        # both readers (the recorder's, the orchestrator's: GraphMonitor.subscribe) are
        # transient-local (lockstep.DIAGNOSTICS_QOS), so a status sent before a reader
        # has matched reaches it when it matches: no settle time here (bench_startup.py).
        me = self.node.get_name()
        for name in MODEL_NODES:
            self.wait_connected({contract.TOPIC_DIAGNOSTICS: (name, ("recorder", me))}, settle=False)
        self._transition("configure", MODEL_NODES, at_once=True)
        check_errors()

    def connect_graph(self) -> None:
        """Every publisher/subscriber pair of lockstep.GRAPH and the record topic's
        publishers to the recorder, then ``settle_s``."""
        self.wait_connected(contract.GRAPH, settle=False)
        for name in contract.RECORD_PUBLISHERS:        # the record topic: several publishers, one reader
            self.wait_connected({contract.TOPIC_RECORD: (name, ("recorder",))}, settle=name == contract.RECORD_PUBLISHERS[-1])

    def activate_controllers(self) -> None:
        """pmac, dsp and planner active (they answer the plant's first step)."""
        self._transition("activate", ["pmac", "dsp", "planner"])

    def bring_up(self, check_errors: Callable[[], None]) -> None:
        """Everything before the plant starts, in order: :meth:`start_recorder`,
        :meth:`configure_model_nodes`, :meth:`connect_graph`, :meth:`activate_controllers`
        (the nodes found with :meth:`wait_for_nodes` first, the caller listening)."""
        self.start_recorder()
        self.phases.done("recorder_active", "recorder active")
        self.configure_model_nodes(check_errors)
        self.phases.done("configured", "configured " + ", ".join(MODEL_NODES))
        self.connect_graph()
        self.phases.done("connected", "graph connected")
        self.activate_controllers()

    def activate_plant(self) -> None:
        """The plant active, last: its first step starts the run."""
        self._transition("activate", ["plant"])
        self.phases.done("activated", "activated pmac, dsp, planner and the plant: running")

    def deactivate_all(self, drained: Callable[[], bool]) -> None:
        """plant, pmac, dsp, planner deactivated (each sends its final counts status); the
        recorder once ``drained()`` (every final status recorded) or ``drain_timeout_s``."""
        for name in ("plant", "pmac", "dsp", "planner"):
            self._transition("deactivate", [name])
        deadline = time.monotonic() + self.cfg["drain_timeout_s"]
        while time.monotonic() < deadline:
            if drained():
                break
            self.spin(0.1)
        self._transition("deactivate", ["recorder"])
