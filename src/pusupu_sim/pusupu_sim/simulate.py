"""A scenario run in one process, without ROS (``pusupu simulate``): :func:`simulate_run`.

Writes into a new run folder: ``summary.json``, PNG figures and ``signals.npz``
(every recorded signal, for analysis beyond the summary). Each file is written whole
or not at all; one that could not be written (a full disk) is named in the result's
``problems`` and in the summary's ``files_not_written`` (when the summary itself could
be written), and the exit code is 1.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from pusupu_common.validation import InputError

from pusupu_analysis import metrics as analysis

from pusupu_analysis import figures
from pusupu_analysis.run_data import RunResult, run_result
from pusupu_analysis.run_params import controller_params, gains_summary, parse_gain_sets
from pusupu_analysis.run_record import PAPER, RunRecord, robot_summary, write_robot_figures  # noqa: F401 - PAPER: simulate.PAPER
from pusupu_common.runs import Writes, new_run_dir, write_atomic, write_summary
from pusupu_scenarios.scenario import load_robot_scenario
from pusupu_scenarios.scenario_files import resolve, scenario_kind
from pusupu_sim.engine import run_in_process
from pusupu_sim.run_options import DEFAULT_SCENARIO, check_controllers, check_noise_std
from pusupu_sim.single_axis import load_scenario, run_single_axis


def save_signals(run_dir: Path, record: RunRecord | None = None, **arrays) -> Path:
    """``signals.npz``: every array of ``record`` (or ``arrays``), whole or not at all."""
    if record is not None:
        arrays = {k: v for k, v in vars(record).items() if isinstance(v, np.ndarray)}
    return write_atomic(Path(run_dir) / "signals.npz", lambda f: np.savez_compressed(f, **arrays))


def write_outputs(run_dir: Path, summary: dict, writes: Writes) -> list[str]:
    """``summary.json`` after the other files (``writes``: how they went). Returns what was
    lost, in words (empty when every file was written)."""
    if writes.lost:
        summary["files_not_written"] = [p.name for p in writes.lost]
    writes(write_summary, run_dir, summary)
    return [writes.message()] if writes.lost else []


def simulate_run(scenario: str | Path = DEFAULT_SCENARIO, position_controller: str = "imc",
                 force_controller: str = "fofpid", set: list[str] | tuple[str, ...] = (),
                 load_cell_noise_std_N: float | None = None, out: str | Path | None = None) -> RunResult:
    """Run ``scenario`` on the in-process engine (``pusupu simulate``).

    ``scenario``: a shipped scenario name or a path to a scenario YAML (robot or single
    axis); ``position_controller`` / ``force_controller``: :data:`~pusupu_sim.run_options.
    POSITION_CONTROLLERS` / :data:`~pusupu_sim.run_options.FORCE_CONTROLLERS`; ``set``:
    ``"NODE.PARAM=VALUE"`` controller gains (``--set``, VALUE read as YAML);
    ``load_cell_noise_std_N``: the load-cell noise [N, 1 sigma] instead of the scenario's;
    ``out``: a new or empty folder (default: a new one under the runs root).

    Returns the :class:`~pusupu_analysis.run_data.RunResult` (exit code 0, or 1 for a
    fault in the run or a file not written: ``problems``). Bad input raises InputError
    before anything is written."""
    path = resolve(scenario)
    kind, _ = scenario_kind(path)
    check_controllers(position_controller, force_controller)
    check_noise_std(load_cell_noise_std_N)
    if kind == "single_axis":
        if set:
            raise InputError("--set", list(set), "nothing for a single-axis scenario (its controller is the "
                             "shipped one)")
        return simulate_single_axis(path, position_controller, load_cell_noise_std_N, out)
    # checked (the controllers built with them) before the folder is made
    sets = parse_gain_sets(list(set), position_controller, force_controller)
    gains = controller_params(sets)
    scenario = load_robot_scenario(str(path))
    run_dir = new_run_dir(f"simulate-{scenario.name}-{position_controller}-{force_controller}", out)
    noise = load_cell_noise_std_N if load_cell_noise_std_N is not None else scenario.plant_config.load_cell.noise_std_N
    record = run_in_process(scenario, position_controller, force_controller,
                            load_cell_noise_std_N=load_cell_noise_std_N, controller_params=gains)
    summary = robot_summary(record, scenario, position_controller, force_controller, noise)
    summary["engine"] = "in_process"
    summary["gains"] = gains_summary(position_controller, force_controller, gains)
    writes = Writes()
    summary["figures"] = writes(write_robot_figures, run_dir, record, f"{position_controller} + {force_controller}")
    writes(save_signals, run_dir, record)
    problems = write_outputs(run_dir, summary, writes)
    return run_result(run_dir, 1 if summary["fault"] or problems else 0, problems, summary)


def simulate_single_axis(path: Path, position_controller: str, load_cell_noise_std_N: float | None = None,
                         out: str | Path | None = None) -> RunResult:
    """A single-axis scenario (Wen Figs. 7-9): one drive and its position controller;
    ``summary.json`` (the keys of a robot run where they apply, plus the single-axis
    metrics), ``position_error.png`` and ``signals.npz``."""
    if load_cell_noise_std_N is not None:
        raise InputError("--load-cell-noise-std", load_cell_noise_std_N,
                         "nothing for a single-axis scenario (one drive, no load cell)")
    scenario = load_scenario(path)            # validated before the folder is made
    run_dir = new_run_dir(f"simulate-{path.stem}-{position_controller}", out)
    result = run_single_axis(scenario, position_controller)
    m = result.metrics
    duration = float(result.t_s[-1])
    dt = float(result.t_s[1] - result.t_s[0])
    summary = {
        "scenario": result.scenario, "kind": "single_axis", "engine": "in_process",
        "position_controller": position_controller, "force_controller": "none",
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
                 f"{result.scenario}: following error ({position_controller})")
    summary["figures"] = [fig.name] if fig is not None else []
    writes(save_signals, run_dir, t_s=result.t_s, reference_m=result.ref_m, position_m=result.pos_m,
           error_m=result.error_m, speed_command_rad_s=result.speed_cmd_rad_s, current_A=result.current_A)
    problems = write_outputs(run_dir, summary, writes)
    return run_result(run_dir, 1 if problems else 0, problems, summary)
