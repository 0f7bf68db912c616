"""Wen et al.'s force-controller comparisons (Tables III and IV): :func:`run_compare`
(``pusupu compare``).

The matrix, all on the Dou circle (``dou_circle``), each without and with
Gaussian load-cell noise (``--noise-std``, default 5 N, 1 sigma, as the
``dou_circle_noise`` scenario):

* Table III: axes 1-5 under the three-loop controller; branch 6 PI (base) vs fuzzy-PID (new);
* Table IV: axes 1-5 under the 2-DOF IMC; branch 6 fuzzy-PID (base) vs FOFPID (new).

Every force controller uses the shipped gains of
``pusupu_force_ctrl/config/force_controllers.yaml``, which come from the one
tuning procedure of :mod:`pusupu_experiments.tuning` on ``tuning_waypoints`` (not
this trajectory); the position controllers keep the paper's parameters.

Writes into a new run folder ``report.md`` (tables next to the paper's
numbers, the ranking in words, computed from the numbers), ``compare.json``
(all numbers) and per run PNGs of branch forces, force errors and position
errors. Per branch i: E_i = mean |F_i - F_ref,i| [N], Wen eq. 31's
I_imp = |E_new - E_base| / |E_base| (positive whichever way it went) and the
signed improvement (E_base - E_new) / E_base (> 0: the new controller is better).

Noise seeds (``--seeds N``, default 1): every noisy cell is run N times, seed k
(k = 0 .. N-1) of the load cell's noise generator being ``FIRST_SEED + k`` in every
cell (``FIRST_SEED`` = 1, the scenario's ``load_cell.seed``), so the base and the new
controller of a table meet the same N noise sequences: a paired comparison. The
noise-free cells do not depend on the seed (the load cell draws its samples but scales
them by 0) and are run once. With N >= 2 the tables give per branch the mean E over
the seeds with its 95 % Student-t confidence interval
(:func:`pusupu_analysis.metrics.mean_confidence_interval`) and, per ranking, the p-value
of a two-sided paired t-test over the seeds of E_new - E_base
(:func:`pusupu_analysis.metrics.paired_test`) and whether the difference is significant
at 5 %. Why a paired t-test: the pairs share their noise sequence, so the differences
remove the part of E that the sequence moves alike for both controllers; with the few
seeds a run can afford (5), a rank test such as Wilcoxon's signed-rank test cannot reach
p < 0.05 at all (its smallest two-sided p with 5 pairs is 0.0625). ``--seeds 1`` gives
the single-seed report of before, number for number. compare.json keeps every per-seed
number (``runs.<key>.per_seed``).

Runs go through :func:`pusupu_experiments.cluster.run_jobs`: ``--jobs N`` (default 1) local
Dask worker processes, ``--jobs 0`` serially in this process, ``--scheduler ADDRESS`` the
workers of an existing Dask cluster; the numbers are the same whichever way.

Engines (``--engine``): ``in_process`` (default) steps each run with
:func:`pusupu_sim.engine.run_in_process`; ``graph`` makes each run a ``pusupu
run`` of the ROS 2 graph (:func:`pusupu_bringup.driver.drive`), one after
another (a graph run uses both cores), each in its own subfolder ``<run key>/``
(bag, summary.json, figures, logs), and takes its numbers from the bag read back
(one seed only, in this process).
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
from pathlib import Path

import numpy as np

from pusupu_common.contract import POSITION_AXES, REDUNDANT_BRANCH
from pusupu_common.runs import new_run_dir, write_summary, write_text
from pusupu_common.stop_signals import STOP_SIGNALS, StopRequested, raise_on_signals
from pusupu_common.validation import InputError, in_range, integer
from pusupu_dynamics import papers
from pusupu_force_ctrl.factory import controller_parameters
from pusupu_scenarios.scenario import load_robot_scenario
from pusupu_sim.engine import run_in_process
from pusupu_sim.run_options import noise_std_limit_N
from pusupu_analysis import figures
from pusupu_analysis import metrics as analysis
from pusupu_analysis.results import RunContext, read_run_bag
from pusupu_bringup import driver
from pusupu_bringup.driver import GraphOptions

from pusupu_experiments import cluster

SCENARIO = "dou_circle"
DEFAULT_NOISE_STD_N = 5.0   # as the dou_circle_noise scenario
#: the most noise seeds per noisy cell (--seeds; pusupu sensitivity's bound too)
MAX_SEEDS = 100
QUICK_DURATION_S = 0.4      # --quick: the first 0.4 s of the circle (a smoke test, not a result)

#: (table key, position controller, base force controller, new force controller)
TABLES = (
    ("table_iii", "three_loop", "pi", "fuzzy_pid"),
    ("table_iv", "imc", "fuzzy_pid", "fofpid"),
)
CONDITIONS = ("clean", "noise")
ENGINES = ("in_process", "graph")
FIRST_SEED = 1              # the load cell's seed of seed index 0: the scenario's load_cell.seed

# Published numbers (Wen et al. 2017, section IV), printed next to ours, never used in a computation.
PAPER = {            # (pusupu_dynamics.papers: the one place of the papers' numbers)
    "table_iii": papers.WEN_TABLE_III, "table_iv": papers.WEN_TABLE_IV,
    "position_error_mm": papers.WEN_POSITION_ERROR_MM,
    "source": "Wen et al. 2017, Tables III and IV, section IV (Figs. 16, 23); noise-free runs only",
}


def run_key(position_controller: str, force_controller: str, condition: str) -> str:
    return f"{position_controller}-{force_controller}-{condition}"


def noise_seeds(n_seeds: int) -> list[int]:
    """The load-cell seeds of the N runs of a noisy cell, the same list for every cell
    (seed k = ``FIRST_SEED`` + k, a function of k only), so that base and new pair up."""
    integer("--seeds", n_seeds, 1, MAX_SEEDS)
    return [FIRST_SEED + k for k in range(n_seeds)]


def matrix() -> list[tuple[str, str, str]]:
    """The distinct runs (position controller, force controller, condition), in report order."""
    out = []
    for _, pos, base, new in TABLES:
        for cond in CONDITIONS:
            for force in (base, new):
                if (pos, force, cond) not in out:
                    out.append((pos, force, cond))
    return out


def cell_numbers(rec) -> dict:
    """The numbers of one run of the matrix, from its record: the in-process engine's
    :class:`~pusupu_analysis.run_record.RunRecord` or the one read back from a graph run's bag
    (:func:`pusupu_analysis.results.read_run_bag`); one implementation for both."""
    return {
        "duration_s": float(rec.t_s[-1]), "steps": int(len(rec.t_s)),
        "E_N": analysis.mean_abs_force_error_N(rec.branch_force_N, rec.branch_force_reference_N),
        "position_error_mm": analysis.position_error_mm(rec.position_error_m),
        "peak_branch_force_N": analysis.peak_abs(rec.branch_force_N),
        "torque_command_peak_Nm": float(np.max(np.abs(rec.torque_command_Nm))),
    }


def _label(pos: str, force: str, noise: float) -> str:
    return f"{pos} + {force}, {'load-cell noise %g N' % noise if noise else 'no noise'}"


def cell_head(pos: str, force: str, cond: str, noise_std: float, engine: str) -> dict:
    """The keys of one run of the matrix that say which run it is."""
    return {"position_controller": pos, "force_controller": force, "condition": cond, "engine": engine,
            "load_cell_noise_std_N": noise_std if cond == "noise" else 0.0}


def fault_text(fault: dict) -> str:
    """A fault of either engine in words (graph: its ``message``; in process: node, reason, step)."""
    if fault.get("message"):
        return str(fault["message"])
    return (f"{fault.get('node')}: {fault.get('reason')} at step {fault.get('step')} "
            f"(t = {float(fault.get('t_s', math.nan)):.3f} s)")


def run_one(job):
    """One run of the matrix in process (a top-level function, so a Dask worker can call it):
    ``(pos, force, cond, noise_std, duration, run_dir, seed, with_figures)``."""
    pos, force, cond, noise_std, duration, run_dir, seed, with_figures = job
    scenario = load_robot_scenario(SCENARIO).with_load_cell_seed(seed)
    cell = cell_head(pos, force, cond, noise_std, "in_process")
    cell["seed"] = seed
    noise = cell["load_cell_noise_std_N"]
    rec = run_in_process(scenario, pos, force, load_cell_noise_std_N=noise, duration_s=duration)
    key = run_key(pos, force, cond)
    label = _label(pos, force, noise)
    t = rec.t_s
    figs = [] if not with_figures else [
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
    """One run of the matrix as a graph run (:func:`pusupu_bringup.driver.drive`, as ``pusupu
    run``), in ``<run_dir>/<key>/``; its numbers from its bag. Raises :class:`Stopped` when
    a signal stopped it."""
    pos, force, cond, noise_std, duration, run_dir = job
    key = run_key(pos, force, cond)
    cell = cell_head(pos, force, cond, noise_std, "graph")
    cell["folder"] = key
    # cut at duration as run_in_process cuts (the planner still plans the whole scenario)
    options = GraphOptions(scenario=SCENARIO, position_controller=pos, force_controller=force,
                           load_cell_noise_std_N=cell["load_cell_noise_std_N"], duration_s=duration,
                           dou_example=False, progress=progress, out=str(Path(run_dir) / key))
    t0 = time.perf_counter()
    try:
        outcome = driver.drive(options)
    except InputError as exc:       # e.g. nodes of another graph on ROS_DOMAIN_ID: this run's fault
        cell.update({"fault": {"kind": "domain", "node": None, "message": str(exc)}, "figures": []})
        return key, cell
    except StopRequested:
        raise
    except Exception as exc:  # noqa: BLE001 - reported as this run's fault, the others still run
        outcome = driver.GraphOutcome(run_dir=Path(run_dir) / key, summary=None, exit_code=1, fault={
            "kind": "finish", "node": None, "message": f"reading the run back failed: {type(exc).__name__}: {exc}"})
    if outcome.write_error is not None:
        raise OSError(outcome.write_error)
    summary = outcome.summary or {}
    cell["wall_time_s"] = time.perf_counter() - t0
    cell["fault"] = outcome.fault
    if outcome.exit_code >= 128:
        raise Stopped(outcome.exit_code - 128)
    if cell["fault"] is None:
        cell.update(cell_numbers(read_run_bag(outcome.run_dir / "bag", RunContext(dt_ns=outcome.dt_ns)).record))
    cell["figures"] = [f"{key}/{name}" for name in summary.get("figures", [])]
    return key, cell


def _run_matrix(jobs_list: list, engine: str, jobs: int, progress: bool,
                scheduler: str | None = None) -> tuple[list, dict | None]:
    """Every run, in job order (None: not done); returns (cells, ``stopped`` or None).
    SIGINT/SIGTERM/SIGHUP stop the runs (the graph run in progress stops its nodes itself;
    in process: the Dask futures are cancelled and the local cluster closed) and keep the
    runs done so far."""
    cells: list = [None] * len(jobs_list)
    stopped = None

    def arrived(i, result):
        cells[i] = result[1]
        if result[1].get("fault"):
            print(f"{result[0]} (seed {jobs_list[i][6]}): fault: {fault_text(result[1]['fault'])}",
                  file=sys.stderr, flush=True)
    old = {s: signal.getsignal(s) for s in STOP_SIGNALS}
    raise_on_signals()
    try:
        if engine == "graph":
            for i, job in enumerate(jobs_list):
                key = run_key(*job[:3])
                print(f"[{i + 1}/{len(jobs_list)}] {key}: graph run in {Path(job[5]) / key}", flush=True)
                key, cell = _run_graph(job[:6], progress)
                cell["seed"] = job[6]       # FIRST_SEED: the scenario's load_cell.seed, which the graph uses
                arrived(i, (key, cell))
        else:
            cluster.run_jobs(run_one, jobs_list, workers=jobs, scheduler=scheduler, progress=progress,
                             desc="compare runs", label=lambda job: f"{run_key(*job[:3])}, seed {job[6]}",
                             on_result=arrived)
    except (Stopped, StopRequested) as exc:
        # the first run not done (or the last one, if the signal came after it)
        first_missing = next((i for i, c in enumerate(cells) if c is None), len(jobs_list) - 1)
        key = run_key(*jobs_list[first_missing][:3])
        stopped = {"signal": signal.Signals(exc.signum).name, "signum": exc.signum, "during": key,
                   "folder": key if engine == "graph" and (Path(jobs_list[first_missing][5]) / key).is_dir()
                   else None}
    finally:
        for s, h in old.items():
            signal.signal(s, h)
    return cells, stopped


def merge_seeds(cells: list[dict]) -> dict:
    """One cell of the tables from its runs over the seeds (in seed order, all done): the
    first seed's cell (figures, position errors) with, for 2 or more seeds, ``E_N`` the mean
    over the seeds, ``E_N_ci95`` per branch (:func:`analysis.mean_confidence_interval`),
    ``seeds`` and ``per_seed`` (every seed's numbers). A fault of any seed is the cell's."""
    out = dict(cells[0])
    if len(cells) == 1:
        return out
    keep = ("seed", "E_N", "position_error_mm", "peak_branch_force_N", "torque_command_peak_Nm", "fault",
            "wall_time_s")
    out["seeds"] = [c["seed"] for c in cells]
    out["per_seed"] = [{k: c.get(k) for k in keep} for c in cells]
    out["wall_time_s"] = sum(c.get("wall_time_s", 0.0) for c in cells)
    faulted = [c for c in cells if c.get("fault")]
    if faulted:
        first = faulted[0]
        out["fault"] = dict(first["fault"], message=f"seed {first['seed']}: {fault_text(first['fault'])}")
        return out
    e = np.array([c["E_N"] for c in cells])          # (seeds, branches)
    out["E_N_ci95"] = [analysis.mean_confidence_interval(e[:, i]) for i in range(e.shape[1])]
    out["E_N"] = [ci["mean"] for ci in out["E_N_ci95"]]
    return out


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
    run_base, run_new = runs[run_key(pos, base, cond)], runs[run_key(pos, new, cond)]
    e_base, e_new = run_base["E_N"], run_new["E_N"]
    signed = analysis.signed_improvement(e_new, e_base)
    out = {"position_controller": pos, "base": base, "new": new, "condition": cond,
           "E_base_N": e_base, "E_new_N": e_new,
           "I_imp": analysis.improvement(e_new, e_base), "signed_improvement": signed,
           "new_better_branches": [i + 1 for i, s in enumerate(signed) if s > 0]}
    tests = None
    if "per_seed" in run_base:
        if run_base["seeds"] != run_new.get("seeds"):     # cannot happen: noise_seeds is one list
            raise ValueError(f"unpaired seeds {run_base['seeds']} vs {run_new.get('seeds')}")
        eb = np.array([r["E_N"] for r in run_base["per_seed"]])
        en = np.array([r["E_N"] for r in run_new["per_seed"]])
        tests = [analysis.paired_test(eb[:, i], en[:, i]) for i in range(eb.shape[1])]
        out["statistics"] = {"seeds": run_base["seeds"], "E_base_ci95": run_base["E_N_ci95"],
                             "E_new_ci95": run_new["E_N_ci95"], "paired_test": tests}
    out["verdict"] = verdict(base, new, e_base, e_new, tests)
    return out


def verdict(base: str, new: str, e_base, e_new, tests: list[dict] | None = None) -> str:
    """The ranking in words, from the numbers only; with ``tests`` (per branch
    :func:`analysis.paired_test` over the seeds; ``e_base``/``e_new`` their means), whether
    each ranking is significant."""
    e_base = np.asarray(e_base)
    e_new = np.asarray(e_new)
    better = [i + 1 for i in range(6) if e_new[i] < e_base[i]]
    s6 = (e_base[REDUNDANT_BRANCH] - e_new[REDUNDANT_BRANCH]) / e_base[REDUNDANT_BRANCH]
    mean_b, mean_n = float(e_base.mean()), float(e_new.mean())
    if len(better) == 6:
        head = f"{new} has a smaller force error than {base} on all six branches"
    elif not better:
        head = f"{new} has a larger force error than {base} on all six branches"
    else:
        head = (f"{new} has a smaller force error than {base} on {len(better)} of 6 branches "
                f"({', '.join(map(str, better))})")
    way = "better" if s6 > 0 else "worse"
    mean_text = "mean over seeds " if tests else ""
    text = (f"{head}; on the force-controlled branch 6, {mean_text}E = {e_new[REDUNDANT_BRANCH]:.2f} N vs {e_base[REDUNDANT_BRANCH]:.2f} N "
            f"({abs(s6) * 100:.1f} % {way}); mean over branches {mean_n:.2f} N vs {mean_b:.2f} N.")
    if not tests:
        return text
    t6 = tests[REDUNDANT_BRANCH]
    sig = [i + 1 for i, t in enumerate(tests) if t["significant"]]
    level = f"{analysis.SIGNIFICANCE * 100:g} %"
    if t6["p_value"] is None:
        return text + f" Branch 6: not tested ({t6['n']} seed)."
    return (text + f" Branch 6: the difference is {'' if t6['significant'] else 'not '}significant at {level} "
            f"(paired t-test over {t6['n']} seeds, p = {t6['p_value']:.2g}); significant on "
            + (f"branches {', '.join(map(str, sig))}" if sig else "no branch") + " of 6.")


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
              f"`python -m pusupu_experiments.tuning` on `tuning_waypoints`, not this trajectory); position "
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
                      f"**Result:** {c['verdict']}", ""]
            stats = c.get("statistics")
            if stats:
                lines += [f"Mean over {len(stats['seeds'])} noise seeds ({', '.join(map(str, stats['seeds']))}; "
                          "the same for both controllers) with its 95 % confidence interval (Student t); p: "
                          "two-sided paired t-test of E_new - E_base over the seeds; significant: p < 0.05.", "",
                          f"| branch | E {base} [N] (95 % CI) | E {new} [N] (95 % CI) | I_imp [%] | signed [%] "
                          f"| p | significant at 5 % | paper {paper['base_label']} | paper {paper['new_label']} "
                          "| paper I_imp [%] |",
                          "|---:|---:|---:|---:|---:|---:|:---:|---:|---:|---:|"]
                for i in range(6):
                    b, n, t = stats["E_base_ci95"][i], stats["E_new_ci95"][i], stats["paired_test"][i]
                    lines.append(f"| {i + 1} | {b['mean']:.2f} ({b['low']:.2f}, {b['high']:.2f}) | "
                                 f"{n['mean']:.2f} ({n['low']:.2f}, {n['high']:.2f}) | {c['I_imp'][i] * 100:.1f} | "
                                 f"{c['signed_improvement'][i] * 100:+.1f} | {t['p_value']:.2g} | "
                                 f"{'yes' if t['significant'] else 'no'} | {paper['E_base_N'][i]:.2f} | "
                                 f"{paper['E_new_N'][i]:.2f} | {paper['I_imp_pct'][i]:.2f} |")
                lines.append("")
                continue
            if result.get("n_seeds", 1) > 1 and cond == "clean":
                lines += ["No noise: one run per controller (the noise-free load cell does not depend on the "
                          "seed), so no interval and no test.", ""]
            lines += [f"| branch | E {base} [N] | E {new} [N] | I_imp [%] | signed [%] | paper {paper['base_label']} "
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
    lines += ["## Position errors of axes 1-5 (following error, reference - encoder), range per axis [mm]"
              + (f" (noisy runs: seed {FIRST_SEED})" if result.get("n_seeds", 1) > 1 else ""), "",
              "| run | axis 1 | axis 2 | axis 3 | axis 4 | axis 5 | paper |", "|---|---|---|---|---|---|---|"]
    for pos, force, cond in matrix():
        key = run_key(pos, force, cond)
        pr = PAPER["position_error_mm"][pos]
        why = _absent(runs, key)
        cols = [why.replace("|", "/")] + [""] * 4 if why else [_fmt_range(runs[key]["position_error_mm"], a)
                                                               for a in range(POSITION_AXES)]
        lines.append(f"| {key} | " + " | ".join(cols) + f" | ({pr[0]}, {pr[1]}) |")
    lines += ["", "## Figures", ""]
    for key, run in runs.items():
        lines.append(f"### {key}")
        lines.append("")
        for fig in run.get("figures", []):
            lines.append(f"![{fig}]({fig})")
        lines.append("")
    return write_text(Path(run_dir) / "report.md", "\n".join(lines) + "\n")


def run_compare(noise_std_N: float = DEFAULT_NOISE_STD_N, quick: bool = False, out=None, jobs: int = 1,
                command: str = "pusupu compare", engine: str = "in_process",
                progress: bool = False, seeds: int = 1, scheduler: str | None = None) -> tuple[Path, dict]:
    """Run the matrix, write report.md, compare.json and the PNGs; return (folder, result).

    ``seeds``: noise seeds per noisy cell (module docstring); ``jobs``, ``scheduler``: where
    the in-process runs go (:func:`pusupu_experiments.cluster.run_jobs`); ``progress``: a bar
    over the in-process runs, or each graph run's own progress.
    ``result["faults"]`` (run key -> the fault in words) and ``result["stopped"]`` (None, or
    the signal and the run it stopped; ``result["missing"]`` names the runs not done) say
    whether the tables are complete."""
    in_range("--noise-std", noise_std_N, 0.0, noise_std_limit_N(), low_open=True)   # the noisy runs need noise
    cluster.check_workers("--jobs", jobs)
    seed_list = noise_seeds(seeds)
    if engine not in ENGINES:
        raise InputError("--engine", engine, "one of " + ", ".join(ENGINES))
    if engine == "graph":
        if jobs > 1:
            raise InputError("--jobs", jobs, "0 or 1 with --engine graph (a graph run uses both cores: one at a time)")
        if seeds != 1:
            raise InputError("--seeds", seeds, "1 with --engine graph (one graph run per cell)")
        if scheduler is not None:
            raise InputError("--scheduler", scheduler, "none with --engine graph (graph runs run here)")
    if scheduler is not None:
        cluster.check_scheduler(scheduler)        # refused before the run folder is made
    run_dir = new_run_dir("compare" + ("-graph" if engine == "graph" else "") + ("-quick" if quick else ""), out)
    duration = QUICK_DURATION_S if quick else None
    jobs_list = [(pos, force, cond, noise_std_N, duration, str(run_dir), seed, k == 0)
                 for pos, force, cond in matrix()
                 for k, seed in enumerate(seed_list if cond == "noise" else seed_list[:1])]
    t0 = time.perf_counter()
    cells, stopped = _run_matrix(jobs_list, engine, jobs, progress, scheduler)
    wall = time.perf_counter() - t0
    runs = {}
    for pos, force, cond in matrix():
        key = run_key(pos, force, cond)
        mine = [c for job, c in zip(jobs_list, cells) if run_key(*job[:3]) == key]
        if all(c is not None for c in mine):
            runs[key] = merge_seeds(mine)
    tables = {table: {cond: comparison(runs, table, pos, base, new, cond) for cond in CONDITIONS}
              for table, pos, base, new in TABLES}
    durations = [r["duration_s"] for r in runs.values() if "duration_s" in r]
    result = {
        "command": command, "scenario": SCENARIO, "engine": engine, "quick": quick,
        "n_seeds": seeds, "seeds": seed_list,
        "duration_s": durations[0] if durations else None, "noise_std_N": noise_std_N,
        "wall_time_s": wall, "complete": stopped is None and len(runs) == len(matrix()),
        "stopped": stopped, "missing": [run_key(*r) for r in matrix() if run_key(*r) not in runs],
        "faults": {k: fault_text(r["fault"]) for k, r in runs.items() if r.get("fault")},
        "runs": runs, "tables": tables, "paper": PAPER,
        "force_controller_parameters": {name: controller_parameters(name) for name in ("pi", "fuzzy_pid", "fofpid")},
    }
    write_summary(run_dir, result, "compare.json")
    write_report(run_dir, result)
    return run_dir, result


def compare_exit_code(result: dict) -> int:
    """``pusupu compare``'s exit code for a :func:`run_compare` result: 128 + N when signal N
    stopped it, 1 when a run faulted, else 0."""
    if result["stopped"]:
        return 128 + result["stopped"]["signum"]
    return 1 if result["faults"] else 0
