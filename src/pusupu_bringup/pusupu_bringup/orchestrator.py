"""The whole ROS 2 graph, one OS process per node, in lockstep sim time (``pusupu run``).

:class:`GraphRun` (driven by :func:`pusupu_bringup.driver.drive`) composes :mod:`pusupu_bringup.graph_startup` (domain, parameters, run
folder, children, lifecycle order) and :mod:`pusupu_bringup.graph_monitor` (what the
nodes report while it runs, progress, the run's
:class:`~pusupu_bringup.graph_monitor.Fault`); the options it shares with ``pusupu
simulate`` are in :mod:`pusupu_sim.run_options`.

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
   others publish from their configure on); then the others are configured, all four
   at once; then the
   orchestrator waits until every publisher/subscriber pair of
   :data:`pusupu_ros.lockstep.GRAPH` is in the graph (``count_publishers`` /
   ``count_subscribers`` and the endpoints' node names), plus ``settle_s`` for the DDS
   readers and writers to match; then ``pmac``, ``dsp``, ``planner`` and, last, the
   ``plant`` are activated, so nothing is published before its readers exist. Each
   phase of 1-4 prints a line with its time on stderr as it ends (the summary's
   ``startup``: :class:`pusupu_bringup.graph_startup.StartupPhases`).
5. Progress (tqdm on stderr: sim time, wall time, real-time factor) from ``/clock``.
   The end is the plant's ``run complete`` status (its last step). A child that exits,
   an ERROR status on ``/diagnostics`` from a node, or no progress of the plant's step
   for ``command_timeout_s + stall_margin_s`` (at least four plant status periods) ends
   the run as a fault: the reason (which
   node, how, when in wall and sim time) is printed and the exit code is 1; a plant
   that waited in vain for a command names the node that stalled (``stalled_node``).
   Only this run's nodes are listened to (their statuses carry the run's token). SIGINT,
   SIGTERM and SIGHUP stop the run (exit 128 + signal number). Every path stops every
   child (recorder last), so the bag is closed properly whenever the recorder is alive;
   when the orchestrator dies without stopping them (SIGKILL), the kernel sends each
   node SIGCONT (``node_base.die_with_parent``: it also resumes a node stopped with
   SIGSTOP) and they end, the recorder closing its bag (``node_base.end_orphan``: the
   kernel ends one still there after ``ORPHAN_EXIT_S``).
6. After a complete run the nodes are deactivated (plant first); each sends a final
   status with its per-topic published counts (``published TOPIC`` key-values, see
   :class:`pusupu_ros.lockstep.CountedDiagnostics`); the orchestrator waits until the
   recorder's own counts status has them all, then deactivates the recorder and stops
   every child.
7. The run folder gets ``bag/`` (``metadata.yaml``, ``bag_0.mcap``), ``summary.json``
   and the figures. Everything in the summary and the figures is computed from the bag
   read back with :mod:`pusupu_bag.reader` (the ``mcap`` library and its ROS 2
   decoder), never from in-memory results: the keys of ``pusupu simulate`` plus
   ``engine: "graph"``, ``nodes`` (name -> exit code), ``topics`` (name ->
   ``{"published", "recorded"}``: published from the nodes' final statuses, recorded
   counted in the bag; ``/diagnostics`` counts the statuses of the four model nodes,
   not the recorder's own), ``timing`` (the plant's
   tick timing, each mode's own keys: docs/guide/realtime.md "Timing keys"), ``fault`` when there was one, and ``max_abs_diff_vs_inprocess`` with
   ``--compare-inprocess`` (the same scenario stepped by ``run_in_process``, compared
   on every recorded signal). A signal or a failed write (a full disk) while these are
   made still ends with a summary naming it (``finish_error`` when the run had its own
   fault).

Exit codes: 0 complete; 1 fault (node died, ERROR status, timeout, counts mismatch);
2 bad input; 3 complete, but a node accepted a parameter change while it ran (``ros2
param set`` from anywhere on the domain: the results are not those of ``params.yaml``;
the summary's ``parameters_changed_during_run`` and ``parameter_changes``, a warning on
stderr; ``--lock-parameters`` refuses such changes); 128 + N stopped by signal N. A fault
or a signal takes precedence over 3.
"""

from __future__ import annotations

import errno
import os
import secrets
import signal
import sys
import time
from pathlib import Path

from pusupu_common.timebase import control_period_ns
from pusupu_common.stop_signals import STOP_SIGNALS, StopRequested, raise_on_signals
from pusupu_common.validation import InputError, in_range

from pusupu_analysis import results
from pusupu_bringup import graph_params as gp
from pusupu_analysis import run_params
from pusupu_bringup.run_control import RunControl
from pusupu_bringup.supervisor import ChildDied, Supervisor
from pusupu_bringup.graph_monitor import Fault, FaultStop, GraphMonitor, Watch
from pusupu_bringup.graph_startup import (MODEL_NODES, NODES, LifecycleSequence, StartupPhases, child_specs, claim_domain,
                            graph_defaults, node_params, prepare_run_folder)
