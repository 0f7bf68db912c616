"""``pusupu compare``: Wen et al.'s force-controller comparisons (Tables III and IV), in process.

The matrix, all on the Dou circle (``dou_circle``), each without and with
Gaussian load-cell noise (``--noise-std``, default 5 N, 1 sigma, as the
``dou_circle_noise`` scenario):

* Table III: axes 1-5 under the three-loop controller; branch 6 PI (base) vs fuzzy-PID (new);
* Table IV: axes 1-5 under the 2-DOF IMC; branch 6 fuzzy-PID (base) vs FOFPID (new).

Every force controller uses the shipped gains of
``pusupu_force_ctrl/config/force_controllers.yaml``, which come from the one
tuning procedure of :mod:`pusupu_bringup.tuning` on ``tuning_waypoints`` (not
this trajectory); the position controllers keep the paper's parameters.

Writes into a new run folder ``report.md`` (tables next to the paper's
numbers, the ranking in words, computed from the numbers), ``compare.json``
(all numbers) and per run PNGs of branch forces, force errors and position
errors. Per branch i: E_i = mean |F_i - F_ref,i| [N], Wen eq. 31's
I_imp = |E_new - E_base| / |E_base| (positive whichever way it went) and the
signed improvement (E_base - E_new) / E_base (> 0: the new controller is better).
"""

from __future__ import annotations

import sys
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np

from pusupu_common.validation import InputError
from pusupu_dynamics import papers

from . import analysis, figures
from .runs import new_run_dir, write_summary

SCENARIO = "dou_circle"
DEFAULT_NOISE_STD_N = 5.0   # as the dou_circle_noise scenario
QUICK_DURATION_S = 0.4      # --quick: the first 0.4 s of the circle (a smoke test, not a result)

#: (table key, position controller, base force controller, new force controller)
TABLES = (
    ("table_iii", "three_loop", "pi", "fuzzy_pid"),
    ("table_iv", "imc", "fuzzy_pid", "fofpid"),
)
CONDITIONS = ("clean", "noise")

# Published numbers (Wen et al. 2017, section IV), printed next to ours, never used in a computation.
PAPER = {            # (pusupu_dynamics.papers: the one place of the papers' numbers)
    "table_iii": papers.WEN_TABLE_III, "table_iv": papers.WEN_TABLE_IV,
    "position_error_mm": papers.WEN_POSITION_ERROR_MM,
    "source": "Wen et al. 2017, Tables III and IV, section IV (Figs. 16, 23); noise-free runs only",
}


def run_key(position_controller: str, force_controller: str, condition: str) -> str:
    return f"{position_controller}-{force_controller}-{condition}"


def matrix() -> list[tuple[str, str, str]]:
    """The distinct runs (position controller, force controller, condition), in report order."""
    out = []
    for _, pos, base, new in TABLES:
        for cond in CONDITIONS:
            for force in (base, new):
                if (pos, force, cond) not in out:
                    out.append((pos, force, cond))
    return out


def register(sub) -> None:
    p = sub.add_parser("compare", help="Wen's Tables III and IV: force controllers compared on the Dou circle",
                       description=__doc__)
    p.add_argument("--out", default=None, help="write into this new or empty folder instead of runs/")
    p.add_argument("--noise-std", type=float, default=DEFAULT_NOISE_STD_N, metavar="N",
                   help=f"load-cell noise of the noisy runs, 1 sigma [N] (default {DEFAULT_NOISE_STD_N:g})")
    p.add_argument("--quick", action="store_true",
                   help=f"only the first {QUICK_DURATION_S:g} s of the circle (smoke test; numbers are not results)")
    p.add_argument("--jobs", type=int, default=1, help="runs in parallel processes (numbers unchanged; default 1)")
    p.set_defaults(func=main)


def _run_one(job):
    """One run of the matrix (a top-level function, so a process pool can call it)."""
    pos, force, cond, noise_std, duration, run_dir = job
    from .engine import run_in_process
    from .scenario import load_robot_scenario
    scenario = load_robot_scenario(SCENARIO)
    noise = noise_std if cond == "noise" else 0.0
    rec = run_in_process(scenario, pos, force, load_cell_noise_std_N=noise, duration_s=duration)
    key = run_key(pos, force, cond)
    label = f"{pos} + {force}, {'load-cell noise %g N' % noise if noise else 'no noise'}"
    t = rec.t_s
    figs = [
        figures.branch_forces(Path(run_dir) / f"{key}_branch_forces.png", t, rec.branch_force_N,
                              rec.branch_force_reference_N, f"Branch forces ({label})").name,
        figures.force_errors(Path(run_dir) / f"{key}_force_errors.png", t, rec.branch_force_N,
                             rec.branch_force_reference_N, f"Branch force errors ({label})").name,
        figures.position_errors(Path(run_dir) / f"{key}_position_errors.png", t, rec.position_error_m,
                                f"Position errors, axes 1-5 ({label})").name,
    ]
    return key, {
        "position_controller": pos, "force_controller": force, "condition": cond,
        "load_cell_noise_std_N": noise, "duration_s": float(t[-1]),
        "E_N": analysis.mean_abs_force_error_N(rec.branch_force_N, rec.branch_force_reference_N),
        "position_error_mm": analysis.position_error_mm(rec.position_error_m),
        "peak_branch_force_N": analysis.peak_abs(rec.branch_force_N),
        "torque_command_peak_Nm": float(np.max(np.abs(rec.torque_command_Nm))),
        "wall_time_s": rec.wall_time_s, "figures": figs,
    }


