"""``pusupu run``: the whole ROS 2 graph, one OS process per node, in lockstep sim time.

Order of a run (docs/design.md §11.5):

1. The scenario is validated fully (strict loading and the whole plan) before anything
   starts; a bad one exits 2 with the reason. So is the environment: ROS_DOMAIN_ID, a
   domain no other pusupu run holds (a lock file per domain) and with no node of our
   names already on it (exit 2, no run folder).
2. A new run folder; ``config/`` with the copies of what the nodes read (the scenario
   as validated, its geometry file, every packaged configuration YAML: taken before
   validation, see :class:`pusupu_bringup.graph_params.ConfigSnapshot`) and
   ``params.yaml`` (standard ROS params file) for the five nodes, pointing at them;
   every value in it checked against the node's parameter schema first (exit 2).
3. The children ``recorder``, ``planner``, ``pmac``, ``dsp``, ``plant`` start (own
   ROS_DOMAIN_ID unless the user set one; logs in ``logs/``) and are waited for by name
   and lifecycle services.
4. ``recorder`` is configured and activated first (so it records every status the
   others publish from their configure on); then the others are configured; then the
   orchestrator waits until every publisher/subscriber pair of
   :data:`pusupu_common.lockstep.GRAPH` is in the graph (``count_publishers`` /
   ``count_subscribers`` and the endpoints' node names), plus ``settle_s`` for the DDS
   readers and writers to match; then ``pmac``, ``dsp``, ``planner`` and, last, the
   ``plant`` are activated, so nothing is published before its readers exist.
5. Progress (tqdm on stderr: sim time, wall time, real-time factor) from ``/clock``.
   The end is the plant's ``run complete`` status (its last step). A child that exits,
   an ERROR status on ``/diagnostics`` from a node, or ``/clock`` silent for
   ``command_timeout_s + stall_margin_s`` ends the run as a fault: the reason (which
   node, how, when in wall and sim time) is printed and the exit code is 1; a plant
   that waited in vain for a command names the node that stalled (``stalled_node``).
   Only this run's nodes are listened to (their statuses carry the run's token). SIGINT,
   SIGTERM and SIGHUP stop the run (exit 128 + signal number). Every path stops every
   child (recorder last), so the bag is closed properly whenever the recorder is alive;
   when the orchestrator dies without stopping them (SIGKILL), the kernel sends each
   node SIGTERM (``node_base.die_with_parent``) and they end, the recorder closing its
   bag.
6. After a complete run the nodes are deactivated (plant first); each sends a final
   status with its per-topic published counts (``published TOPIC`` key-values, see
   :class:`pusupu_common.lockstep.CountedDiagnostics`); the orchestrator waits until the
   recorder's own counts status has them all, then deactivates the recorder and stops
   every child.
7. The run folder gets ``bag/`` (``metadata.yaml``, ``bag_0.mcap``), ``summary.json``
   and the figures. Everything in the summary and the figures is computed from the bag
   read back with :mod:`pusupu_bringup.bag` (the ``mcap`` library and its ROS 2
   decoder), never from in-memory results: the keys of ``pusupu simulate`` plus
   ``engine: "graph"``, ``nodes`` (name -> exit code), ``topics`` (name ->
   ``{"published", "recorded"}``: published from the nodes' final statuses, recorded
   counted in the bag; ``/diagnostics`` counts the statuses of the four model nodes,
   not the recorder's own), ``timing`` (the plant's
   tick timing, the same keys in lockstep and with ``--realtime``), ``fault`` when there was one, and ``max_abs_diff_vs_inprocess`` with
   ``--compare-inprocess`` (the same scenario stepped by ``run_in_process``, compared
   on every recorded signal). A signal or a failed write (a full disk) while these are
   made still ends with a summary naming it (``finish_error`` when the run had its own
   fault).

Exit codes: 0 complete; 1 fault (node died, ERROR status, timeout, counts mismatch);
2 bad input; 128 + N stopped by signal N.
"""

from __future__ import annotations

import errno
import signal
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

from pusupu_common.config import check_keys, shipped_yaml
from pusupu_common.validation import InputError
from pusupu_dynamics.trajectory import DouCircle

from . import graph_params as gp
from .runs import new_run_dir, write_summary
from .scenario import resolve, robot_scenario_from_dict, scenario_kind
from .simulate import add_controller_arguments, check_controller_arguments, print_robot_table

NODES = ("recorder", "planner", "pmac", "dsp", "plant")      # start order; stopped in reverse
MODULES = {"recorder": "pusupu_bringup.recorder_node", "planner": "pusupu_dynamics.planner_node",
           "pmac": "pusupu_position_ctrl.pmac_node", "dsp": "pusupu_force_ctrl.dsp_node",
           "plant": "pusupu_plant_sim.plant_node"}
MODEL_NODES = ("planner", "pmac", "dsp", "plant")
GRAPH_KEYS = {"startup_timeout_s", "connect_timeout_s", "settle_s", "transition_timeout_s", "stall_margin_s",
              "drain_timeout_s", "realtime_priority"}
