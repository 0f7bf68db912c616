"""``pusupu sensitivity``: which force controller wins as the plant changes.

The comparisons of ``pusupu compare`` (:data:`pusupu_experiments.compare.TABLES`:
Table III, PI (base) vs fuzzy-PID (new) under three-loop positions; Table IV,
fuzzy-PID (base) vs FOFPID (new) under the 2-DOF IMC), on the Dou circle with
5 N (1 sigma) load-cell noise, over a grid of plants:

* friction scale: a factor on every friction coefficient of the shipped plant
  (the plant schema's ``model.friction.*``: rail and screw Coulomb, breakaway and viscous terms;
  0: friction off);
* PMAC -> DSP link delay [control periods] (scenario ``link: delay_s``, periods times the period);
* load-cell bandwidth [Hz] (scenario ``load_cell: bandwidth_hz``; 0: an ideal cell).

Each grid point is the ``dou_circle`` scenario with those three sections set,
validated by the scenario loader (:func:`pusupu_scenarios.scenario.robot_scenario_from_dict`)
as a user's file would be. Each controller runs on seeds 1..N of the load cell's
noise; the two controllers of a comparison run on the same seeds (paired).

**Numbers per grid point and table.** The metric is the mean over branches 1-6
of Wen's E_i = mean_k |F_i - F_ref,i| [N] (:func:`pusupu_experiments.compare.cell_numbers`),
the branch-wise errors kept as well; for the force-controlled branch 6 alone,
E6 is reported next to it. Per seed s: d_s = E_new,s - E_base,s; over seeds the
mean of d with its 95 % CI (Student t, n - 1 degrees of freedom) and the paired
t-test (:func:`pusupu_analysis.metrics.paired_test`). The relative improvement is
-mean(d) / mean(E_base) (> 0: the new controller is better), its CI the CI of d
divided by -mean(E_base) (the base's spread over seeds is not propagated; it is
small against the difference at 5 N noise). The new controller *wins* where
mean(d) < 0; the difference is *significant* where its CI excludes 0. The
paper's ranking *holds* at a point where the new controller wins significantly.

**Re-tuning** (``--retune``): at the grid's corner plants (every combination of
the smallest and largest friction scale, delay and bandwidth) and at the shipped
plant, the three force controllers are re-tuned by the one tuning procedure
(:func:`pusupu_experiments.tuning.tune` on ``tuning_waypoints`` with that plant's
sections), with ``--retune-budget`` candidates each (the procedure's own budget is
200; a smaller one is stated in the report), and the comparisons are run again
there with the re-tuned gains. The shipped plant's re-tuning shows what the budget
alone does to the gains (the shipped gains came from budget 200 on that plant).

Writes into a new folder: ``sensitivity.json`` (every number), one heat map per
table (``heatmap_table_iii.png``, ``heatmap_table_iv.png``: a panel per friction
scale, delay x bandwidth, colour = relative improvement of the new controller,
each cell annotated with it, its CI and ``*`` where significant) and ``report.md``
(a paragraph written from the numbers, the tables, the figures).
"""

from __future__ import annotations

import itertools
import math
import time
from dataclasses import dataclass
from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np
import yaml
from matplotlib.colors import TwoSlopeNorm

from pusupu_common.config import read_yaml
from pusupu_common.contract import REDUNDANT_BRANCH
from pusupu_common.runs import new_run_dir, write_summary, write_text
from pusupu_common.timebase import control_period_s
from pusupu_common.validation import InputError
from pusupu_force_ctrl.factory import controller_parameters
from pusupu_force_ctrl.scenario_spec import link_params
from pusupu_plant_sim.scenario_spec import plant_config_from_scenario
from pusupu_plant_sim.sensors import LoadCellParams
from pusupu_scenarios.scenario import load_robot_scenario, robot_scenario_from_dict
from pusupu_scenarios.scenario_files import resolve
from pusupu_sim.engine import plan_scenario, run_in_process

