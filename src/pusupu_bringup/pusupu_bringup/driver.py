"""The one driver of a graph run: ``pusupu run``, the API's ``run_graph`` and
``LiveGraph``, and ``pusupu compare --engine graph`` all run the graph through it.

:class:`GraphOptions` is what a run is asked to do (``pusupu run``'s options, typed);
:func:`plan` checks all of it and returns the :class:`~pusupu_bringup.orchestrator.GraphRun`
(InputError before anything starts or is written); :func:`drive` runs it (domain, run
folder, nodes, results from the bag) and returns the :class:`GraphOutcome`: run folder,
summary, exit code, fault, warnings. Nothing is printed here but the start-up phases
and the progress bar on stderr (``progress``); what ``pusupu run`` prints, its verb
prints from the outcome.

A run in a child process (the API's ``LiveGraph``: the graph in its own process and
ROS domain, so that the caller keeps its own rclpy context and signals) is this module
run as a program, ``python -m pusupu_bringup.driver OPTIONS.json ERROR.json``: the
options as a JSON file written by the parent, which chose the run folder (``out``)
itself; the outcome is that folder's ``summary.json`` and the exit code; bad input the
child finds (a domain another run holds) is written to ``ERROR.json`` (exit code 2).
"""

from __future__ import annotations

import json
import sys
from dataclasses import asdict, dataclass, field, fields
from pathlib import Path

from pusupu_common.runs import NotWritten
from pusupu_common.validation import InputError
from pusupu_dynamics.trajectory import DouCircle

from pusupu_bringup import graph_params as gp
from pusupu_bringup.graph_startup import graph_defaults, process_start_monotonic
from pusupu_bringup.orchestrator import (EXIT_PARAMETERS_CHANGED, GraphRun, add_dou_example, check_rate,
                                         parameter_change_warnings)
from pusupu_scenarios.scenario_files import resolve, scenario_kind
from pusupu_sim.run_options import DEFAULT_SCENARIO, check_controllers, check_noise_std


@dataclass(frozen=True)
class GraphOptions:
    """A graph run's options (those of ``pusupu run``).

    ``scenario``: a shipped robot scenario name or a path to its YAML;
    ``position_controller`` / ``force_controller``: the controllers of axes 1-5 and of
    branch 6; ``load_cell_noise_std_N``: the load-cell noise [N, 1 sigma] instead of the
    scenario's; ``set``: ``"NODE.PARAM=VALUE"`` node parameters (``--set``); ``realtime``:
    on the wall clock instead of lockstep; ``rate``: lockstep at most this many times real
    time; ``command_timeout_s``: the plant's wait for a command before it is a fault [s];
    ``chain_priority``: SCHED_FIFO priority of plant, pmac and dsp (0: normal);
    ``lock_parameters``: the nodes refuse parameter changes while it runs;
    ``compare_inprocess``: also run the in-process engine and compare every signal;
    ``duration_s``: run the plant only up to this sim time (None: all of it);
    ``dou_example``: Dou's numerical example beside a run on Dou's circle; ``progress``:
    the progress bar and start-up lines on stderr; ``out``: a new or empty run folder
    (None: a new one under the runs root). None for a number: graph.yaml's default.
    """

    scenario: str = DEFAULT_SCENARIO
    position_controller: str = "imc"
    force_controller: str = "fofpid"
    load_cell_noise_std_N: float | None = None
    set: tuple[str, ...] = ()
    realtime: bool = False
    rate: float | None = None
    command_timeout_s: float | None = None
    chain_priority: int | None = None
    lock_parameters: bool = False
    compare_inprocess: bool = False
    duration_s: float | None = None
    dou_example: bool = True
    progress: bool = True
    out: str | None = None

    def to_json(self) -> str:
        """These options as JSON text (:meth:`from_json` reads them back)."""
        return json.dumps(asdict(self))

    @classmethod
    def from_json(cls, text: str) -> "GraphOptions":
        data = json.loads(text)
        names = {f.name for f in fields(cls)}
        unknown = sorted(set(data) - names)
        if unknown:
            raise InputError("graph options", unknown, "keys of GraphOptions: " + ", ".join(sorted(names)))
        data["set"] = tuple(data.get("set") or ())
        return cls(**data)


@dataclass
class GraphOutcome:
    """How a graph run ended.

    ``run_dir``: its folder (None when it could not be made: ``write_error``);
    ``summary``: the summary written (None when not even that could be written);
    ``exit_code``: ``pusupu run``'s (0 complete, 1 fault, 3 complete but a node's
    parameters were changed while it ran, 128 + N stopped by signal N); ``fault``: the
    summary's fault (None: none); ``fault_message``: it in words; ``warnings``: the
    parameter changes while it ran, in words; ``dt_ns``: the control period [ns]."""

    run_dir: Path | None
    summary: dict | None
    exit_code: int
    fault: dict | None = None
    fault_message: str | None = None
    warnings: list[str] = field(default_factory=list)
    write_error: str | None = None
    dt_ns: int = 0


