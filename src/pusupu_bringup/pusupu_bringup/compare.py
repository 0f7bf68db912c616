"""``pusupu compare``: Wen et al.'s force-controller comparisons (Tables III and IV).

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

Engines (``--engine``): ``in_process`` (default) steps each run with
:func:`pusupu_bringup.engine.run_in_process`; ``graph`` makes each run a ``pusupu
run`` of the ROS 2 graph (:class:`pusupu_bringup.orchestrator.GraphRun`), one after
another (a graph run uses both cores), each in its own subfolder ``<run key>/``
(bag, summary.json, figures, logs), and takes its numbers from the bag read back.
Both engines feed the same numbers (:func:`cell_numbers`) to the same tables, and
``--quick`` cuts both at the same step, so the two reports agree number for number.

A run that faults (in process: ``run_in_process``'s fault; graph: the run's
``fault``) is shown in the tables as that fault, named; the other runs still run and
the command exits 1. SIGINT, SIGTERM or SIGHUP stops the current run (a graph run stops
every node and closes its bag) and writes a partial report that names the runs that
are missing; the exit code is then 128 + the signal number.
"""

from __future__ import annotations

import math
import signal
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
ENGINES = ("in_process", "graph")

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
                   help=f"only the first {QUICK_DURATION_S:g} s of the circle, on either engine "
                        "(smoke test; numbers are not results)")
    p.add_argument("--engine", choices=ENGINES, default="in_process",
                   help="in_process (default): the in-process engine; graph: each run a pusupu run of the "
                        "ROS 2 graph, one after another, in its own subfolder with its bag")
    p.add_argument("--jobs", type=int, default=1,
                   help="in_process runs in parallel processes (numbers unchanged; default 1); "
                        "the graph engine runs one at a time")
    p.set_defaults(func=main)


def steps_until(t_s, duration_s: float) -> int:
    """The steps of a run cut at ``duration_s``: the ticks t_k <= duration_s, as
    :func:`pusupu_bringup.engine.run_in_process` cuts with its ``duration_s``."""
    return int(np.searchsorted(t_s, duration_s + 1e-9))


def cell_numbers(rec) -> dict:
    """The numbers of one run of the matrix, from its record: the in-process engine's
    :class:`~pusupu_bringup.engine.RunRecord` or the one read back from a graph run's bag
    (:func:`pusupu_bringup.results.read_run_bag`); one implementation for both."""
    return {
        "duration_s": float(rec.t_s[-1]), "steps": int(len(rec.t_s)),
        "E_N": analysis.mean_abs_force_error_N(rec.branch_force_N, rec.branch_force_reference_N),
        "position_error_mm": analysis.position_error_mm(rec.position_error_m),
        "peak_branch_force_N": analysis.peak_abs(rec.branch_force_N),
        "torque_command_peak_Nm": float(np.max(np.abs(rec.torque_command_Nm))),
    }


def _label(pos: str, force: str, noise: float) -> str:
    return f"{pos} + {force}, {'load-cell noise %g N' % noise if noise else 'no noise'}"


def _cell_head(pos: str, force: str, cond: str, noise_std: float, engine: str) -> dict:
    return {"position_controller": pos, "force_controller": force, "condition": cond, "engine": engine,
            "load_cell_noise_std_N": noise_std if cond == "noise" else 0.0}


def fault_text(fault: dict) -> str:
    """A fault of either engine in words (graph: its ``message``; in process: node, reason, step)."""
    if fault.get("message"):
        return str(fault["message"])
    return (f"{fault.get('node')}: {fault.get('reason')} at step {fault.get('step')} "
            f"(t = {float(fault.get('t_s', math.nan)):.3f} s)")