from pusupu_analysis import figures     # the Agg backend, and whole files only (before pyplot draws)
from pusupu_analysis import metrics as analysis

from pusupu_experiments import cluster, compare, tuning
from pusupu_experiments.sensitivity_report import (  # noqa: F401 - also sensitivity.<name>, as before
    NOISE_STD_N, SCENARIO, comparison_row, point_key, retune_paragraph, summary_counts, table_paragraph,
    write_report)

QUICK_DURATION_S = compare.QUICK_DURATION_S
QUICK_TUNING_DURATION_S = 0.3      # --quick --retune: the first 0.3 s of the tuning tour
DEFAULT_FRICTION_SCALES = (0.0, 1.0, 2.0)
DEFAULT_DELAYS = (0, 1, 3)
DEFAULT_BANDWIDTHS_HZ = (0.0, 200.0, 50.0)
DEFAULT_SEEDS = 3
MAX_SEEDS = compare.MAX_SEEDS
MAX_FRICTION_SCALE = 100.0         # 100 x the shipped friction: far beyond any rail guide
FORCE_CONTROLLERS = ("pi", "fuzzy_pid", "fofpid")
#: the shipped plant's point (the plant schema, link.yaml), re-tuned too as the budget's reference
SHIPPED_POINT = (1.0, 1, 200.0)


# -- the grid ------------------------------------------------------------------------------
def friction_section(base, scale: float) -> dict:
    """A scenario ``friction`` section: every coefficient of ``base`` (FrictionParams)
    times ``scale``; 0 switches friction off."""
    def scaled(values):
        return [float(v) * scale for v in values]
    return {
        "enabled": bool(base.enabled and scale > 0.0),
        "rail": {"coulomb_N": scaled(base.rail_coulomb_N), "breakaway_N": scaled(base.rail_breakaway_N),
                 "viscous_N_s_m": scaled(base.rail_viscous_N_s_m)},
        "screw": {"coulomb_Nm": scaled(base.screw_coulomb_Nm), "breakaway_Nm": scaled(base.screw_breakaway_Nm),
                  "viscous_Nm_s_rad": scaled(base.screw_viscous_Nm_s_rad)},
        "stribeck_velocity_m_s": [float(v) for v in base.stribeck_velocity_m_s],
    }


def plant_scenario_data(scenario_name: str, point, seed: int | None = None) -> tuple[dict, Path]:
    """The scenario file's data of ``scenario_name`` with the grid point's plant sections
    (friction, link delay, load-cell bandwidth; the noise ``seed`` if given), and its path."""
    scale, delay, bw = point
    path = resolve(scenario_name)
    data = dict(read_yaml(path))
    base = plant_config_from_scenario(data, str(path)).friction     # the file's friction over the plant schema's
    cell = dict(data.get("load_cell") or {}, bandwidth_hz=float(bw))
    if seed is not None:
        cell["seed"] = int(seed)
    # the grid's delay in control periods, the scenario's in seconds (whole periods again when applied)
    link = dict(data.get("link") or {}, delay_s=int(delay) * control_period_s(data["control_rate_hz"]))
    data.update(friction=friction_section(base, float(scale)), load_cell=cell, link=link)
    return data, path


def grid_scenario(point, seed: int):
    """The RobotScenario of one grid point and noise seed (validated as a user's file)."""
    data, path = plant_scenario_data(SCENARIO, point, seed)
    return robot_scenario_from_dict(data, path)


def grid_points(friction_scales, delays, bandwidths) -> list[tuple]:
    return [(float(f), int(d), float(b)) for f, d, b in itertools.product(friction_scales, delays, bandwidths)]


def corner_points(friction_scales, delays, bandwidths) -> list[tuple]:
    """Every combination of the smallest and largest value of each grid axis."""
    axes = [sorted({min(a), max(a)}) for a in (friction_scales, delays, bandwidths)]
    return grid_points(*axes)