from pusupu_common.runs import NotWritten, write_summary, write_text
from pusupu_scenarios.scenario import robot_scenario_from_dict
from pusupu_scenarios.scenario_files import resolve
from pusupu_sim.dou_example import run_dou_example
from pusupu_sim.engine import plan_scenario, run_in_process, steps_until


#: ``pusupu run``'s exit code for a complete run whose nodes accepted a parameter change
EXIT_PARAMETERS_CHANGED = 3


def parameter_change_warnings(summary: dict) -> list[str]:
    """What ``pusupu run`` warns of on stderr from a summary: the run-time parameter
    changes (``parameters_changed_during_run``) and those that no step used
    (``parameter_changes_without_effect``)."""
    changes = summary.get("parameter_changes") or []
    if not summary.get("parameters_changed_during_run"):
        return []
    def one(c):
        return f"{c['node']}.{c['parameter']} {c['from']!r} -> {c['to']!r} at sim time {c['sim_time_s']:.3f} s"
    out = [f"the parameters changed while the run ran ({len(changes)} change{'s' if len(changes) != 1 else ''}: "
           + "; ".join(one(c) for c in changes[:5]) + ("; ..." if len(changes) > 5 else "")
           + "): its results are not those of params.yaml (--lock-parameters refuses such changes)"]
    out += [f"{one(c)} was accepted after the run's last step: no step used it"
            for c in summary.get("parameter_changes_without_effect") or []]
    return out


#: --rate: at most R x real time; below 0.01 a step at a low control rate would take
#: longer than the stall window, above 1000 it is no pacing (the plant's parameter range)
RATE_RANGE = (0.01, 1000.0)


def check_rate(rate, realtime: bool) -> float:
    """``--rate R`` as the plant's ``lockstep_rate``: InputError (exit 2) with the allowed
    range, and with ``--realtime`` (which runs at 1.0 x real time by construction)."""
    if realtime:
        raise InputError("--rate", rate, "no --rate with --realtime (a real-time run goes at 1.0 x real time); "
                                         "--rate paces lockstep")
    try:
        return in_range("--rate", rate, *RATE_RANGE)
    except InputError:
        raise InputError("--rate", rate, f"a number in [{RATE_RANGE[0]}, {RATE_RANGE[1]}] (at most R x real "
                                         "time)") from None


def add_dou_example(run_dir: Path, scenario, summary: dict) -> None:
    """Dou's numerical example on the scenario's geometry, beside the graph run:
    ``dou_example/`` (the files of ``pusupu dou``) and its peaks in the summary
    under ``dou_example`` (``peak_branch_force_N`` by method, ``per_branch_peak_N``)."""
    dou = run_dou_example(out_dir=run_dir / "dou_example", geometry=scenario.geometry)
    summary["dou_example"] = {"folder": "dou_example", "peak_branch_force_N": dou["peak_branch_force_N"],
                              "per_branch_peak_N": dou["per_branch_peak_N"],
                              "paper_peak_branch_force_N": dou["paper_peak_branch_force_N"]}
    write_summary(run_dir, summary)


# --------------------------------------------------------------------------- the run

