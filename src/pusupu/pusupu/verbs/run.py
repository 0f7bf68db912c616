"""``pusupu run``: argparse over :func:`pusupu_bringup.driver.drive`."""

from __future__ import annotations

import sys

from pusupu_bringup.driver import GraphOptions, drive
from pusupu_bringup.graph_startup import graph_defaults, process_start_monotonic
from pusupu_bringup.orchestrator import RATE_RANGE

from pusupu.cli_options import add_controller_arguments, add_set_argument, print_robot_table
from pusupu_common.cli_help import help_texts


def register(sub) -> None:
    texts = help_texts("""
        Run a scenario on the ROS 2 node graph: planner, pmac, dsp, plant and recorder,
        one process each, in lockstep simulated time (or on the wall clock with
        --realtime). Writes the bag, summary.json and figures into a new run folder.""",
                       ["pusupu run",
                        "pusupu run --scenario dou_circle_noise --force-controller pi",
                        "ROS_DOMAIN_ID=42 pusupu run --realtime --out runs/rt"],
                       """
        While it runs, ROS 2 tools on the same ROS_DOMAIN_ID see the nodes (ros2 node
        list, ros2 topic echo /pusupu/load_cell, ros2 param get /plant ...): start it
        with ROS_DOMAIN_ID set to know where to look.
        Exit status: 0 complete, 1 fault (named on stderr), 2 bad input (nothing
        started), 3 complete but parameters were changed while it ran (named on
        stderr; --lock-parameters refuses such changes), 128+N stopped by signal N.""")
    p = sub.add_parser("run", help="run a scenario on the ROS 2 node graph (one process per node)", **texts)
    add_controller_arguments(p)
    p.add_argument("--realtime", action="store_true",
                   help="a servo loop on absolute wall-clock ticks instead of lockstep; late ticks, lateness "
                        "against each tick's deadline and the accumulated lag are reported")
    p.add_argument("--rate", type=float, default=None, metavar="R",
                   help=f"lockstep: at most R x real time ({RATE_RANGE[0]}-{RATE_RANGE[1]:.0f}; 1.0 to watch it, "
                        "pause and step it: see docs/guide/live-graph.md); default: as fast as it runs")
    p.add_argument("--compare-inprocess", action="store_true",
                   help="also run the in-process engine and report the largest difference on every signal")
    p.add_argument("--command-timeout", type=float, default=None, metavar="S",
                   help="wall time the plant waits for a command before it is a fault [s] "
                        f"(default {graph_defaults()['command_timeout_s']})")
    p.add_argument("--chain-priority", type=int, default=None, metavar="P",
                   help="SCHED_FIFO priority 1-99 of the critical chain (plant, pmac, dsp: every thread); 0: "
                        f"normal scheduling (default {graph_defaults()['realtime_chain_priority']} with --realtime, "
                        f"{graph_defaults()['lockstep_chain_priority']} in lockstep, where SCHED_FIFO makes the run "
                        "faster but leaves a 2-core machine's other programs, the ros2 tools included, almost no "
                        "CPU; refused by the OS: a warning)")
    add_set_argument(p, "set a node parameter in the params file (VALUE read as YAML), e.g. "
                        "pmac.state_every_n_steps=10; repeatable")
    p.add_argument("--lock-parameters", action="store_true",
                   help="the nodes refuse every parameter change while the run lasts (ros2 param set, another "
                        "process on the domain), with a reason naming this option; without it a change is "
                        "taken, and the run ends with exit code 3 and the change in the summary "
                        "(graph.yaml lock_parameters)")
    p.add_argument("--no-progress", action="store_true", help="no progress bar and no start-up lines")
    p.set_defaults(func=main)


def options_of(args) -> GraphOptions:
    """The parsed arguments as the driver's options."""
    return GraphOptions(scenario=args.scenario, position_controller=args.position_controller,
                        force_controller=args.force_controller, load_cell_noise_std_N=args.load_cell_noise_std,
                        set=tuple(args.set), realtime=args.realtime, rate=args.rate,
                        command_timeout_s=args.command_timeout, chain_priority=args.chain_priority,
                        lock_parameters=args.lock_parameters, compare_inprocess=args.compare_inprocess,
                        progress=not args.no_progress, out=args.out)


def print_dou_example(summary: dict) -> None:
    """The line of Dou's numerical example a run on Dou's circle adds (its summary's ``dou_example``)."""
    dou = summary["dou_example"]
    peaks = dou["peak_branch_force_N"]
    print("Dou's numerical example: peak |F_qi| " + ", ".join(f"{m} {v:.1f} N" for m, v in peaks.items())
          + " (paper: {non_redundant:.0f} N non-redundant, {wls:.0f} N WLS)".format(
              **dou["paper_peak_branch_force_N"]["numerical"]))


def main(args) -> int:
    outcome = drive(options_of(args), t0=process_start_monotonic())
    if outcome.write_error is not None:
        print(f"pusupu run: cannot write the run folder: {outcome.write_error}", file=sys.stderr)
        return 1
    summary = outcome.summary
    if summary is not None and "dou_example" in summary:
        print_dou_example(summary)
    if summary is not None and "position_error_mm" in summary:
        print_robot_table(summary)
    if summary is not None and "max_abs_diff_vs_inprocess" in summary:
        print(f"max |graph - in-process| over every recorded signal: "
              f"{summary['max_abs_diff_vs_inprocess']['max']:.3g}")
    for line in outcome.warnings:
        print(f"pusupu run: warning: {line}", file=sys.stderr)
    if outcome.fault_message is not None:
        print(f"pusupu run: {outcome.fault_message}", file=sys.stderr)
    print(f"run folder: {outcome.run_dir}")
    return outcome.exit_code