# -- jobs ----------------------------------------------------------------------------------
@dataclass(frozen=True)
class RunSpec:
    """One plant run of the study (picklable): a grid point, a noise seed, the controllers,
    optional force-controller gains (YAML overrides; empty: the shipped ones)."""

    point: tuple
    seed: int
    position_controller: str
    force_controller: str
    duration_s: float | None
    gains: tuple = ()           # ((key, value), ...)
    gains_label: str = "shipped"


@dataclass(frozen=True)
class TuneSpec:
    """One re-tuning (picklable): a force controller at a grid point's plant, by
    :func:`pusupu_experiments.tuning.tune` on the tuning scenario file ``scenario_path``."""

    point: tuple
    force_controller: str
    scenario_path: str
    budget: int
    n_explore: int
    duration_s: float | None


_TABLES_CACHE: dict = {}


def run_job(spec):
    """One job of the study, in whatever process runs it: a :class:`RunSpec` (returns the
    run's :func:`~pusupu_experiments.compare.cell_numbers` and fault) or a :class:`TuneSpec`
    (returns the tuning's best gains and costs)."""
    if isinstance(spec, TuneSpec):
        res = tuning.tune(spec.force_controller, budget=spec.budget, n_explore=spec.n_explore,
                          scenario=spec.scenario_path, duration_s=spec.duration_s)
        return {"best_gains": res["best_gains"], "best": {k: res["best"][k] for k in ("E6_N", "R_N", "J_N")},
                "start": res["start"], "n_runs": res["n_runs"], "wall_s": res["wall_s"],
                "shipped": tuning.shipped_gains_cost(spec.force_controller, spec.scenario_path, spec.duration_s)}
    scenario = grid_scenario(spec.point, spec.seed)
    if SCENARIO not in _TABLES_CACHE:       # the plan does not depend on the plant: one per process
        _TABLES_CACHE[SCENARIO] = plan_scenario(scenario)
    rec = run_in_process(scenario, spec.position_controller, spec.force_controller,
                         load_cell_noise_std_N=NOISE_STD_N, force_controller_overrides=dict(spec.gains),
                         duration_s=spec.duration_s, table=_TABLES_CACHE[SCENARIO])
    fault = rec.meta.get("fault")
    out = {"fault": fault, "wall_time_s": rec.wall_time_s}
    if fault is None:
        out.update(compare.cell_numbers(rec))
    return out


def execute(jobs: list, n_jobs: int, scheduler: str | None, what: str, progress: bool = False) -> list:
    """Every job of one phase of the study, through :func:`pusupu_experiments.cluster.run_jobs`
    (``n_jobs`` local Dask workers, 0: serially here, or the cluster at ``scheduler``);
    results in job order, so the numbers do not depend on where they ran. ``progress``: a
    bar named ``what`` on stderr."""
    return cluster.run_jobs(run_job, jobs, workers=n_jobs, scheduler=scheduler, progress=progress, desc=what,
                            label=job_label)


def job_label(spec) -> str:
    """A job named in a failure: its grid point, controllers and seed (or the tuning)."""
    if isinstance(spec, TuneSpec):
        return f"tuning {spec.force_controller} at {point_key(spec.point)}"
    return f"{spec.position_controller} + {spec.force_controller} at {point_key(spec.point)}, seed {spec.seed}"


def run_specs(points, seeds: int, duration_s, gains_by_point: dict | None = None) -> list[RunSpec]:
    """The runs of both tables at ``points`` on seeds 1..``seeds``; with ``gains_by_point``
    ({point: {controller: gains}}), those gains instead of the shipped ones."""
    specs = []
    for point in points:
        for pos, force, cond in compare.matrix():
            if cond != "noise":         # the study's condition: 5 N load-cell noise
                continue
            gains, label = (), "shipped"
            if gains_by_point is not None:
                gains, label = tuple(sorted(gains_by_point[point][force].items())), "retuned"
            for seed in range(1, seeds + 1):
                specs.append(RunSpec(point, seed, pos, force, duration_s, gains, label))
    return specs