# node parameters the orchestrator also uses or passes, with their defaults from the nodes' schemas
NODE_DEFAULTS = {"command_timeout_s": ("plant", "command_timeout_s"),
                 "lookahead_steps": ("planner", "lookahead_steps"),
                 "state_every_n_steps": ("pmac", "state_every_n_steps")}


def graph_defaults() -> dict:
    data = shipped_yaml("pusupu_bringup", "graph.yaml")
    check_keys(data, GRAPH_KEYS, where="pusupu_bringup/config/graph.yaml")
    return {**data, **{k: gp.SCHEMAS[n].default(p) for k, (n, p) in NODE_DEFAULTS.items()}}


# --------------------------------------------------------------------------- CLI

def register(sub) -> None:
    p = sub.add_parser("run", help="run a scenario on the ROS 2 node graph (one process per node)",
                       description=__doc__, formatter_class=__import__("argparse").RawDescriptionHelpFormatter)
    add_controller_arguments(p)
    p.add_argument("--realtime", action="store_true",
                   help="a servo loop on absolute wall-clock ticks instead of lockstep; late ticks, lateness "
                        "against each tick's deadline and the accumulated lag are reported")
    p.add_argument("--compare-inprocess", action="store_true",
                   help="also run the in-process engine and report the largest difference on every signal")
    p.add_argument("--command-timeout", type=float, default=None, metavar="S",
                   help="wall time the plant waits for a command before it is a fault [s] "
                        f"(default {graph_defaults()['command_timeout_s']})")
    p.add_argument("--set", action="append", default=[], metavar="NODE.PARAM=VALUE",
                   help="set a node parameter in the params file (VALUE read as YAML), e.g. "
                        "pmac.state_every_n_steps=10; repeatable")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.set_defaults(func=main)


def parse_sets(entries: list[str]) -> dict[str, dict]:
    """``--set`` entries checked against the nodes' parameter schemas (graph_params)."""
    return gp.parse_sets(entries)


def main(args) -> int:
    path = resolve(args.scenario)
    kind, _ = scenario_kind(path)
    if kind != "robot":
        raise InputError("--scenario", args.scenario, "a robot scenario (pusupu run starts the whole graph)")
    check_controller_arguments(args)
    cfg = graph_defaults()
    if args.command_timeout is not None:
        cfg["command_timeout_s"] = args.command_timeout      # checked with the plant's schema
    run = GraphRun(str(path), args.position_controller, args.force_controller, args.load_cell_noise_std,
                   realtime=args.realtime, cfg=cfg, overrides=parse_sets(args.set),
                   progress=not args.no_progress)
    # the environment (ROS_DOMAIN_ID, nobody else on it) before the run folder exists
    run.claim_domain()
    try:
        run.prepare(args.out)
    except OSError as exc:        # nothing started yet; a full disk is not bad input
        print(f"pusupu run: cannot write the run folder: {exc}", file=sys.stderr)
        return 1
    code = run.execute()
    dou = add_dou_example if isinstance(run.scenario.trajectory, DouCircle) else None
    summary = run.finish(compare=args.compare_inprocess, extra=dou)
    code = code or run.finish_code
    if summary is not None and "position_error_mm" in summary:
        print_robot_table(summary)
    if summary is not None and "max_abs_diff_vs_inprocess" in summary:
        print(f"max |graph - in-process| over every recorded signal: "
              f"{summary['max_abs_diff_vs_inprocess']['max']:.3g}")
    if run.fault:
        print(f"pusupu run: {run.fault['message']}", file=sys.stderr)
    print(f"run folder: {run.run_dir}")
    return code if code else (1 if run.fault else 0)


def add_dou_example(run_dir: Path, scenario, summary: dict) -> None:
    """Dou's numerical example on the scenario's geometry, beside the graph run:
    ``dou_example/`` (the files of ``pusupu dou``) and its peaks in the summary
    under ``dou_example`` (``peak_branch_force_N`` by method, ``per_branch_peak_N``)."""
    from .dou_example import run_dou_example
    dou = run_dou_example(out_dir=run_dir / "dou_example", geometry=scenario.geometry)
    summary["dou_example"] = {"folder": "dou_example", "peak_branch_force_N": dou["peak_branch_force_N"],
                              "per_branch_peak_N": dou["per_branch_peak_N"],
                              "paper_peak_branch_force_N": dou["paper_peak_branch_force_N"]}
    write_summary(run_dir, summary)
    peaks = dou["peak_branch_force_N"]
    print("Dou's numerical example: peak |F_qi| " + ", ".join(f"{m} {v:.1f} N" for m, v in peaks.items())
          + " (paper: {non_redundant:.0f} N non-redundant, {wls:.0f} N WLS)".format(
              **dou["paper_peak_branch_force_N"]["numerical"]))


# --------------------------------------------------------------------------- the run

class Fault(RuntimeError):
    pass