class GraphRun:
    """One graph run: :meth:`prepare`, :meth:`execute`, :meth:`finish` (what ``main`` does).

    Start-up and lifecycle order come from :mod:`pusupu_bringup.graph_startup`, the
    watch while it runs (progress, stalls, the :class:`~pusupu_bringup.graph_monitor.Fault`)
    from :mod:`pusupu_bringup.graph_monitor`. ``duration_s``: run the plant only up to
    this sim time (the steps of the plan up to it; the planner still plans the whole
    scenario, as ``run_in_process`` does when it cuts at ``duration_s``); None: all of it.
    ``progress``: the progress bar and the start-up phases on stderr as they end (kept in
    the summary's ``startup`` either way: graph_startup.StartupPhases), timed from ``t0``
    (``time.monotonic()``; None: now)."""

    def __init__(self, scenario: str, position_controller: str = "imc", force_controller: str = "fofpid",
                 load_cell_noise_std_N: float | None = None, realtime: bool = False, cfg: dict | None = None,
                 overrides: dict | None = None, progress: bool = True, duration_s: float | None = None,
                 t0: float | None = None):
        self.phases = StartupPhases(out=sys.stderr if progress else None, t0=time.monotonic() if t0 is None else t0)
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
        self.n_steps = steps_until(sc, self.table, duration_s, "GraphRun")
        self.dt_ns = control_period_ns(sc.control_rate_hz)
        self.position_controller, self.force_controller = position_controller, force_controller
        self.noise = load_cell_noise_std_N
        self.realtime = bool(realtime)
        self.cfg = dict(graph_defaults(), **(cfg or {}))
        self.overrides = overrides or {}
        self.progress = progress
        self.exit_codes: dict = {}
        self.run_dir: Path | None = None
        self.wall_s = 0.0
        self.domain_id = None
        self.cpu_s: dict = {}
        self.lease = None                 # claim_domain()
        self.sup = None                   # execute(): the Supervisor
        self.ros = None                   # execute(): the supervisor's graph/lifecycle client
        self.finish_code = 0              # 128 + N when a signal stopped finish()
        self.summary: dict | None = None  # as far as finish() got
        # every status of this run's nodes carries it (node_base.RUN_TOKEN_ENV): a node of
        # another graph on the same domain cannot end this run
        self.run_token = secrets.token_hex(8)
        self.monitor = GraphMonitor(NODES, self.run_token, self.dt_ns, self.n_steps, MODEL_NODES)
        self.params()                 # every node parameter checked before anything starts
        self.snapshot.verify()        # and the files unchanged since they were read
        self.phases.done("checked", f"scenario {sc.name} checked and planned ({self.n_steps} steps), "
                                    "parameters checked")

    # -- what the run found (graph_monitor)
    @property
    def watch(self) -> Watch:
        return self.monitor.watch

    @property
    def fault_record(self) -> Fault | None:
        """The run's fault (the first one found), None while there is none."""
        return self.monitor.fault

    @property
    def fault(self) -> dict | None:
        """The run's fault as the summary has it (:meth:`Fault.as_dict`), or None."""
        return None if self.monitor.fault is None else self.monitor.fault.as_dict()

    def _set_fault(self, kind: str, node: str | None, message: str) -> None:
        """A fault found by a check of the results (no sim time in its message)."""
        self.monitor.set_fault(self.monitor.fault_now(kind, node, message))

    def _published_totals(self) -> dict[str, int]:
        return self.monitor.published_totals()

    # -- the environment
    def claim_domain(self) -> int:
        """Hold this run's ROS domain (:func:`pusupu_bringup.graph_startup.claim_domain`):
        ``InputError`` (exit 2, nothing started or written) when nodes of our names are
        already on it."""
        self.lease = claim_domain(self.cfg["connect_timeout_s"])
        self.domain_id = self.lease.domain_id
        self.phases.done("domain", f"ROS domain {self.domain_id} held")
        return self.domain_id

    def stall_s(self) -> float:
        """Wall time without progress after which the run is stuck [s]: command_timeout_s +
        stall_margin_s, and at least four of the plant's status periods (the plant's step
        reaches the orchestrator in those statuses: with a longer period than the window, a
        healthy run was stopped as stuck)."""
        period = run_params.SCHEMAS["plant"].resolved(self.overrides.get("plant", {}))["status_period_s"]
        return max(float(self.cfg["command_timeout_s"]) + float(self.cfg["stall_margin_s"]), 4.0 * float(period))

    # -- files
    def params(self) -> dict:
        """The nodes' parameters, checked against their schemas (run_params.SCHEMAS);
        before :meth:`prepare` the run-folder paths are empty."""
        return self._params_in(self.run_dir)

    def _params_in(self, run_dir: Path | None) -> dict:
        return node_params(self.scenario, self.cfg, run_dir, self.position_controller, self.force_controller,
                           self.n_steps, self.noise, self.realtime, self.overrides)

    def prepare(self, out: str | None = None) -> Path:
        """The run folder: ``config/`` (the copies the nodes read) and ``params.yaml``."""
        name = f"run-{self.scenario.name}-{self.position_controller}-{self.force_controller}"
        self.run_dir, self.params_file = prepare_run_folder(self.snapshot, name, out, self._params_in)
        self.phases.done("run_folder", f"run folder {self.run_dir}")
        return self.run_dir

    # -- the live part
    def execute(self) -> int:
        """Start, connect, configure, activate, run, stop. Returns 0, or 128 + signal."""
        mon = self.monitor
        specs = child_specs(self.params_file, self.run_token, bool(self.cfg["lock_parameters"]))
        old = {s: signal.getsignal(s) for s in STOP_SIGNALS}
        raise_on_signals()
        mon.t0 = time.monotonic()
        t_start = None
        code = 0
        sup = None
        try:
            sup = Supervisor(specs, log_dir=self.run_dir / "logs", lease=self.lease)
            self.sup = sup
            self.domain_id = sup.domain_id
            sup.start()
            self.phases.done("started", f"started {len(sup.children)} nodes")
            mon.attach(sup.children, sup.raise_if_died)
            self.ros = sup.ros()
            mon.run_control = RunControl(self.ros.node, self.realtime)     # pause / resume / step
            seq = LifecycleSequence(sup, self.ros.node, self._spin, self.cfg, self.phases)
            seq.wait_for_nodes()
            mon.subscribe(self.ros)   # a death before this has no sim time to wait for
            seq.bring_up(mon.check_errors)
            t_start = time.monotonic()
            cpu0 = self._cpu()
            seq.activate_plant()
            self.wall_s = mon.run_until_done(t_start, self.stall_s(), self.progress)
            cpu1 = self._cpu()
            self.cpu_s = {n: round(cpu1[n] - cpu0[n], 3) for n in cpu0 if n in cpu1}
            seq.deactivate_all(mon.drained)
        except ChildDied as exc:
            mon.child_died(exc.exits, also=str(exc))
        except FaultStop:
            pass                          # the monitor has the fault
        except StopRequested as exc:
            mon.set_fault(mon.fault_now("signal", None, f"stopped by {signal.Signals(exc.signum).name} ",
                                        names_sim_time=True))
            code = 128 + exc.signum
        except (TimeoutError, RuntimeError) as exc:
            mon.set_fault(mon.fault_now("timeout" if isinstance(exc, TimeoutError) else "lifecycle", None, str(exc)))
        finally:
            if not self.wall_s and t_start is not None:
                self.wall_s = time.monotonic() - t_start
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
        return code

    def _cpu(self) -> dict[str, float]:
        """CPU seconds (user + system) used so far by each child and by this process."""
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

    def _spin(self, seconds: float) -> None:
        """Serve the orchestrator's callbacks (the /diagnostics subscription) for ``seconds``."""
        end = time.monotonic() + seconds
        while True:
            self.ros.executor.spin_once(timeout_sec=min(0.05, max(0.0, end - time.monotonic())))
            if time.monotonic() >= end:
                return

    # -- after the run: everything from the bag
    def finish(self, compare: bool = False, extra=None) -> dict | None:
        """The results (:meth:`_finish`, then ``extra(run_dir, scenario, summary)``), so
        that whatever ends them ends with a summary naming why: SIGINT/SIGTERM/SIGHUP
        while the bag is read or the figures drawn (``finish_code`` = 128 + N), a full
        disk or another OSError at any write. Returns the summary written, or None when
        not even that could be written (the fault is then only on stderr)."""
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
        summary = dict(self.summary or self._summary_head())     # figures: those written whole
        if self.fault is None:
            self._set_fault(kind, None, message)
        else:
            summary["finish_error"] = {"kind": kind, "message": message}
            self.monitor.fault = self.monitor.fault.followed_by(f"; then {message}")
        summary["fault"] = self.fault
        try:
            try:
                write_summary(self.run_dir, summary)
            except ValueError:            # a half-made value (inf): the head and the fault then
                summary = dict(self._summary_head(), fault=self.fault)
                write_summary(self.run_dir, summary)
        except OSError as exc:
            self.monitor.fault = self.monitor.fault.followed_by(f" (summary.json not written either: {exc})")
            return None
        return summary

    def _summary_head(self) -> dict:
        return {"engine": "graph", "scenario": self.scenario.name, "realtime_mode": self.realtime,
                "ros_domain_id": self.domain_id, "nodes": {n: self.exit_codes.get(n) for n in NODES},
                "startup": self.phases.as_dict(), "parameters_locked": bool(self.cfg["lock_parameters"])}

    def _finish(self, compare: bool = False) -> dict:
        bag_dir = self.run_dir / "bag"
        summary: dict = self._summary_head()
        self.summary = summary
        if not (bag_dir / "metadata.yaml").exists() and not list(bag_dir.glob("*.mcap")):
            summary["fault"] = self.fault or {"kind": "no_bag", "message": "no bag was written"}
            write_summary(self.run_dir, summary)
            return summary
        # the results from the bag, as pusupu analyze computes them (one implementation);
        # a killed recorder: what is intact
        gains = run_params.controller_params(self.params())      # what the controllers started with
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
            except NotWritten as exc:        # a full disk: the fault summary keeps what was written
                summary["figures"] = exc.written or []
                summary["files_not_written"] = [p.name for p in exc.paths]
                raise
        summary["cpu_s_during_run"] = self.cpu_s
        steps_run = (summary.get("timing") or {}).get("ticks")       # the plant's own count
        if self.cpu_s and steps_run:
            summary["cpu_us_per_step"] = results.cpu_per_step_us(self.cpu_s, steps_run)
        write_text(self.run_dir / "logs" / "diagnostics_seen.txt",
                   "".join(f"{t} {n} {m}\n" for t, n, m in self.watch.seen))
        sc = self.scenario
        if compare and self.fault is None:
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
                self.monitor.fault = self.monitor.fault.measured_until(rb.last_joint_state_ns * 1e-9)
            summary["fault"] = self.fault
        write_summary(self.run_dir, summary)
        return summary

