"""``pusupu simulate``: argparse over :func:`pusupu_sim.simulate.simulate_run`."""

from __future__ import annotations

import sys

from pusupu_sim.simulate import simulate_run

from pusupu.cli_options import add_controller_arguments, add_set_argument, print_robot_table
from pusupu_common.cli_help import help_texts


def register(sub) -> None:
    texts = help_texts("""
        Run a scenario in one process, without ROS: the models of pusupu run in the
        same lockstep order. Writes summary.json, PNG figures and signals.npz (every
        signal) into a new run folder and prints a table.""",
                       ["pusupu simulate",
                        "pusupu simulate --scenario wen_axis_load_step --position-controller three_loop",
                        "pusupu simulate --set dsp.fofpid.k_p=0.002 --out runs/kp"],
                       """
        Exit status: 0 done, 1 a fault in the run (named on stderr; the folder is
        still written), 2 bad input (nothing written).""")
    p = sub.add_parser("simulate", help="run a scenario in one process (no ROS) and summarise it", **texts)
    add_controller_arguments(p)
    add_set_argument(p, "a controller gain for this run, as pusupu run takes it (VALUE read as YAML), e.g. "
                        "dsp.fofpid.k_p=0.002 or pmac.imc.lambda1_s=0.01; repeatable")
    p.set_defaults(func=main)


def print_single_axis(summary: dict) -> None:
    """The line of a single-axis run: its peak errors, settling and steady-state error."""
    settle = f"{summary['settling_time_s']:.3f} s" if summary["settled"] else "not settled"
    print(f"{summary['scenario']} with {summary['position_controller']}: peak error {summary['peak_error_mm']:.3f} mm, "
          f"after the step {summary['peak_error_after_step_mm']:.3f} mm, settling {settle}, "
          f"steady-state error {summary['steady_state_error_mm']:.4f} mm")


def main(args) -> int:
    result = simulate_run(args.scenario, args.position_controller, args.force_controller, tuple(args.set),
                          args.load_cell_noise_std, args.out)
    for line in result.problems:
        print(f"pusupu simulate: {line}", file=sys.stderr)
    if result.summary.get("kind") == "single_axis":
        print_single_axis(result.summary)
    else:
        print_robot_table(result.summary)
    print(f"run folder: {result.run_dir}")
    if result.fault:
        f = result.fault
        print(f"pusupu simulate: fault at t = {f['t_s']:.3f} s ({f['node']}): {f['reason']}", file=sys.stderr)
    return result.exit_code