# -- numbers -------------------------------------------------------------------------------
def paired_difference(new, base) -> dict:
    """new - base over seed-paired samples: :func:`analysis.mean_confidence_interval` of the
    differences (``mean``, ``ci_low``, ``ci_high``, ...) with :func:`analysis.paired_test`'s
    ``t``, ``p`` and ``significant`` (p < 0.05, two-sided)."""
    test = analysis.paired_test(base, new)        # checks both: finite, as many new as base
    ci = analysis.mean_confidence_interval(np.asarray(new, dtype=float) - np.asarray(base, dtype=float))
    return {"n": ci["n"], "mean": ci["mean"], "std": ci["std"], "half_width": ci["half_width"],
            "ci_low": ci["low"], "ci_high": ci["high"], "confidence": ci["confidence"],
            "t": test["t"], "p": test["p_value"], "significant": test["significant"]}


def compare_paired(e_base_runs, e_new_runs) -> dict:
    """One comparison at one grid point from the per-seed branch errors E [N] of the base
    and the new controller (lists of six, seed-paired): mean over branches and branch 6."""
    base = np.asarray(e_base_runs, dtype=float)
    new = np.asarray(e_new_runs, dtype=float)
    out = {"E_base_N": base.mean(axis=0).tolist(), "E_new_N": new.mean(axis=0).tolist(),
           "E_base_per_seed_N": base.tolist(), "E_new_per_seed_N": new.tolist()}
    for name, b, n in (("mean_branches", base.mean(axis=1), new.mean(axis=1)),
                       ("branch6", base[:, REDUNDANT_BRANCH], new[:, REDUNDANT_BRANCH])):
        d = paired_difference(n, b)
        mb = float(np.mean(b))
        rel = -d["mean"] / mb
        out[name] = {"base_N": mb, "new_N": float(np.mean(n)), "difference_N": d,
                     "relative_improvement": rel,
                     "relative_improvement_ci": [-d["ci_high"] / mb, -d["ci_low"] / mb],
                     "winner": "new" if d["mean"] < 0 else ("base" if d["mean"] > 0 else "tie"),
                     "significant": d["significant"]}
    return out


def aggregate(specs: list[RunSpec], results: list[dict], points) -> dict:
    """{table: {point key: comparison}} from the runs; a point where a run faulted has
    ``not_compared`` naming the faults instead of numbers."""
    runs = {(s.point, s.position_controller, s.force_controller, s.seed): r for s, r in zip(specs, results)}
    seeds = sorted({s.seed for s in specs})
    out = {}
    for table, pos, base, new in compare.TABLES:
        out[table] = {}
        for point in points:
            cells = {force: [runs[(point, pos, force, s)] for s in seeds] for force in (base, new)}
            faults = [f"{force} seed {s}: {compare.fault_text(c['fault'])}" for force in (base, new)
                      for s, c in zip(seeds, cells[force]) if c.get("fault")]
            head = {"point": list(point), "position_controller": pos, "base": base, "new": new, "seeds": seeds}
            if faults:
                out[table][point_key(point)] = dict(head, not_compared=faults)
                continue
            c = compare_paired([x["E_N"] for x in cells[base]], [x["E_N"] for x in cells[new]])
            c["verdict"] = compare.verdict(base, new, c["E_base_N"], c["E_new_N"])
            out[table][point_key(point)] = dict(head, **c)
    return out


