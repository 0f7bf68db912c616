"""Dou et al.'s numerical example (Dou 2014, section 3.2, Figs. 3 and 4), no ROS.

The platform centre runs once round a 200 mm circle in the XY plane at the home
height (trapezoidal arc speed, 250 mm/s^2, mean 125 mm/s), no external load. At every
sample (default 1 ms) the Kane inverse dynamics gives F' and G, and the branch forces
are distributed three ways: non-redundant (branch 6 removed), weighted least squares
(W = I, Dou eq. 49) and exact minimax (smallest largest |F_qi|).

Output in a new folder under runs/ (``runs/latest`` points at it):
  peak_forces.txt        table of peak |F_qi| per branch and method (also printed)
  branch_forces_non_redundant.png, branch_forces_wls.png, branch_forces_minimax.png
                         branch forces over time (like Dou Figs. 3 and 4)
  summary.json           see docs/guide/outputs.md (keys listed in ``SUMMARY_KEYS``)
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from pusupu_common.contract import REDUNDANT_BRANCH
from pusupu_dynamics.geometry import Geometry
from pusupu_dynamics.inverse_dynamics import run_trajectory
from pusupu_dynamics.papers import DOU_PEAK_BRANCH_FORCE_N
from pusupu_dynamics.trajectory import DouCircle

from pusupu_common.runs import new_run_dir, write_summary, write_text

METHODS = ("non_redundant", "wls", "minimax")
TITLES = {"non_redundant": "non-redundant (branch 6 removed)", "wls": "redundant, weighted least squares (W = I)",
          "minimax": "redundant, exact minimax"}
# The papers' numbers for reference (Dou 3.2 and 4): numerical and measured peaks [N].
PAPER_PEAKS_N = DOU_PEAK_BRANCH_FORCE_N
SUMMARY_KEYS = ("kind", "geometry_file", "dt_s", "duration_s", "samples", "cruise_speed_m_s",
                "peak_branch_force_N", "per_branch_peak_N", "peak_constraint_torque_Nm",
                "max_condition_number", "max_residual", "paper_peak_branch_force_N")


def _table(per_branch: dict[str, list[float]]) -> str:
    head = f"{'method':<15}" + "".join(f"{'F_q' + str(i + 1):>9}" for i in range(6)) + f"{'peak':>9}"
    lines = ["peak |F_qi| per branch [N] on Dou's circle", head, "-" * len(head)]
    for m in METHODS:
        row = per_branch[m]
        lines.append(f"{m:<15}" + "".join(f"{v:9.1f}" for v in row) + f"{max(row):9.1f}")
    lines.append(f"paper (Dou 3.2, numerical): non_redundant {PAPER_PEAKS_N['numerical']['non_redundant']:.0f} N, "
                 f"wls {PAPER_PEAKS_N['numerical']['wls']:.0f} N")
    return "\n".join(lines)


def _figures(run_dir: Path, t: np.ndarray, res) -> list[str]:
    # pusupu run (the orchestrator) and pusupu dou --help import this module; only running the example draws
    from pusupu_analysis.figures import save  # lazy: matplotlib, 0.48 s; the Agg backend, and whole files only
    import matplotlib.pyplot as plt  # lazy: loaded with the line above (0.48 s)
    names = []
    ymax = max(float(np.abs(res.distributions[m].branch_force_N).max()) for m in METHODS) * 1.08
    for m in METHODS:
        F = res.distributions[m].branch_force_N
        fig, ax = plt.subplots(figsize=(7.0, 4.2))
        for i in range(6):
            if m == "non_redundant" and i == REDUNDANT_BRANCH:
                continue
            ax.plot(t, F[:, i], label=f"$F_{{q{i + 1}}}$", lw=1.2)
        ax.set_xlabel("t [s]")
        ax.set_ylabel("branch force [N]")
        ax.set_ylim(-ymax if F.min() < 0 else 0.0, ymax)
        ax.set_title(f"Dou's circle: {TITLES[m]}; peak {np.abs(F).max():.0f} N")
        ax.grid(True, alpha=0.3)
        ax.legend(ncol=6, fontsize=8, loc="lower center")
        fig.tight_layout()
        name = f"branch_forces_{m}.png"
        save(fig, run_dir / name)
        names.append(name)
    return names


def run_dou_example(out_dir=None, geometry=None, dt_s: float = 0.001) -> dict:
    """Compute Dou's example, write the run folder and return the summary dict.

    ``out_dir``: folder to write (new or empty); default a new ``runs/<stamp>-dou``.
    ``geometry``: a Geometry, a YAML path, or None for the shipped default.
    """
    if geometry is None:
        geom = Geometry.default()
    elif isinstance(geometry, Geometry):
        geom = geometry
    else:
        geom = Geometry.from_yaml(geometry)
    traj = DouCircle(geom)
    res = run_trajectory(geom, traj, dt_s=dt_s, methods=METHODS)   # validates before computing
    run_dir = new_run_dir("dou", out_dir)
    per_branch = {m: [float(v) for v in np.abs(res.distributions[m].branch_force_N).max(axis=0)] for m in METHODS}
    table = _table(per_branch)
    write_text(run_dir / "peak_forces.txt", table + "\n")
    figures = _figures(run_dir, res.t_s, res)
    summary = {
        "kind": "dou_example",
        "run_dir": str(run_dir),
        "geometry_file": geom.source,
        "dt_s": dt_s,
        "duration_s": float(traj.duration_s),
        "samples": int(res.t_s.size),
        "cruise_speed_m_s": float(traj.cruise_speed_m_s),
        "peak_branch_force_N": {m: max(per_branch[m]) for m in METHODS},
        "per_branch_peak_N": per_branch,
        "peak_constraint_torque_Nm": {m: float(np.abs(res.distributions[m].constraint_torque_Nm).max())
                                      for m in METHODS},
        "max_condition_number": {m: float(res.distributions[m].condition_number.max()) for m in METHODS},
        "max_residual": {m: float(res.distributions[m].residual.max()) for m in METHODS},
        "paper_peak_branch_force_N": PAPER_PEAKS_N,
        "files": ["peak_forces.txt", *figures, "summary.json"],
    }
    write_summary(run_dir, summary)
    return summary
