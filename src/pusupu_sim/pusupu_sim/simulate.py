"""``pusupu simulate``: a scenario run in one process, without ROS.

Writes into a new run folder: ``summary.json``, PNG figures and ``signals.npz``
(every recorded signal, for analysis beyond the summary), and prints a table. Each
file is written whole or not at all; one that could not be written (a full disk) is
named on stderr and in the summary's ``files_not_written`` (when the summary itself
could be written), and the exit code is 1.
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

from pusupu_common.validation import InputError

from pusupu_analysis import metrics as analysis

from pusupu_analysis import figures
from pusupu.cli_options import (add_controller_arguments, add_set_argument, check_controller_arguments, print_robot_table,
                          scenario_argument)
from pusupu_sim.engine import run_in_process
from pusupu_analysis.run_record import PAPER, RunRecord, robot_summary, write_robot_figures  # noqa: F401 - PAPER: simulate.PAPER
from pusupu_common.runs import Writes, new_run_dir, write_atomic, write_summary
from pusupu_scenarios.scenario import load_robot_scenario


def register(sub) -> None:
    from pusupu.cli import help_texts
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


def save_signals(run_dir: Path, record: RunRecord | None = None, **arrays) -> Path:
    """``signals.npz``: every array of ``record`` (or ``arrays``), whole or not at all."""
    if record is not None:
        arrays = {k: v for k, v in vars(record).items() if isinstance(v, np.ndarray)}
    return write_atomic(Path(run_dir) / "signals.npz", lambda f: np.savez_compressed(f, **arrays))


def write_outputs(run_dir: Path, summary: dict, writes: Writes) -> int:
    """``summary.json`` after the other files (``writes``: how they went); what was lost on
    stderr. Returns 1 when a file is missing, else 0."""
    if writes.lost:
        summary["files_not_written"] = [p.name for p in writes.lost]
    writes(write_summary, run_dir, summary)
    if writes.lost:
        print(f"pusupu simulate: {writes.message()}", file=sys.stderr)
        return 1
    return 0


def simulate_single_axis(path: Path, args) -> int:
    """``pusupu simulate`` on a single-axis scenario (Wen Figs. 7-9): one drive and its
    position controller; ``summary.json`` (the keys of a robot run where they apply, plus
    the single-axis metrics), ``position_error.png`` and ``signals.npz``."""
    from pusupu_sim.single_axis import run_single_axis, load_scenario

    if args.load_cell_noise_std is not None:
        raise InputError("--load-cell-noise-std", args.load_cell_noise_std,
                         "nothing for a single-axis scenario (one drive, no load cell)")
    scenario = load_scenario(path)            # validated before the folder is made
    run_dir = new_run_dir(f"simulate-{path.stem}-{args.position_controller}", args.out)
    result = run_single_axis(scenario, args.position_controller)
    m = result.metrics
    duration = float(result.t_s[-1])
    dt = float(result.t_s[1] - result.t_s[0])
    summary = {
        "scenario": result.scenario, "kind": "single_axis", "engine": "in_process",
        "position_controller": args.position_controller, "force_controller": "none",
        "duration_s": duration, "control_rate_hz": 1.0 / dt,
        "position_error_mm": analysis.position_error_mm(result.error_m[:, None]),
        "peak_error_mm": m["peak_error_m"] * 1e3,
        "peak_error_after_step_mm": m["peak_error_after_event_m"] * 1e3,
        "settling_time_s": m["settling_time_s"], "settled": m["settled"],
        "steady_state_error_mm": m["steady_state_error_m"] * 1e3,
        # one drive, no mechanism: there are no branch forces
        "branch_force_error_N": None, "peak_branch_force_N": None,
        "wall_time_s": m["wall_time_s"],
        "real_time_factor": duration / m["wall_time_s"] if m["wall_time_s"] > 0 else float("inf"),
        "fault": None,
    }
    writes = Writes()
    fig = writes(figures.position_errors, run_dir / "position_error.png", result.t_s, result.error_m[:, None],
                 f"{result.scenario}: following error ({args.position_controller})")
    summary["figures"] = [fig.name] if fig is not None else []
    writes(save_signals, run_dir, t_s=result.t_s, reference_m=result.ref_m, position_m=result.pos_m,
           error_m=result.error_m, speed_command_rad_s=result.speed_cmd_rad_s, current_A=result.current_A)
    code = write_outputs(run_dir, summary, writes)
    settle = f"{m['settling_time_s']:.3f} s" if m["settled"] else "not settled"
    print(f"{result.scenario} with {args.position_controller}: peak error {summary['peak_error_mm']:.3f} mm, "
          f"after the step {summary['peak_error_after_step_mm']:.3f} mm, settling {settle}, "
          f"steady-state error {summary['steady_state_error_mm']:.4f} mm")
    print(f"run folder: {run_dir}")
    return code


def main(args) -> int:
    path, kind = scenario_argument(args)
    check_controller_arguments(args)
    if kind == "single_axis":
        if args.set:
            raise InputError("--set", args.set, "nothing for a single-axis scenario (its controller is the "
                             "shipped one)")
        return simulate_single_axis(path, args)
    from pusupu_bringup.graph_params import controller_params, gains_summary, parse_gain_sets
    # checked (the controllers built with them) before the folder is made
    sets = parse_gain_sets(args.set, args.position_controller, args.force_controller)
    gains = controller_params(sets)
    scenario = load_robot_scenario(str(path))
    run_dir = new_run_dir(f"simulate-{scenario.name}-{args.position_controller}-{args.force_controller}",
                          args.out)
    noise = (args.load_cell_noise_std if args.load_cell_noise_std is not None
             else scenario.plant_config.load_cell.noise_std_N)
    record = run_in_process(scenario, args.position_controller, args.force_controller,
                            load_cell_noise_std_N=args.load_cell_noise_std, controller_params=gains)
    summary = robot_summary(record, scenario, args.position_controller, args.force_controller, noise)
    summary["engine"] = "in_process"
    summary["gains"] = gains_summary(args.position_controller, args.force_controller, gains)
    writes = Writes()
    summary["figures"] = writes(write_robot_figures, run_dir, record,
                                f"{args.position_controller} + {args.force_controller}")
    writes(save_signals, run_dir, record)
    code = write_outputs(run_dir, summary, writes)
    print_robot_table(summary)
    print(f"run folder: {run_dir}")
    if summary["fault"]:
        f = summary["fault"]
        print(f"pusupu simulate: fault at t = {f['t_s']:.3f} s ({f['node']}): {f['reason']}", file=sys.stderr)
        return 1
    return code