# -- figure --------------------------------------------------------------------------------
def heat_map(path: Path, table: str, cells: dict, grid: dict) -> Path:
    """One panel per friction scale: rows delay, columns bandwidth, colour = relative
    improvement of the new controller [%], annotated with it, its CI and * if significant."""
    _, pos, base, new = next(t for t in compare.TABLES if t[0] == table)
    scales, delays, bws = grid["friction_scales"], grid["delays"], grid["bandwidths_hz"]
    vals = [c["mean_branches"]["relative_improvement"] * 100 for c in cells.values() if "not_compared" not in c]
    lim = max([1.0] + [abs(v) for v in vals])
    norm = TwoSlopeNorm(vmin=-lim, vcenter=0.0, vmax=lim)
    fig, axes = plt.subplots(1, len(scales), figsize=(3.6 * len(scales) + 1.2, 0.9 * len(delays) + 1.8),
                             squeeze=False)
    image = None
    for ax, scale in zip(axes[0], scales):
        grid_vals = np.full((len(delays), len(bws)), np.nan)
        for i, d in enumerate(delays):
            for j, b in enumerate(bws):
                c = cells[point_key((float(scale), int(d), float(b)))]
                if "not_compared" in c:
                    ax.text(j, i, "fault", ha="center", va="center", fontsize=8)
                    continue
                m = c["mean_branches"]
                grid_vals[i, j] = m["relative_improvement"] * 100
                lo, hi = (x * 100 for x in m["relative_improvement_ci"])
                ax.text(j, i, f"{grid_vals[i, j]:+.1f}%{' *' if m['significant'] else ''}\n[{lo:+.1f}, {hi:+.1f}]",
                        ha="center", va="center", fontsize=7)
        image = ax.imshow(grid_vals, cmap="RdBu", norm=norm, aspect="auto")
        ax.set_xticks(range(len(bws)), ["ideal" if b == 0 else f"{b:g} Hz" for b in bws])
        ax.set_yticks(range(len(delays)), [str(d) for d in delays])
        ax.set_xlabel("load-cell bandwidth")
        ax.set_ylabel("link delay [periods]")
        ax.set_title(f"friction x{scale:g}")
    fig.colorbar(image, ax=axes[0].tolist(), label=f"improvement of {new} over {base} [%]")
    fig.suptitle(f"{'Table III' if table == 'table_iii' else 'Table IV'}: {pos} positions, {new} vs {base}, "
                 f"mean E over branches 1-6 (95 % CI; * CI excludes 0)", fontsize=9)
    return figures.save(fig, path, bbox_inches="tight")


# -- options -------------------------------------------------------------------------------
def parse_list(option: str, text, kind, allowed: str) -> list:
    """A comma-separated option value (or a sequence of numbers) as a list of numbers; bad
    text names the option."""
    items = [t.strip() for t in str(text).split(",")] if isinstance(text, str) else list(text)
    out = []
    for item in items:
        try:
            value = kind(item)
        except ValueError:
            raise InputError(option, text, allowed) from None
        out.append(value)
    if not items or len(set(out)) != len(out):
        raise InputError(option, text, allowed + ", each value once")
    return out


def check_grid(friction_scales, delays, bandwidths, duration_s: float | None) -> dict:
    """The grid's values, checked before anything runs (naming the option, the value and
    what is allowed); every point's scenario is then loaded and validated."""
    base = load_robot_scenario(SCENARIO)
    run_s = base.duration_s if duration_s is None else min(duration_s, base.duration_s)
    n_steps = int(math.floor(run_s * base.control_rate_hz + 1e-9)) + 1
    scale_allowed = f"comma-separated finite numbers in [0, {MAX_FRICTION_SCALE:g}] (factors on the shipped friction)"
    scales = parse_list("--friction-scales", friction_scales, float, scale_allowed)
    for s in scales:
        if not (math.isfinite(s) and 0.0 <= s <= MAX_FRICTION_SCALE):
            raise InputError("--friction-scales", s, scale_allowed)
    delay_allowed = (f"comma-separated whole numbers of control periods, >= 0 and fewer than the run's "
                     f"{n_steps} ({run_s:g} s at {base.control_rate_hz:g} Hz)")
    delay_values = parse_list("--delays", delays, float, delay_allowed)
    for d in delay_values:
        if not (math.isfinite(d) and d == int(d) and 0 <= d < n_steps):
            raise InputError("--delays", d, delay_allowed)
    bw_allowed = "comma-separated finite numbers >= 0 [Hz] (0: an ideal load cell)"
    bws = parse_list("--bandwidths", bandwidths, float, bw_allowed)
    for b in bws:
        if not (math.isfinite(b) and b >= 0.0):
            raise InputError("--bandwidths", b, bw_allowed)
        try:
            LoadCellParams(bandwidth_hz=b)
        except InputError as exc:
            raise InputError("--bandwidths", b, exc.allowed) from None
    grid = {"friction_scales": scales, "delays": [int(d) for d in delay_values], "bandwidths_hz": bws}
    for point in grid_points(scales, grid["delays"], bws):
        # the scenario loader's parsers of these sections, before anything runs (the trajectory's
        # checks are the shipped scenario's, passed above)
        data, path = plant_scenario_data(SCENARIO, point, 1)
        plant_config_from_scenario(data, str(path), duration_s=base.duration_s)
        link_params(data["link"], str(path), base.control_rate_hz, n_steps)
    return grid