@dataclass
class Watch:
    """What the orchestrator learns from /clock and /diagnostics while it runs."""
    clock_ns: int = -1
    clock_wall: float = 0.0
    done: bool = False
    done_wall: float = 0.0
    errors: list = field(default_factory=list)          # (node, message, sim stamp ns)
    published: dict = field(default_factory=dict)       # node -> {topic: n}
    recorded_live: dict = field(default_factory=dict)   # topic -> n, from the recorder's status
    final: dict = field(default_factory=dict)           # node -> {key: value} of its last status
    seen: list = field(default_factory=list)            # (stamp ns, node, message) of every status
    plant_steps: list = field(default_factory=list)     # the step of every plant status, in order
    recorder_statuses: int = 0                          # counts statuses of the recorder received


class GraphRun:
    """One graph run: :meth:`prepare`, :meth:`execute`, :meth:`finish` (what ``main`` does)."""

    def __init__(self, scenario: str, position_controller: str = "imc", force_controller: str = "fofpid",
                 load_cell_noise_std_N: float | None = None, realtime: bool = False, cfg: dict | None = None,
                 overrides: dict | None = None, progress: bool = True):
        from pusupu_common.timebase import control_period_ns

        from .engine import plan_scenario
        # the files the nodes will read, taken once; this is what is validated and copied
        self.snapshot = gp.ConfigSnapshot(resolve(scenario))
        kind = self.snapshot.data.get("kind")
        if kind != "robot":
            raise InputError("kind", kind, "'robot' (pusupu run starts the whole graph)", str(self.snapshot.source))
        self.scenario = robot_scenario_from_dict(self.snapshot.scenario_data(), self.snapshot.source)
        sc = self.scenario
        # the whole plan, before anything starts: an unreachable trajectory is refused here
        # (kept for --compare-inprocess, which runs the engine on the same table)
        self.table = plan_scenario(sc)
        self.n_steps = self.table.n_steps
        self.dt_ns = control_period_ns(sc.control_rate_hz)
        self.position_controller, self.force_controller = position_controller, force_controller
        self.noise = load_cell_noise_std_N
        self.realtime = bool(realtime)
        self.cfg = dict(graph_defaults(), **(cfg or {}))
        self.overrides = overrides or {}
        self.progress = progress
        self.fault: dict | None = None
        self.watch = Watch()
        self.exit_codes: dict = {}
        self.run_dir: Path | None = None
        self.wall_s = 0.0
        self.domain_id = None
        self.cpu_s: dict = {}
        self.t0 = time.monotonic()        # execute() sets it again when the children start
        self.lease = None                 # claim_domain()
        self.finish_code = 0              # 128 + N when a signal stopped finish()
        self.summary: dict | None = None  # as far as finish() got
        self._clock_sub = None
        import secrets
        # every status of this run's nodes carries it (node_base.RUN_TOKEN_ENV): a node of
        # another graph on the same domain cannot end this run
        self.run_token = secrets.token_hex(8)
        self.params()                 # every node parameter checked before anything starts
        self.snapshot.verify()        # and the files unchanged since they were read

    # -- the environment
    def claim_domain(self) -> int:
        """Hold this run's ROS domain (ROS_DOMAIN_ID when set, else a free one) and check
        that no node with one of our names is already on it (an orphan of an old run,
        another graph). ``InputError`` (exit 2, nothing started or written) if so."""
        from .supervisor import LifecycleClient, claim_run_domain, participants_on_domain
        self.lease = claim_run_domain()
        self.domain_id = self.lease.domain_id
        others = participants_on_domain(self.domain_id)      # exact: bound ports
        taken: set = set()
        if others:
            try:
                probe = LifecycleClient(self.domain_id, node_name="pusupu_probe")
            except Exception:
                self.lease.release()
                raise
            try:
                # until the nodes of every participant there are discovered (one node at
                # least each), a name of ours is seen, or connect_timeout_s
                end = time.monotonic() + float(self.cfg["connect_timeout_s"])
                while time.monotonic() < end and not taken:
                    probe.executor.spin_once(timeout_sec=0.05)
                    names = {n.rsplit("/", 1)[-1] for n in probe.node_names()} - {"pusupu_probe"}
                    taken = names & set(NODES)
                    if len(names) >= others:
                        break
            finally:
                probe.close()
        if taken:
            self.lease.release()
            raise InputError("ROS_DOMAIN_ID", self.domain_id,
                             f"a domain without nodes named {', '.join(sorted(taken))} (they are already "
                             "running there: another graph, or processes left by an earlier run)")
        return self.domain_id

    # -- files
    def params(self) -> dict:
        """The nodes' parameters, checked against their schemas (graph_params.SCHEMAS);
        before :meth:`prepare` the run-folder paths are empty."""
        from pusupu_common import lockstep as ls
        sc, cfg = self.scenario, self.cfg
        run = self.run_dir
        conf = "" if run is None else str(run / "config")
        src = "" if run is None else str(run / "config" / gp.SCENARIO_COPY)
        rate = float(sc.control_rate_hz)
        p = {
            "recorder": {"bag_path": "" if run is None else str(run / "bag"),
                         "topics": [f"{t}:{ty}" for t, ty in {**{d: ls.TOPIC_TYPES[d] for d in ls.DIRECT_TOPICS},
                                                             **gp.EXTRA_TOPICS}.items()],
                         "block_topics": [f"{t}:{ls.TOPIC_TYPES[t]}" for t in ls.BLOCK_TOPICS]},
            "planner": {"scenario_file": src, "config_dir": conf, "control_rate_hz": rate,
                        "duration_s": float(sc.duration_s), "lookahead_steps": cfg["lookahead_steps"]},
            "pmac": {"controller": self.position_controller, "control_rate_hz": rate, "config_dir": conf,
                     "state_every_n_steps": cfg["state_every_n_steps"]},
            "dsp": {"controller": self.force_controller, "control_rate_hz": rate, "redundant": bool(sc.redundant),
                    "config_dir": conf, "state_every_n_steps": cfg["state_every_n_steps"],
                    "link_delay_periods": sc.link.delay_periods, "setpoint_hold_periods": sc.link.hold_periods},
            "plant": {"scenario_file": src, "config_dir": conf, "control_rate_hz": rate,
                      "n_steps": int(self.n_steps),
                      "command_timeout_s": cfg["command_timeout_s"],
                      "load_cell_noise_std_N": -1.0 if self.noise is None else self.noise,
                      "realtime": self.realtime},
        }
        if self.realtime and int(cfg["realtime_priority"]) > 0:      # the critical chain: SCHED_FIFO
            for node in ("plant", "pmac", "dsp"):
                p[node]["realtime_priority"] = int(cfg["realtime_priority"])
        if self.realtime:
            # the planner runs at normal priority beside SCHED_FIFO controllers: half a
            # second of setpoints ahead, so a busy machine cannot starve pmac and dsp of them
            p["planner"]["lookahead_steps"] = max(int(cfg["lookahead_steps"]), int(0.5 * rate))
        where = {k: v for k, v in gp.RUN_SET.items() if v.startswith("--")}
        for node, values in self.overrides.items():
            p.setdefault(node, {}).update(values)
            where.update({(node, n): f"--set {node}.{n}" for n in values})
        return gp.check_node_params(p, where)

    def prepare(self, out: str | None = None) -> Path:
        """The run folder: ``config/`` (the copies the nodes read) and ``params.yaml``."""
        from pusupu_common.node_base import write_params_file
        name = f"run-{self.scenario.name}-{self.position_controller}-{self.force_controller}"
        self.run_dir = new_run_dir(name, out)
        self.snapshot.write(self.run_dir)
        self.params_file = write_params_file(self.run_dir / "params.yaml", self.params())
        return self.run_dir

    # -- the live part
    def execute(self) -> int:
        """Start, connect, configure, activate, run, stop. Returns 0, or 128 + signal."""
        from pusupu_common.node_base import RUN_TOKEN_ENV, params_file_args

        from .supervisor import STOP_SIGNALS, ChildDied, ChildSpec, StopRequested, Supervisor, raise_on_signals

        specs = [ChildSpec.module(n, MODULES[n], *params_file_args(self.params_file),
                                  env={RUN_TOKEN_ENV: self.run_token}) for n in NODES]
        old = {s: signal.getsignal(s) for s in STOP_SIGNALS}
        raise_on_signals()
        self.t0 = time.monotonic()
        code = 0
        sup = None
        try:
            sup = Supervisor(specs, log_dir=self.run_dir / "logs", lease=self.lease)
            self.sup = sup
            self.domain_id = sup.domain_id
            sup.start()
            sup.wait_for_nodes(self.cfg["startup_timeout_s"])
            self._subscribe(sup.ros())
            tt = self.cfg["transition_timeout_s"]
            sup.transition_all("configure", ["recorder"], tt)
            sup.transition_all("activate", ["recorder"], tt)
            # The model nodes report on /diagnostics when they configure: their writers
            # must have matched the recorder's new reader first, or (volatile) a status
            # is lost. _wait_connected ends with settle_s for exactly that matching.
            for name in MODEL_NODES:
                self._wait_connected({"/diagnostics": (name, ("recorder",))}, settle=False)
            self._spin(self.cfg["settle_s"])
            sup.transition_all("configure", list(MODEL_NODES), tt)
            self._check_errors()
            from pusupu_common import lockstep as ls
            self._wait_connected(ls.GRAPH, settle=False)
            for name in ls.RECORD_PUBLISHERS:        # the record topic: four publishers, one reader
                self._wait_connected({ls.TOPIC_RECORD: (name, ("recorder",))}, settle=name == ls.RECORD_PUBLISHERS[-1])
            sup.transition_all("activate", ["pmac", "dsp", "planner"], tt)
            self.t_start = time.monotonic()
            cpu0 = self._cpu()
            sup.transition_all("activate", ["plant"], tt)
            self._loop()
            cpu1 = self._cpu()
            self.cpu_s = {n: round(cpu1[n] - cpu0[n], 3) for n in cpu0 if n in cpu1}
            self._deactivate_all()
        except ChildDied as exc:
            e = exc.exits[0]
            if e.name != "plant":
                self._await_fresh_sim_time()
            why = self._last_error_line(e.name)
            self._set_fault("died", e.name, f"node {e.name} died (exit code {e.returncode}) "
                            f"{e.after_s:.2f} s after it started, at sim time {self._sim_s():.3f} s"
                            + (f" ({why})" if why else "")
                            + (f"; also: {exc}" if len(exc.exits) > 1 else ""))
        except Fault:
            pass
        except StopRequested as exc:
            self._set_fault("signal", None, f"stopped by {signal.Signals(exc.signum).name} at sim time "
                            f"{self._sim_s():.3f} s")
            code = 128 + exc.signum
        except (TimeoutError, RuntimeError) as exc:
            self._set_fault("timeout" if isinstance(exc, TimeoutError) else "lifecycle", None, str(exc))
        finally:
            if not self.wall_s and getattr(self, "t_start", None):
                self.wall_s = time.monotonic() - self.t_start
            try:
                if sup is not None:
                    # a signal during the stop must not leave children behind
                    for s in old:
                        signal.signal(s, signal.SIG_IGN)
                    self.exit_codes = sup.stop()
                    sup.close()
            finally:
                for s, h in old.items():
                    signal.signal(s, h)
                if getattr(self, "_bar", None) is not None:
                    self._bar.close()
        return code

    def _cpu(self) -> dict[str, float]:
        """CPU seconds (user + system) used so far by each child and by this process."""
        import os
        tick = os.sysconf("SC_CLK_TCK")
        out = {}
        for name, child in self.sup.children.items():
            try:
                fields = Path(f"/proc/{child.proc.pid}/stat").read_text().rsplit(")", 1)[1].split()
                out[name] = (int(fields[11]) + int(fields[12])) / tick
            except (OSError, IndexError, ValueError, AttributeError):
                pass
        t = os.times()
        out["orchestrator"] = t.user + t.system
        return out

    def _sim_s(self) -> float:
        return max(self.watch.clock_ns, 0) * 1e-9

    def _set_fault(self, kind: str, node: str | None, message: str) -> None:
        if self.fault is None:
            self.fault = {"kind": kind, "node": node, "message": message,
                          "wall_s": round(time.monotonic() - self.t0, 3), "sim_time_s": self._sim_s()}

    def _subscribe(self, ros) -> None:
        from diagnostic_msgs.msg import DiagnosticArray

        from pusupu_common import lockstep as ls
        self.ros = ros
        # Progress from the plant's periodic status (its step = the /clock it published),
        # not from a /clock subscription: at 1 kHz that subscription cost this process
        # about 0.45 ms of CPU per step, a sixth of the whole graph's (bench_graph.py).
        ros.node.create_subscription(DiagnosticArray, ls.TOPIC_DIAGNOSTICS, self._on_diag, ls.DATA_QOS)

    def _on_diag(self, arr) -> None:
        from diagnostic_msgs.msg import DiagnosticStatus

        from pusupu_common import lockstep as ls
        from pusupu_common.node_base import RUN_TOKEN_KEY
        w = self.watch
        stamp = ls.stamp_ns(arr.header.stamp)
        for st in arr.status:
            node = st.hardware_id.lstrip("/")
            values = {kv.key: kv.value for kv in st.values}
            # only this run's nodes: by name and by the run's token (a node of another
            # graph on this domain, even one with our names, must not end this run)
            if node not in NODES or values.pop(RUN_TOKEN_KEY, None) != self.run_token:
                continue
            w.seen.append((stamp, node, st.message))
            if node == "recorder":
                if st.name.endswith(": " + ls.STATUS_COUNTS_NAME):
                    w.recorded_live = {k[len(ls.RECORDED_PREFIX):]: int(v) for k, v in values.items()
                                       if k.startswith(ls.RECORDED_PREFIX)}
                    w.recorder_statuses += 1
                continue
            counts = ls.counts_of(st)
            if counts:
                w.published[node] = counts
                w.final[node] = values
            if st.level == DiagnosticStatus.ERROR:
                w.errors.append((node, st.message, stamp))
            if node == "plant" and ls.KEY_STEP in values:
                w.plant_steps.append(int(values[ls.KEY_STEP]))
                ns = int(values[ls.KEY_STEP]) * self.dt_ns
                if ns > w.clock_ns:
                    w.clock_ns, w.clock_wall = ns, time.monotonic()
            if node == "plant" and st.message == ls.STATUS_RUN_COMPLETE and not w.done:
                w.done, w.done_wall = True, time.monotonic()
                w.clock_ns = max(w.clock_ns, (self.n_steps - 1) * self.dt_ns)

    def _check_errors(self) -> None:
        if self.watch.errors:
            node, message, stamp = self.watch.errors[0]
            culprit, why = (None, "")
            if node == "plant" and message.startswith("command timeout"):
                culprit, why = self._who_stalled(stamp)
            self._set_fault("error", node, f"node {node} reported an ERROR at sim time {stamp * 1e-9:.3f} s: "
                            f"{message}" + (f"; {why}" if why else ""))
            if culprit is not None:
                self.fault["stalled_node"] = culprit
            raise Fault(self.fault["message"])

    def _who_stalled(self, stamp_ns: int, timeout_s: float = 5.0) -> tuple[str | None, str]:
        """Which node held the lockstep up when the plant waited in vain for a command at
        step k = ``stamp_ns`` / dt: a stopped process (``T`` in /proc), else the first one
        along the chain whose output for step k never reached the recorder: the planner
        (setpoints), else pmac/dsp (commands); with both commands recorded, the plant
        itself did not take them in time. The recorder's counts come from its periodic
        status: one received after the fault is waited for (bounded by ``timeout_s``)."""
        from pusupu_common import lockstep as ls
        w = self.watch
        k = stamp_ns // self.dt_ns
        for name in ("planner", "pmac", "dsp", "plant"):
            if _process_state(self.sup.children[name].proc.pid) == "T":
                return name, f"node {name} is stopped (process state T): it stalled the graph at step {k}"
        n0, end = w.recorder_statuses, time.monotonic() + timeout_s
        try:
            while w.recorder_statuses == n0 and time.monotonic() < end:
                self.ros.executor.spin_once(timeout_sec=0.05)
        except Exception:  # noqa: BLE001 - best effort on the fault path
            pass
        if w.recorder_statuses == n0:
            return None, ""
        rec = w.recorded_live
        chain = (("planner", (ls.TOPIC_SLIDER_REFERENCE, ls.TOPIC_FORCE_SETPOINT)),
                 ("pmac", (ls.TOPIC_PMAC_COMMAND,)), ("dsp", (ls.TOPIC_DSP_COMMAND,)))
        for name, topics in chain:
            have = min(rec.get(t, 0) for t in topics)       # steps 0 .. have - 1 recorded
            if have <= k:
                return name, (f"node {name} stalled: its {' and '.join(topics)} reached step {have - 1} "
                              f"only (recorder's counts), the plant waited at step {k}")
        return "plant", (f"the pmac and dsp commands for step {k} were sent (recorded), the plant did not "
                         f"take them in time: the plant stalled")

    def _await_fresh_sim_time(self, timeout_s: float = 10.0) -> None:
        """After another node died: the plant's sim time now, not the plant's last
        periodic status (0.25 s of wall time old, more on a loaded machine; the bag
        cannot tell when the recorder died). A /clock subscription made now takes only
        ticks published after it matched, so after the death: wait for one. A plant that
        does not step any more (a controller or the planner died: it waits for a command)
        publishes no tick; its statuses then tell its step: two received after the
        subscription with the same step mean it stands still. Bounded by ``timeout_s``
        and by the plant's own end."""
        if getattr(self, "ros", None) is None:
            return
        from rosgraph_msgs.msg import Clock

        from pusupu_common import lockstep as ls
        w = self.watch
        fresh: list[int] = []
        try:
            if self._clock_sub is None:
                self._clock_sub = self.ros.node.create_subscription(
                    Clock, ls.TOPIC_CLOCK, lambda m: fresh.append(ls.stamp_ns(m.clock)), ls.CLOCK_QOS)
            n0 = len(w.plant_steps)
            end = time.monotonic() + timeout_s
            while not fresh and time.monotonic() < end and not w.done:
                if self.sup.children["plant"].proc.poll() is not None:
                    break
                steps = w.plant_steps[n0:]
                if len(steps) >= 2 and steps[-1] == steps[-2]:
                    break
                self.ros.executor.spin_once(timeout_sec=0.05)
            if fresh and max(fresh) > w.clock_ns:
                w.clock_ns, w.clock_wall = max(fresh), time.monotonic()
        except Exception:  # noqa: BLE001 - best effort on the fault path
            pass

    def _last_error_line(self, name: str) -> str:
        """The last line of a dead node's log when it is an exception (``OSError: [Errno
        28] No space left on device``), so the fault says why it died."""
        try:
            path = self.sup.children[name].log_path
            with open(path, "rb") as f:
                f.seek(0, 2)
                f.seek(max(0, f.tell() - 4096))
                lines = [ln.strip() for ln in f.read().decode(errors="replace").splitlines() if ln.strip()]
        except (OSError, AttributeError, KeyError):
            return ""
        last = lines[-1] if lines else ""
        head = last.split(":", 1)[0]
        return last[:300] if head.endswith(("Error", "Exception", "Interrupt")) else ""

    def _spin(self, seconds: float) -> None:
        end = time.monotonic() + seconds
        while True:
            self.ros.executor.spin_once(timeout_sec=min(0.05, max(0.0, end - time.monotonic())))
            if time.monotonic() >= end:
                return

    def _wait_connected(self, graph: dict, settle: bool = True) -> None:
        """Until every (publisher node, subscriber nodes) pair of ``graph`` is visible,
        then ``settle_s`` more (unless ``settle`` is False) for the pairs to match."""
        node = self.ros.node
        deadline = time.monotonic() + self.cfg["connect_timeout_s"]
        while True:
            self.sup._raise_if_died()
            missing = []
            for topic, (pub, subs) in graph.items():
                pubs = {i.node_name for i in node.get_publishers_info_by_topic(topic)}
                have = {i.node_name for i in node.get_subscriptions_info_by_topic(topic)}
                if node.count_publishers(topic) < 1 or (pub is not None and pub not in pubs):
                    missing.append(f"{topic} publisher {pub}")
                missing += [f"{topic} subscriber {s}" for s in subs if s not in have]
                if node.count_subscribers(topic) < len(subs):
                    missing.append(f"{topic}: {node.count_subscribers(topic)} subscribers")
            if not missing:
                break
            if time.monotonic() > deadline:
                raise TimeoutError(f"graph not connected after {self.cfg['connect_timeout_s']} s: "
                                   + "; ".join(missing))
            self._spin(0.05)
        if settle:
            self._spin(self.cfg["settle_s"])

    def _loop(self) -> None:
        w = self.watch
        total_s = (self.n_steps - 1) * self.dt_ns * 1e-9
        bar = None
        if self.progress:
            from tqdm import tqdm
            bar = self._bar = tqdm(total=round(total_s, 3), unit="s", desc="sim time", file=sys.stderr,
                                   bar_format="{desc}: {n:.3f}/{total:.3f} s |{bar}| {postfix}")
        w.clock_wall = time.monotonic()
        stall = self.cfg["command_timeout_s"] + self.cfg["stall_margin_s"]
        last_ui = 0.0
        last_poll = 0.0
        while not w.done:
            self.ros.executor.spin_once(timeout_sec=0.05)
            now = time.monotonic()
            if now - last_poll > 0.1:
                last_poll = now
                self.sup._raise_if_died()
                self._check_errors()
                if now - w.clock_wall > stall:
                    culprit, why = self._who_stalled(w.clock_ns) if w.clock_ns >= 0 else (None, "")
                    self._set_fault("timeout", culprit, f"no /clock progress for {stall:.1f} s wall "
                                    f"(stuck at sim time {self._sim_s():.3f} s)" + (f"; {why}" if why else ""))
                    raise Fault(self.fault["message"])
            if bar is not None and now - last_ui > 0.2:
                last_ui = now
                self._update_bar(bar, now)
        self.wall_s = w.done_wall - self.t_start
        if bar is not None:
            self._update_bar(bar, w.done_wall)
            bar.close()
            self._bar = None

    def _update_bar(self, bar, now: float) -> None:
        sim = self._sim_s()
        wall = now - self.t_start
        bar.n = round(sim, 3)
        bar.set_postfix_str(f"wall {wall:.1f} s, RTF {sim / wall if wall > 0 else 0.0:.2f}", refresh=False)
        bar.refresh()

    def _deactivate_all(self) -> None:
        tt = self.cfg["transition_timeout_s"]
        for name in ("plant", "pmac", "dsp", "planner"):
            self.sup.transition_all("deactivate", [name], tt)
        # every final status (with the counts) must be in before the recorder stops
        deadline = time.monotonic() + self.cfg["drain_timeout_s"]
        while time.monotonic() < deadline:
            if set(MODEL_NODES) <= set(self.watch.published) and self._drained():
                break
            self._spin(0.1)
        self.sup.transition_all("deactivate", ["recorder"], tt)

    def _drained(self) -> bool:
        want = self._published_totals()
        got = self.watch.recorded_live
        return all(got.get(t, 0) >= n for t, n in want.items())

    def _published_totals(self) -> dict[str, int]:
        out: dict[str, int] = {}
        for node in MODEL_NODES:
            for t, n in self.watch.published.get(node, {}).items():
                out[t] = out.get(t, 0) + n
        return out

    # -- after the run: everything from the bag
    def finish(self, compare: bool = False, extra=None) -> dict | None:
        """The results (:meth:`_finish`, then ``extra(run_dir, scenario, summary)``), so
        that whatever ends them ends with a summary naming why: SIGINT/SIGTERM/SIGHUP
        while the bag is read or the figures drawn (``finish_code`` = 128 + N), a full
        disk or another OSError at any write. Returns the summary written, or None when
        not even that could be written (the fault is then only on stderr)."""
        from .supervisor import STOP_SIGNALS, StopRequested, raise_on_signals
        old = {s: signal.getsignal(s) for s in STOP_SIGNALS}
        raise_on_signals()
        try:
            summary = self._finish(compare)
            if extra is not None:
                extra(self.run_dir, self.scenario, summary)
            return summary
        except StopRequested as exc:
            for s in STOP_SIGNALS:        # a second signal must not cut the fault summary
                signal.signal(s, signal.SIG_IGN)
            self.finish_code = 128 + exc.signum
            return self._fault_summary("signal", f"stopped by {signal.Signals(exc.signum).name} while the "
                                                 "results were written (after the nodes had stopped)")
        except OSError as exc:
            for s in STOP_SIGNALS:
                signal.signal(s, signal.SIG_IGN)
            what = "the disk is full" if exc.errno == errno.ENOSPC else "a write failed"
            return self._fault_summary("write", f"the results are incomplete, {what}: {exc}")
        finally:
            for s, h in old.items():
                signal.signal(s, h)

    def _fault_summary(self, kind: str, message: str) -> dict | None:
        """The summary as far as :meth:`_finish` got, with the fault that stopped it (the
        run's own fault, when it had one, stays ``fault``; this one is ``finish_error``)."""
        summary = dict(self.summary or self._summary_head())
        summary.pop("figures", None)          # maybe half written
        if self.fault is None:
            self._set_fault(kind, None, message)
        else:
            summary["finish_error"] = {"kind": kind, "message": message}
            self.fault["message"] += f"; then {message}"
        summary["fault"] = self.fault
        try:
            try:
                write_summary(self.run_dir, summary)
            except ValueError:            # a half-made value (inf): the head and the fault then
                summary = dict(self._summary_head(), fault=self.fault)
                write_summary(self.run_dir, summary)
        except OSError as exc:
            self.fault["message"] += f" (summary.json not written either: {exc})"
            return None
        return summary

    def _summary_head(self) -> dict:
        return {"engine": "graph", "scenario": self.scenario.name, "realtime_mode": self.realtime,
                "ros_domain_id": self.domain_id, "nodes": {n: self.exit_codes.get(n) for n in NODES}}

    def _finish(self, compare: bool = False) -> dict:
        from . import results
        bag_dir = self.run_dir / "bag"
        summary: dict = self._summary_head()
        self.summary = summary
        if not (bag_dir / "metadata.yaml").exists() and not list(bag_dir.glob("*.mcap")):
            summary["fault"] = self.fault or {"kind": "no_bag", "message": "no bag was written"}
            write_summary(self.run_dir, summary)
            return summary
        # the results from the bag, as pusupu analyze computes them (one implementation);
        # a killed recorder: what is intact
        gains = gp.controller_params(self.params())      # what the controllers started with
        noise = self.noise if self.noise is not None else self.scenario.plant_config.load_cell.noise_std_N
        ctx = results.RunContext(dt_ns=self.dt_ns, realtime=self.realtime, run_token=self.run_token,
                                 scenario=self.scenario, position_controller=self.position_controller,
                                 force_controller=self.force_controller, noise_std_N=noise,
                                 node_params=self.params(), planned_steps=self.n_steps)
        rb = results.read_run_bag(bag_dir, ctx, recover=True, with_pose=compare)
        s = results.summary_from_run_bag(rb, ctx, published=self._published_totals(),
                                         plant_status=self.watch.final.get("plant", {}), wall_time_s=self.wall_s)
        s.update(summary)
        summary = self.summary = s
        mismatch = [t for t, c in summary["topics"].items() if c["published"] != c["recorded"]]
        if "analysis_error" not in summary:
            try:
                summary["figures"] = results.write_figures(self.run_dir, rb, ctx)
            except (InputError, ValueError, IndexError) as exc:
                summary["analysis_error"] = str(exc)
        summary["cpu_s_during_run"] = self.cpu_s
        (self.run_dir / "logs" / "diagnostics_seen.txt").write_text(
            "".join(f"{t} {n} {m}\n" for t, n, m in self.watch.seen))
        sc = self.scenario
        if compare and self.fault is None:
            from .engine import run_in_process
            ref = run_in_process(sc, self.position_controller, self.force_controller, load_cell_noise_std_N=self.noise,
                                 table=self.table, controller_params=gains)
            summary["max_abs_diff_vs_inprocess"] = results.compare_with_inprocess(rb, ref)
        if self.fault is None and mismatch:
            self._set_fault("counts", None, "published != recorded on " + ", ".join(
                f"{t} ({summary['topics'][t]['published']} vs {summary['topics'][t]['recorded']})" for t in mismatch))
        if self.fault is None and rb.n_steps != self.n_steps:
            self._set_fault("incomplete", None, f"the bag has {rb.n_steps} of {self.n_steps} steps")
        bad = {n: c for n, c in summary["nodes"].items() if c not in (0,)}
        if self.fault is None and bad:
            self._set_fault("exit_code", None, f"nodes exited with non-zero codes: {bad}")
        if self.fault is not None:
            # the live sim time comes from the plant's periodic status (coarse); the bag
            # knows the last step that was measured before the fault
            if rb.last_joint_state_ns is not None:
                last = rb.last_joint_state_ns * 1e-9
                if last > self.fault["sim_time_s"]:
                    old = f"at sim time {self.fault['sim_time_s']:.3f} s"
                    self.fault["message"] = self.fault["message"].replace(old, f"at sim time {last:.3f} s")
                    self.fault["sim_time_s"] = last
            summary["fault"] = self.fault
        write_summary(self.run_dir, summary)
        return summary


def _process_state(pid: int) -> str:
    """The state letter of a process (``R``, ``S``, ``T`` stopped, ...), '' if gone."""
    try:
        return Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except (OSError, IndexError):
        return ""