def _run_one(job):
    """One run of the matrix in process (a top-level function, so a process pool can call it)."""
    pos, force, cond, noise_std, duration, run_dir = job
    from .engine import run_in_process
    from .scenario import load_robot_scenario
    scenario = load_robot_scenario(SCENARIO)
    cell = _cell_head(pos, force, cond, noise_std, "in_process")
    noise = cell["load_cell_noise_std_N"]
    rec = run_in_process(scenario, pos, force, load_cell_noise_std_N=noise, duration_s=duration)
    key = run_key(pos, force, cond)
    label = _label(pos, force, noise)
    t = rec.t_s
    figs = [
        figures.branch_forces(Path(run_dir) / f"{key}_branch_forces.png", t, rec.branch_force_N,
                              rec.branch_force_reference_N, f"Branch forces ({label})").name,
        figures.force_errors(Path(run_dir) / f"{key}_force_errors.png", t, rec.branch_force_N,
                             rec.branch_force_reference_N, f"Branch force errors ({label})").name,
        figures.position_errors(Path(run_dir) / f"{key}_position_errors.png", t, rec.position_error_m,
                                f"Position errors, axes 1-5 ({label})").name,
    ]
    cell.update(cell_numbers(rec))
    cell.update({"fault": rec.meta.get("fault"), "wall_time_s": rec.wall_time_s, "figures": figs})
    return key, cell


class Stopped(Exception):
    """A signal stopped the graph run in progress (its nodes are stopped, its folder kept)."""

    def __init__(self, signum: int):
        self.signum = signum
        super().__init__(f"stopped by {signal.Signals(signum).name}")


def _run_graph(job, progress: bool = False):
    """One run of the matrix as a ``pusupu run`` of the graph, in ``<run_dir>/<key>/``;
    its numbers from its bag. Raises :class:`Stopped` when a signal stopped it."""
    pos, force, cond, noise_std, duration, run_dir = job
    from .orchestrator import GraphRun
    from .results import RunContext, read_run_bag
    from .supervisor import StopRequested
    key = run_key(pos, force, cond)
    cell = _cell_head(pos, force, cond, noise_std, "graph")
    cell["folder"] = key
    run = GraphRun(SCENARIO, pos, force, cell["load_cell_noise_std_N"], progress=progress)
    if duration is not None:
        # GraphRun runs the scenario's whole plan; its plant runs n_steps steps (written to
        # params.yaml by prepare()), and the planner still plans the whole scenario, as
        # run_in_process does when it cuts at duration_s.
        run.n_steps = steps_until(run.table.t_s, duration)
    try:
        run.claim_domain()          # as pusupu run: the domain held, no nodes of ours left on it
    except InputError as exc:       # e.g. nodes of another graph on ROS_DOMAIN_ID: this run's fault
        cell.update({"fault": {"kind": "domain", "node": None, "message": str(exc)}, "figures": []})
        return key, cell
    try:
        run.prepare(str(Path(run_dir) / key))
    except BaseException:
        run.lease.release()         # execute() would have handed it to its supervisor
        raise
    t0 = time.perf_counter()
    code = run.execute()
    try:
        # finish() turns a signal while it reads the bag into finish_code, and may return
        # None when not even its summary could be written (run.fault then says why)
        summary = run.finish() or {}
    except StopRequested:
        raise
    except Exception as exc:  # noqa: BLE001 - reported as this run's fault, the others still run
        summary = {"fault": {"kind": "finish", "node": None, "message": f"reading the run back failed: "
                             f"{type(exc).__name__}: {exc}"}}
    cell["wall_time_s"] = time.perf_counter() - t0
    cell["fault"] = summary.get("fault") or run.fault
    code = code or getattr(run, "finish_code", 0)
    if code >= 128:
        raise Stopped(code - 128)
    if cell["fault"] is None:
        cell.update(cell_numbers(read_run_bag(run.run_dir / "bag", RunContext(dt_ns=run.dt_ns)).record))
    cell["figures"] = [f"{key}/{name}" for name in summary.get("figures", [])]
    return key, cell