def comparison(runs: dict, table: str, pos: str, base: str, new: str, cond: str) -> dict:
    e_base = runs[run_key(pos, base, cond)]["E_N"]
    e_new = runs[run_key(pos, new, cond)]["E_N"]
    signed = analysis.signed_improvement(e_new, e_base)
    return {"position_controller": pos, "base": base, "new": new, "condition": cond,
            "E_base_N": e_base, "E_new_N": e_new,
            "I_imp": analysis.improvement(e_new, e_base), "signed_improvement": signed,
            "new_better_branches": [i + 1 for i, s in enumerate(signed) if s > 0],
            "verdict": verdict(base, new, e_base, e_new)}


def verdict(base: str, new: str, e_base, e_new) -> str:
    """The ranking in words, from the numbers only."""
    e_base = np.asarray(e_base)
    e_new = np.asarray(e_new)
    better = [i + 1 for i in range(6) if e_new[i] < e_base[i]]
    s6 = (e_base[5] - e_new[5]) / e_base[5]
    mean_b, mean_n = float(e_base.mean()), float(e_new.mean())
    if len(better) == 6:
        head = f"{new} has a smaller force error than {base} on all six branches"
    elif not better:
        head = f"{new} has a larger force error than {base} on all six branches"
    else:
        head = (f"{new} has a smaller force error than {base} on {len(better)} of 6 branches "
                f"({', '.join(map(str, better))})")
    way = "better" if s6 > 0 else "worse"
    return (f"{head}; on the force-controlled branch 6, E = {e_new[5]:.2f} N vs {e_base[5]:.2f} N "
            f"({abs(s6) * 100:.1f} % {way}); mean over branches {mean_n:.2f} N vs {mean_b:.2f} N.")


def _fmt_range(pe: dict, axis: int) -> str:
    return f"({pe['min'][axis]:.3f}, {pe['max'][axis]:.3f})"


