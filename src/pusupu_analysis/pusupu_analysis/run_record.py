"""A robot run's record and what is made of it without the engine: :class:`RunRecord`
(every signal, one row per control step), :func:`robot_summary` (the summary keys
``pusupu simulate``, ``pusupu run`` and ``pusupu analyze`` share) and
:func:`write_robot_figures`.

Kept apart from :mod:`pusupu_sim.engine` (the plant's compiled kernels, the
controllers) so that reading a run back (``pusupu analyze``, :mod:`results`) imports
neither numba nor scipy; matplotlib is imported only when figures are drawn.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from pusupu_common.contract import POSITION_AXES     # axes 1-5 (the contract's numbering)
from pusupu_common.runs import NotWritten, Writes
from pusupu_dynamics import papers

from pusupu_analysis import metrics as analysis



@dataclass
class RunRecord:
    """Every signal of a run, one row per control step (SI units)."""

    t_s: np.ndarray
    slider_reference_m: np.ndarray      # (n, 6)
    encoder_position_m: np.ndarray      # (n, 6)
    slider_position_m: np.ndarray       # (n, 6)
    branch_force_N: np.ndarray          # (n, 6)
    branch_force_reference_N: np.ndarray  # (n, 6)
    load_cell_N: np.ndarray             # (n,)
    speed_command_rad_s: np.ndarray     # (n, 5)
    torque_command_Nm: np.ndarray       # (n,)
    pose: np.ndarray                    # (n, 6)
    motor_torque_Nm: np.ndarray         # (n, 6)
    constraint_torque_Nm: np.ndarray    # (n,)
    wall_time_s: float = 0.0
    meta: dict = field(default_factory=dict)

    @property
    def position_error_m(self) -> np.ndarray:
        """Following error on the position axes 1-5, reference minus encoder reading
        (the PMAC convention) [m]."""
        return self.slider_reference_m[:, :POSITION_AXES] - self.encoder_position_m[:, :POSITION_AXES]


# Published numbers, printed next to ours (never used in a computation; pusupu_dynamics.papers).
_DOU = papers.DOU_PEAK_BRANCH_FORCE_N
PAPER = {
    "position_error_mm": {**papers.WEN_POSITION_ERROR_MM, "source": papers.WEN_POSITION_SOURCE},
    "peak_branch_force_N": {"non_redundant": _DOU["numerical"]["non_redundant"],
                            "redundant_wls": _DOU["numerical"]["wls"],
                            "rig_non_redundant": _DOU["measured"]["non_redundant"],
                            "rig_redundant": _DOU["measured"]["wls"], "source": papers.DOU_SOURCE},
}


def robot_summary(record: RunRecord, scenario, position_controller: str, force_controller: str,
                  noise_std_N: float) -> dict:
    """The summary keys shared by ``simulate`` and ``run`` (documented in docs/guide/outputs.md)."""
    duration = float(record.t_s[-1])
    return {
        "scenario": scenario.name,
        "kind": "robot",
        "position_controller": position_controller,
        "force_controller": force_controller if scenario.redundant else "none",
        "redundant": scenario.redundant,
        "distribution": "non_redundant" if not scenario.redundant else scenario.distribution,
        "duration_s": duration,
        "control_rate_hz": scenario.control_rate_hz,
        "load_cell_noise_std_N": noise_std_N,
        "position_error_mm": analysis.position_error_mm(record.position_error_m),
        "branch_force_error_N": {
            "mean_abs": analysis.mean_abs_force_error_N(record.branch_force_N, record.branch_force_reference_N)},
        "peak_branch_force_N": analysis.peak_abs(record.branch_force_N),
        "peak_branch_force_reference_N": analysis.peak_abs(record.branch_force_reference_N),
        "max_peak_branch_force_N": float(np.max(np.abs(record.branch_force_N))),
        "wall_time_s": record.wall_time_s,
        "real_time_factor": duration / record.wall_time_s if record.wall_time_s > 0 else float("inf"),
        "plant_substeps": record.meta.get("n_substeps"),
        "load_cell_clipped_readings": record.meta.get("load_cell_clipped"),
        "link": record.meta.get("link"),
        "following_error_level": record.meta.get("following_error", "OK"),
        "fault": record.meta.get("fault"),
        "paper": PAPER,
    }


def write_robot_figures(run_dir: Path, record: RunRecord, label: str) -> list[str]:
    """The position errors, branch forces and branch force errors of ``record`` as PNGs
    in ``run_dir``; their file names. Each is written whole or not at all; when one cannot
    be (a full disk), the others are still tried, then :class:`~pusupu_common.runs.NotWritten`
    names those missing (its ``written``: the names of those written)."""
    # only when figures are drawn: pusupu analyze --no-figures loads no matplotlib (test_analyze's import profile)
    from pusupu_analysis import figures  # lazy: matplotlib, 0.48 s (median of 3, timed after the analysis)

    t = record.t_s
    writes = Writes()
    out = [
        writes(figures.position_errors, run_dir / "position_errors.png", t, record.position_error_m,
               f"Position errors, axes 1-5 ({label})"),
        writes(figures.branch_forces, run_dir / "branch_forces.png", t, record.branch_force_N,
               record.branch_force_reference_N, f"Branch forces ({label})"),
        writes(figures.force_errors, run_dir / "branch_force_errors.png", t, record.branch_force_N,
               record.branch_force_reference_N, f"Branch force errors ({label})"),
    ]
    names = [p.name for p in out if p is not None]
    if writes.lost:
        raise NotWritten(writes.lost, writes.first.cause, written=names)
    return names