def _run_matrix(jobs_list: list, engine: str, jobs: int, progress: bool) -> tuple[dict, dict | None]:
    """Every run, in matrix order; returns (runs by key, ``stopped`` or None). Sequential
    runs stop at SIGINT/SIGTERM/SIGHUP (the graph run in progress stops its nodes itself)."""
    if engine == "in_process" and jobs > 1:
        with ProcessPoolExecutor(max_workers=jobs) as pool:
            return dict(pool.map(_run_one, jobs_list)), None
    from .supervisor import STOP_SIGNALS, StopRequested, raise_on_signals
    runs: dict = {}
    stopped = None
    old = {s: signal.getsignal(s) for s in STOP_SIGNALS}
    raise_on_signals()
    try:
        for i, job in enumerate(jobs_list):
            key = run_key(*job[:3])
            try:
                if engine == "graph":
                    print(f"[{i + 1}/{len(jobs_list)}] {key}: graph run in {Path(job[5]) / key}", flush=True)
                    key, cell = _run_graph(job, progress)
                else:
                    key, cell = _run_one(job)
            except (Stopped, StopRequested) as exc:
                stopped = {"signal": signal.Signals(exc.signum).name, "signum": exc.signum, "during": key,
                           "folder": key if (Path(job[5]) / key).is_dir() else None}
                break
            runs[key] = cell
            if cell.get("fault"):
                print(f"{key}: fault: {fault_text(cell['fault'])}", file=sys.stderr, flush=True)
    finally:
        for s, h in old.items():
            signal.signal(s, h)
    return runs, stopped


def _absent(runs: dict, key: str) -> str | None:
    """Why a run has no numbers (None: it has them)."""
    cell = runs.get(key)
    if cell is None:
        return "missing (not run)"
    if cell.get("fault"):
        return f"fault: {fault_text(cell['fault'])}"
    return None