def run_sensitivity(friction_scales="0,1,2", delays="0,1,3", bandwidths="0,200,50", seeds: int = DEFAULT_SEEDS,
                    jobs: int = 1, quick: bool = False, retune: bool = False, retune_budget: int = 200,
                    out=None, command: str = "pusupu sensitivity", scheduler: str | None = None,
                    progress: bool = False) -> tuple[Path, dict]:
    """Run the study (``pusupu sensitivity``); write sensitivity.json, the heat maps and
    report.md; return (folder, result).

    ``friction_scales``, ``delays`` [control periods], ``bandwidths`` [Hz]: the grid, each a
    sequence of numbers or comma-separated text (``"0,1,2"``); ``seeds``: paired noise seeds
    per controller and point (2 .. :data:`MAX_SEEDS`); ``jobs`` / ``scheduler``: where the
    runs go (:func:`pusupu_experiments.cluster.run_jobs`); ``quick``: the first
    :data:`QUICK_DURATION_S` of the circle; ``retune``: also re-tune at the corner plants
    with ``retune_budget`` candidates per controller; ``out``: a new or empty folder;
    ``command``: the command line the report names; ``progress``: a progress bar per phase
    on stderr. Bad input raises InputError before
    anything is written. ``result["runs"]`` holds every run (a run's ``fault`` when it
    faulted)."""
    if isinstance(seeds, bool) or not isinstance(seeds, int) or not 2 <= seeds <= MAX_SEEDS:
        raise InputError("--seeds", seeds, f"a whole number in 2 .. {MAX_SEEDS} (a confidence interval needs 2)")
    cluster.check_workers("--jobs", jobs)
    if isinstance(retune_budget, bool) or not isinstance(retune_budget, int) or retune_budget < 2:
        raise InputError("--retune-budget", retune_budget, "a whole number >= 2 (candidates per controller)")
    duration = QUICK_DURATION_S if quick else None
    grid = check_grid(friction_scales, delays, bandwidths, duration)
    if scheduler is not None:
        cluster.check_scheduler(scheduler)        # refused before the folder is made
    points = grid_points(grid["friction_scales"], grid["delays"], grid["bandwidths_hz"])
    run_dir = new_run_dir("sensitivity" + ("-quick" if quick else ""), out)
    t0 = time.perf_counter()
    specs = run_specs(points, seeds, duration)
    results = execute(specs, jobs, scheduler, "grid", progress)
    tables = aggregate(specs, results, points)
    durations = [r["duration_s"] for r in results if "duration_s" in r]
    result = {"command": command, "scenario": SCENARIO, "quick": quick, "seeds": seeds, "jobs": jobs,
              "noise_std_N": NOISE_STD_N, "grid": grid, "duration_s": durations[0] if durations else 0.0,
              "n_runs": len(specs), "tables": tables,
              "runs": [dict(point=list(s.point), seed=s.seed, position_controller=s.position_controller,
                            force_controller=s.force_controller, gains=s.gains_label, **r)
                       for s, r in zip(specs, results)]}
    result["force_controller_parameters"] = {name: controller_parameters(name) for name in FORCE_CONTROLLERS}
    result["tuning_procedure_budget"] = tuning.DEFAULT_BUDGET
    result["grid_wall_time_s"] = result["wall_time_s"] = time.perf_counter() - t0
    result["figures"] = {table: heat_map(run_dir / f"heatmap_{table}.png", table, tables[table], grid).name
                         for table, *_ in compare.TABLES}
    write_summary(run_dir, result, "sensitivity.json")     # the grid's numbers kept before the long part
    write_report(run_dir, result)
    if retune:
        result["retune"] = retune_study(run_dir, grid, seeds, jobs, scheduler, retune_budget, duration, quick, tables,
                                       progress)
        result["n_runs"] += len(result["retune"]["runs"])
        result["wall_time_s"] = time.perf_counter() - t0
        write_summary(run_dir, result, "sensitivity.json")
        write_report(run_dir, result)
    return run_dir, result