def write_report(run_dir: Path, result: dict) -> Path:
    lines = ["# Force-controller comparison (Wen et al. Tables III and IV)", ""]
    lines += [f"Command: `{result['command']}`", "",
              f"Scenario `{SCENARIO}` (the Dou circle), {result['duration_s']:.3f} s simulated per run"
              + (" (**--quick slice: a smoke test, not a result**)" if result["quick"] else "")
              + f"; noisy runs: Gaussian load-cell noise {result['noise_std_N']:g} N (1 sigma). "
              f"Force-controller gains: the shipped ones (`force_controllers.yaml`, tuned by "
              f"`python -m pusupu_bringup.tuning` on `tuning_waypoints`, not this trajectory); position "
              f"controllers: the paper's parameters. Wall time {result['wall_time_s']:.0f} s.", "",
              "E = mean |F_i - F_ref,i| [N] per branch; I_imp = |E_new - E_base| / |E_base| (Wen eq. 31, "
              "positive whichever way it went); signed = (E_base - E_new) / E_base (> 0: the new controller "
              "is better). The paper reports noise-free numbers only; its columns are repeated in the noise "
              "tables for reference. (The paper's Table IV E_F column is identical to its Table III E_F "
              "column, although Table IV is stated for IMC positions.)", ""]
    gain_keys = {"pi": ("kp_Nm_per_N", "ki_Nm_per_Ns"),
                 "fuzzy_pid": ("k_e_per_N", "k_ec", "k_u_Nm", "k_p", "k_i"),
                 "fofpid": ("k_e_per_N", "k_ec", "k_u_Nm", "k_p", "k_i", "lambda_order", "mu_order")}
    lines.append("Gains used: " + "; ".join(
        f"{name}: " + ", ".join(f"{k} {result['force_controller_parameters'][name][k]:.4g}" for k in keys)
        for name, keys in gain_keys.items())
        + f"; torque limit {result['force_controller_parameters']['pi']['torque_limit_Nm']:g} N m (all).")
    lines.append("")
    for table, pos, base, new in TABLES:
        paper = PAPER[table]
        title = "Table III" if table == "table_iii" else "Table IV"
        for cond in CONDITIONS:
            c = result["tables"][table][cond]
            cond_text = "no noise" if cond == "clean" else f"load-cell noise {result['noise_std_N']:g} N"
            lines += [f"## {title}: {pos} positions, {base} (base) vs {new} (new), {cond_text}", "",
                      f"**Result:** {c['verdict']}", "",
                      f"| branch | E {base} [N] | E {new} [N] | I_imp [%] | signed [%] | paper {paper['base_label']} "
                      f"| paper {paper['new_label']} | paper I_imp [%] |",
                      "|---:|---:|---:|---:|---:|---:|---:|---:|"]
            for i in range(6):
                lines.append(f"| {i + 1} | {c['E_base_N'][i]:.2f} | {c['E_new_N'][i]:.2f} | "
                             f"{c['I_imp'][i] * 100:.1f} | {c['signed_improvement'][i] * 100:+.1f} | "
                             f"{paper['E_base_N'][i]:.2f} | {paper['E_new_N'][i]:.2f} | {paper['I_imp_pct'][i]:.2f} |")
            lines.append("")
    lines += ["## Position errors of axes 1-5 (following error, reference - encoder), range per axis [mm]", "",
              "| run | axis 1 | axis 2 | axis 3 | axis 4 | axis 5 | paper |", "|---|---|---|---|---|---|---|"]
    for key, run in result["runs"].items():
        pe = run["position_error_mm"]
        pr = PAPER["position_error_mm"][run["position_controller"]]
        lines.append(f"| {key} | " + " | ".join(_fmt_range(pe, a) for a in range(5))
                     + f" | ({pr[0]}, {pr[1]}) |")
    lines += ["", "## Figures", ""]
    for key, run in result["runs"].items():
        lines.append(f"### {key}")
        lines.append("")
        for fig in run["figures"]:
            lines.append(f"![{fig}]({fig})")
        lines.append("")
    path = Path(run_dir) / "report.md"
    path.write_text("\n".join(lines) + "\n")
    return path


def run_compare(noise_std_N: float = DEFAULT_NOISE_STD_N, quick: bool = False, out=None, jobs: int = 1,
                command: str = "pusupu compare") -> tuple[Path, dict]:
    """Run the matrix, write report.md, compare.json and the PNGs; return (folder, result)."""
    if not (np.isfinite(noise_std_N) and noise_std_N > 0):
        raise InputError("--noise-std", noise_std_N, "a finite number > 0 [N] (the noisy runs need noise)")
    if not (isinstance(jobs, int) and jobs >= 1):
        raise InputError("--jobs", jobs, "an integer >= 1")
    from pusupu_force_ctrl.factory import controller_parameters
    run_dir = new_run_dir("compare" + ("-quick" if quick else ""), out)
    duration = QUICK_DURATION_S if quick else None
    jobs_list = [(pos, force, cond, noise_std_N, duration, str(run_dir)) for pos, force, cond in matrix()]
    t0 = time.perf_counter()
    if jobs > 1:
        with ProcessPoolExecutor(max_workers=jobs) as pool:
            done = list(pool.map(_run_one, jobs_list))
    else:
        done = [_run_one(j) for j in jobs_list]
    wall = time.perf_counter() - t0
    runs = dict(done)
    tables = {table: {cond: comparison(runs, table, pos, base, new, cond) for cond in CONDITIONS}
              for table, pos, base, new in TABLES}
    result = {
        "command": command, "scenario": SCENARIO, "quick": quick,
        "duration_s": next(iter(runs.values()))["duration_s"], "noise_std_N": noise_std_N,
        "wall_time_s": wall, "runs": runs, "tables": tables, "paper": PAPER,
        "force_controller_parameters": {name: controller_parameters(name) for name in ("pi", "fuzzy_pid", "fofpid")},
    }
    write_summary(run_dir, result, "compare.json")
    write_report(run_dir, result)
    return run_dir, result


def main(args) -> int:
    command = "pusupu compare" + (" --quick" if args.quick else "") + (
        f" --noise-std {args.noise_std:g}" if args.noise_std != DEFAULT_NOISE_STD_N else "")
    run_dir, result = run_compare(args.noise_std, args.quick, args.out, args.jobs, command)
    for table, pos, base, new in TABLES:
        for cond in CONDITIONS:
            c = result["tables"][table][cond]
            print(f"{table} {cond}: E6 {base} {c['E_base_N'][5]:.2f} N, {new} {c['E_new_N'][5]:.2f} N; "
                  f"{c['verdict']}")
    print(f"wall time {result['wall_time_s']:.0f} s; report: {run_dir / 'report.md'}", file=sys.stdout)
    return 0