def comparison(runs: dict, table: str, pos: str, base: str, new: str, cond: str) -> dict:
    absent = {k: why for k in (run_key(pos, base, cond), run_key(pos, new, cond))
              if (why := _absent(runs, k)) is not None}
    if absent:
        return {"position_controller": pos, "base": base, "new": new, "condition": cond, "not_compared": absent,
                "verdict": "not compared: " + "; ".join(f"{k} {why}" for k, why in absent.items())}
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
    engine_text = ("the ROS 2 graph (`pusupu run` per run, each in its subfolder with its bag; numbers from "
                   "the bags)" if result["engine"] == "graph" else "the in-process engine")
    duration = result["duration_s"]
    lines += [f"Command: `{result['command']}`", ""]
    if result["stopped"]:
        st = result["stopped"]
        lines += [f"**Partial report: stopped by {st['signal']} during {st['during']}**"
                  + (f" (its folder `{st['folder']}/` has what it recorded)" if st.get("folder") else "")
                  + "; missing runs: " + ", ".join(result["missing"]) + ".", ""]
    if result["faults"]:
        lines += ["**Faults:** " + "; ".join(f"{k}: {msg}" for k, msg in result["faults"].items()), ""]
    lines += [f"Engine: {engine_text}. "
              f"Scenario `{SCENARIO}` (the Dou circle), "
              + (f"{duration:.3f} s" if duration is not None else "(no run finished)") + " simulated per run"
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
    runs = result["runs"]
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
            absent = c.get("not_compared", {})

            def e_text(force, i):
                key = run_key(pos, force, cond)
                if key in absent:
                    return "FAULT" if absent[key].startswith("fault") else "missing"
                return f"{runs[key]['E_N'][i]:.2f}"
            for i in range(6):
                imp = ("-", "-") if absent else (f"{c['I_imp'][i] * 100:.1f}", f"{c['signed_improvement'][i] * 100:+.1f}")
                lines.append(f"| {i + 1} | {e_text(base, i)} | {e_text(new, i)} | {imp[0]} | {imp[1]} | "
                             f"{paper['E_base_N'][i]:.2f} | {paper['E_new_N'][i]:.2f} | {paper['I_imp_pct'][i]:.2f} |")
            lines.append("")
    lines += ["## Position errors of axes 1-5 (following error, reference - encoder), range per axis [mm]", "",
              "| run | axis 1 | axis 2 | axis 3 | axis 4 | axis 5 | paper |", "|---|---|---|---|---|---|---|"]
    for pos, force, cond in matrix():
        key = run_key(pos, force, cond)
        pr = PAPER["position_error_mm"][pos]
        why = _absent(runs, key)
        cols = [why.replace("|", "/")] + [""] * 4 if why else [_fmt_range(runs[key]["position_error_mm"], a)
                                                               for a in range(5)]
        lines.append(f"| {key} | " + " | ".join(cols) + f" | ({pr[0]}, {pr[1]}) |")
    lines += ["", "## Figures", ""]
    for key, run in runs.items():
        lines.append(f"### {key}")
        lines.append("")
        for fig in run.get("figures", []):
            lines.append(f"![{fig}]({fig})")
        lines.append("")
    path = Path(run_dir) / "report.md"
    path.write_text("\n".join(lines) + "\n")
    return path


def run_compare(noise_std_N: float = DEFAULT_NOISE_STD_N, quick: bool = False, out=None, jobs: int = 1,
                command: str = "pusupu compare", engine: str = "in_process",
                progress: bool = False) -> tuple[Path, dict]:
    """Run the matrix, write report.md, compare.json and the PNGs; return (folder, result).

    ``result["faults"]`` (run key -> the fault in words) and ``result["stopped"]`` (None, or
    the signal and the run it stopped; ``result["missing"]`` names the runs not done) say
    whether the tables are complete."""
    if not (np.isfinite(noise_std_N) and noise_std_N > 0):
        raise InputError("--noise-std", noise_std_N, "a finite number > 0 [N] (the noisy runs need noise)")
    if not (isinstance(jobs, int) and jobs >= 1):
        raise InputError("--jobs", jobs, "an integer >= 1")
    if engine not in ENGINES:
        raise InputError("--engine", engine, "one of " + ", ".join(ENGINES))
    if engine == "graph" and jobs != 1:
        raise InputError("--jobs", jobs, "1 with --engine graph (a graph run uses both cores: one at a time)")
    from pusupu_force_ctrl.factory import controller_parameters
    run_dir = new_run_dir("compare" + ("-graph" if engine == "graph" else "") + ("-quick" if quick else ""), out)
    duration = QUICK_DURATION_S if quick else None
    jobs_list = [(pos, force, cond, noise_std_N, duration, str(run_dir)) for pos, force, cond in matrix()]
    t0 = time.perf_counter()
    runs, stopped = _run_matrix(jobs_list, engine, jobs, progress)
    wall = time.perf_counter() - t0
    tables = {table: {cond: comparison(runs, table, pos, base, new, cond) for cond in CONDITIONS}
              for table, pos, base, new in TABLES}
    durations = [r["duration_s"] for r in runs.values() if "duration_s" in r]
    result = {
        "command": command, "scenario": SCENARIO, "engine": engine, "quick": quick,
        "duration_s": durations[0] if durations else None, "noise_std_N": noise_std_N,
        "wall_time_s": wall, "complete": stopped is None and len(runs) == len(jobs_list),
        "stopped": stopped, "missing": [run_key(*j[:3]) for j in jobs_list if run_key(*j[:3]) not in runs],
        "faults": {k: fault_text(r["fault"]) for k, r in runs.items() if r.get("fault")},
        "runs": runs, "tables": tables, "paper": PAPER,
        "force_controller_parameters": {name: controller_parameters(name) for name in ("pi", "fuzzy_pid", "fofpid")},
    }
    write_summary(run_dir, result, "compare.json")
    write_report(run_dir, result)
    return run_dir, result


def main(args) -> int:
    command = ("pusupu compare" + (" --quick" if args.quick else "")
               + (f" --engine {args.engine}" if args.engine != "in_process" else "")
               + (f" --noise-std {args.noise_std:g}" if args.noise_std != DEFAULT_NOISE_STD_N else ""))
    run_dir, result = run_compare(args.noise_std, args.quick, args.out, args.jobs, command, args.engine,
                                  progress=sys.stderr.isatty())
    for table, pos, base, new in TABLES:
        for cond in CONDITIONS:
            c = result["tables"][table][cond]
            if "not_compared" in c:
                print(f"{table} {cond}: {c['verdict']}")
                continue
            print(f"{table} {cond}: E6 {base} {c['E_base_N'][5]:.2f} N, {new} {c['E_new_N'][5]:.2f} N; "
                  f"{c['verdict']}")
    print(f"wall time {result['wall_time_s']:.0f} s; report: {run_dir / 'report.md'}", file=sys.stdout)
    if result["stopped"]:
        print(f"pusupu compare: stopped by {result['stopped']['signal']}; partial report, missing: "
              + ", ".join(result["missing"]), file=sys.stderr)
        return 128 + result["stopped"]["signum"]
    if result["faults"]:
        print("pusupu compare: " + "; ".join(f"{k}: {m}" for k, m in result["faults"].items()), file=sys.stderr)
        return 1
    return 0