def retune_study(run_dir: Path, grid: dict, seeds: int, jobs: int, scheduler: str | None, budget: int, duration,
                 quick: bool, shipped_tables: dict, progress: bool = False) -> dict:
    """Re-tune the three force controllers at the corner plants and the shipped plant (when
    on the grid), then run both tables there with the re-tuned gains."""
    t0 = time.perf_counter()
    points = corner_points(grid["friction_scales"], grid["delays"], grid["bandwidths_hz"])
    on_grid = set(grid_points(grid["friction_scales"], grid["delays"], grid["bandwidths_hz"]))
    if SHIPPED_POINT in on_grid and SHIPPED_POINT not in points:
        points.append(SHIPPED_POINT)
    n_explore = tuning.DEFAULT_EXPLORE if budget > 2 * tuning.DEFAULT_EXPLORE else budget // 2
    folder = run_dir / "retune"
    folder.mkdir()
    tune_specs = []
    for point in points:
        data, _ = plant_scenario_data(tuning.TUNING_SCENARIO, point)
        data["description"] = f"{data['description'].strip()} Plant of grid point {point_key(point)}."
        path = folder / f"{tuning.TUNING_SCENARIO}-{point_key(point)}.yaml"
        write_text(path, yaml.safe_dump(data, sort_keys=False))
        for force in FORCE_CONTROLLERS:
            tune_specs.append(TuneSpec(point, force, str(path), budget, n_explore,
                                       QUICK_TUNING_DURATION_S if quick else None))
    tuned = execute(tune_specs, jobs, scheduler, "retune", progress)
    gains = {}
    tunings: dict = {}
    for spec, res in zip(tune_specs, tuned):
        gains.setdefault(spec.point, {})[spec.force_controller] = res["best_gains"]
        tunings.setdefault(point_key(spec.point), {})[spec.force_controller] = res
    specs = run_specs(points, seeds, duration, gains)
    results = execute(specs, jobs, scheduler, "retuned runs", progress)
    tables = aggregate(specs, results, points)
    return {"points": [list(p) for p in points], "budget": budget, "n_explore": n_explore,
            "procedure_budget": tuning.DEFAULT_BUDGET, "tunings": tunings, "tables": tables,
            "shipped_tables": {t: {point_key(p): shipped_tables[t][point_key(p)] for p in points}
                               for t in shipped_tables},
            "runs": [dict(point=list(s.point), seed=s.seed, position_controller=s.position_controller,
                          force_controller=s.force_controller, gains=s.gains_label, **r)
                     for s, r in zip(specs, results)],
            "wall_time_s": time.perf_counter() - t0}


def faulted_runs(result: dict) -> list[dict]:
    """The runs of a :func:`run_sensitivity` result that faulted (the grid's and the re-tuning's)."""
    return [r for r in result["runs"] + result.get("retune", {}).get("runs", []) if r.get("fault")]