def plan(options: GraphOptions, t0: float | None = None) -> GraphRun:
    """Every check ``pusupu run`` makes before it starts (the scenario validated and
    planned, the controllers, the noise, the rate, every node parameter), as a
    :class:`GraphRun` ready to drive; InputError, nothing started or written, otherwise.
    ``t0``: the ``time.monotonic()`` the start-up phases are timed from (None: now)."""
    path = resolve(options.scenario)
    kind, _ = scenario_kind(path)
    if kind != "robot":
        raise InputError("--scenario", options.scenario, "a robot scenario (pusupu run starts the whole graph)")
    check_controllers(options.position_controller, options.force_controller)
    check_noise_std(options.load_cell_noise_std_N)
    cfg = graph_defaults()
    if options.command_timeout_s is not None:
        cfg["command_timeout_s"] = options.command_timeout_s      # checked with the plant's schema
    if options.chain_priority is not None:
        cfg["chain_priority"] = options.chain_priority          # checked with the nodes' schemas
    if options.lock_parameters:
        cfg["lock_parameters"] = True
    if options.rate is not None:
        cfg["lockstep_rate"] = check_rate(options.rate, options.realtime)
    return GraphRun(str(path), options.position_controller, options.force_controller, options.load_cell_noise_std_N,
                    realtime=options.realtime, cfg=cfg, overrides=gp.parse_sets(list(options.set)),
                    progress=options.progress, duration_s=options.duration_s, t0=t0)


def drive(options: GraphOptions, run: GraphRun | None = None, t0: float | None = None) -> GraphOutcome:
    """Run the graph as ``options`` say (``run``: the :func:`plan` of them, when made
    already) and return how it ended. InputError (nothing started, no run folder) for bad
    input or a ROS domain with nodes of our names already on it."""
    run = plan(options, t0) if run is None else run
    run.claim_domain()           # the environment (ROS_DOMAIN_ID, nobody else on it) before the folder
    try:
        run.prepare(options.out)
    except OSError as exc:       # nothing started yet; a full disk is not bad input
        run.lease.release()
        return GraphOutcome(run_dir=None, summary=None, exit_code=1, write_error=str(exc), dt_ns=run.dt_ns)
    except BaseException:
        run.lease.release()      # execute() would have handed it to its supervisor
        raise
    code = run.execute()
    dou = add_dou_example if options.dou_example and isinstance(run.scenario.trajectory, DouCircle) else None
    summary = run.finish(compare=options.compare_inprocess, extra=dou)
    code = code or run.finish_code
    changed = summary is not None and bool(summary.get("parameters_changed_during_run"))
    if code or run.fault_record is not None:
        exit_code = code or 1
    else:
        exit_code = EXIT_PARAMETERS_CHANGED if changed else 0
    return GraphOutcome(run_dir=run.run_dir, summary=summary, exit_code=exit_code,
                        fault=(summary or {}).get("fault") or run.fault,
                        fault_message=None if run.fault_record is None else run.fault_record.message,
                        warnings=parameter_change_warnings(summary or {}), dt_ns=run.dt_ns)


def error_record(exc: Exception) -> dict:
    """An InputError (or NotWritten) as JSON data for the parent (:func:`input_error_of`)."""
    if isinstance(exc, InputError):
        return {"kind": "input", "quantity": exc.quantity, "value": repr(exc.value), "allowed": exc.allowed,
                "where": exc.where, "message": str(exc)}
    return {"kind": "not_written", "message": str(exc)}


def child_main(argv: list[str]) -> int:
    """``python -m pusupu_bringup.driver OPTIONS.json ERROR.json``: one graph run in this
    process; returns its exit code (2: bad input, written to ERROR.json)."""
    options_file, error_file = argv
    t0 = process_start_monotonic()
    try:
        options = GraphOptions.from_json(Path(options_file).read_text(encoding="utf-8"))
        outcome = drive(options, t0=t0)
    except (InputError, NotWritten) as exc:
        Path(error_file).write_text(json.dumps(error_record(exc)), encoding="utf-8")
        return 2 if isinstance(exc, InputError) else 1
    if outcome.write_error is not None:
        Path(error_file).write_text(json.dumps({"kind": "write", "message": outcome.write_error}), encoding="utf-8")
    return outcome.exit_code


if __name__ == "__main__":
    sys.exit(child_main(sys.argv[1:]))
