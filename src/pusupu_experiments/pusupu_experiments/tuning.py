"""The one automatic tuning procedure for every branch-6 force controller (issue 4 item 4).

Wen et al. give no force-controller gains, so PI, fuzzy-PID and FOFPID are all
tuned here by the same procedure, budget and bounds on control effort, on a
trajectory that is not the evaluation one (``tuning_waypoints``, not the Dou
circle). ``python -m pusupu_experiments.tuning`` reproduces the gains shipped in
``pusupu_force_ctrl/config/force_controllers.yaml``.

**Plant and position control.** The whole robot in process
(:func:`pusupu_sim.engine.run_in_process`), axes 1-5 under the 2-DOF IMC
with the paper's lambda1 = 0.008, lambda2 = 0.023 (the paper's final
structure, section IV.B). One set of gains per force controller is tuned and
then used with both position controllers (as the paper uses one controller
per method in Tables III and IV); the position controllers are never tuned.

**Objective** (newtons; smaller is better), for a candidate gain vector: two
plant runs on the tuning trajectory, one with a noise-free load cell and one
with ``TUNING_NOISE_STD_N`` = 5 N (1 sigma) Gaussian load-cell noise (the level
of the noisy evaluation, as Wen evaluates each controller with and without
noise; the trajectory, hence the noise relative to the motion, differs from the
evaluation's), and::

    J = (J_clean + J_noisy) / 2,  J_run = E6 + W_RATE * R
    E6 = mean_k |F6_k - F6ref_k|                        (Wen eq. 31's E, branch 6,
                                                         true force, not the reading)
    R  = mean_k |tau_k - tau_{k-1}| * 2 pi / lead_m     (torque-command increments,
                                                         as the static screw force)

Why both runs: a first tuning on the noise-free run alone drove all three
controllers to high gains (E6 < 1.1 N on the tuning run); on the noisy Dou
circle the fuzzy-PID, whose ec is the unfiltered difference of the error, then
amplified the noise into E6 = 160 N (three-loop) and 1201 N (IMC), while PI and
FOFPID stayed near 4.7 N. Noise sensitivity belongs in the objective.

``R`` is the chattering penalty: a smooth command that follows the setpoint
costs well under 1 N, a command that jumps by 0.1 N m every tick costs 63 N.
With ``W_RATE = 1``, one newton of command jitter counts as much as one newton
of force error, so no controller wins by chattering. A run that raises (plant
or controller refuses a state) or returns non-finite signals costs
``FAILED_COST``. The control effort is bounded identically for all by the
common ``torque_limit_Nm`` of the YAML (the same saturation and clamping
anti-windup in :class:`pusupu_force_ctrl.base.ForceController`); it is not tuned.

**Parameters** (each in log10 space between documented bounds, see
``PARAMETERS``): PI: ``kp_Nm_per_N``, ``ki_Nm_per_Ns``. Fuzzy-PID and FOFPID:
``k_e_per_N``, ``k_ec``, ``k_p``, ``k_i``, with ``k_u_Nm`` fixed at
``K_U_NM`` (it only scales k_p and k_i, so tuning it as well would add a
direction along which the cost is flat), FOFPID's orders fixed at the paper's
lambda = 0.1, mu = 0.75, the Oustaloup structure and the unfiltered ec as in
the YAML.

**Optimiser** (the same for every controller, deterministic for a given seed):
the parameters are mapped to the unit cube u in [0, 1]^d (u = 0 is the lower
bound, 1 the upper, linear in log10). Evaluation 1 is the centre u = 0.5 (the
*start point*); then ``n_explore`` points of a scrambled Sobol sequence
(``scipy.stats.qmc.Sobol``, seed ``seed``); then bounded Nelder-Mead
(``scipy.optimize.minimize``) from the best point so far, initial simplex edge
0.1, until the number of evaluated candidates reaches ``budget`` (each costs
two plant runs; cached repeats cost nothing).

**Where it runs**: each controller's tuning is one task of
:func:`pusupu_experiments.cluster.run_jobs` (its candidates depend on each other, the
controllers do not): ``--jobs N`` local Dask worker processes (default 1; 0: serially
here) or ``--scheduler ADDRESS``, an existing Dask cluster; the result is the same.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from scipy.optimize import minimize
from scipy.stats import qmc

from pusupu_common.cli_help import help_texts
from pusupu_common.runs import new_run_dir, write_summary
from pusupu_common.validation import InputError, integer, one_of
from pusupu_common.contract import REDUNDANT_BRANCH
from pusupu_force_ctrl.factory import controller_parameters
from pusupu_scenarios.scenario import load_robot_scenario
from pusupu_sim.engine import plan_scenario, run_in_process

from pusupu_experiments import cluster

TUNING_SCENARIO = "tuning_waypoints"
TUNING_NOISE_STD_N = 5.0   # load-cell noise of the second tuning run, 1 sigma [N]
POSITION_CONTROLLER = "imc"
W_RATE = 1.0            # weight of the command-increment penalty R in J [-]
FAILED_COST = 1.0e6     # J of a run that fails [N]
K_U_NM = 1.0            # fixed K_u of both fuzzy controllers [N m]
DEFAULT_BUDGET = 200    # candidates per controller (400 plant runs)
DEFAULT_EXPLORE = 32    # Sobol points after the start point (a power of 2: balanced Sobol set)
DEFAULT_SEED = 1
NM_INITIAL_STEP = 0.1   # Nelder-Mead initial simplex edge in unit-cube coordinates

# name -> [(YAML key, lower bound, upper bound)], bounds in the key's unit, searched in log10.
_FUZZY_BOUNDS = [
    ("k_e_per_N", 1.0e-4, 1.0e-1),   # universe edge at 10 N .. 10 kN of error
    ("k_ec", 1.0e-7, 1.0e-2),        # [s/N] (fofpid: [s^mu/N])
    ("k_p", 1.0e-3, 1.0e1),          # [-]
    ("k_i", 1.0e-2, 1.0e3),          # [1/s] (fofpid: [1/s^lambda])
]
PARAMETERS: dict[str, list[tuple[str, float, float]]] = {
    # The PI's bounds cover the small-signal P and I gains the fuzzy controllers can reach within
    # theirs (about K_u (k_p k_e + k_i k_ec) and K_u k_i k_e, up to ~10 N m/N), so the base is not
    # handicapped by a narrower box: a first run with kp <= 3e-3 ended on that bound.
    "pi": [
        ("kp_Nm_per_N", 1.0e-6, 1.0e0),    # [N m / N]; loop gain 2 pi kp / lead: 6e-4 .. 628
        ("ki_Nm_per_Ns", 1.0e-5, 1.0e2),   # [N m / (N s)]
    ],
    "fuzzy_pid": _FUZZY_BOUNDS,
    "fofpid": _FUZZY_BOUNDS,
}
#: values held fixed during tuning (passed as overrides with every candidate)
FIXED: dict[str, dict] = {"pi": {}, "fuzzy_pid": {"k_u_Nm": K_U_NM}, "fofpid": {"k_u_Nm": K_U_NM}}


def gains_from_unit(controller: str, u) -> dict:
    """Unit-cube coordinates -> YAML overrides (log10 interpolation between the bounds)."""
    one_of("force controller", controller, PARAMETERS, "tuning")
    u = np.clip(np.asarray(u, dtype=float), 0.0, 1.0)
    out = dict(FIXED[controller])
    for ui, (key, lo, hi) in zip(u, PARAMETERS[controller]):
        out[key] = float(10.0 ** (math.log10(lo) + ui * (math.log10(hi) - math.log10(lo))))
    return out


def unit_from_gains(controller: str, gains: dict) -> np.ndarray:
    """The inverse of :func:`gains_from_unit`: a controller's gains (YAML keys) as unit-cube
    coordinates of the search box (log10, 0 = lower bound)."""
    return np.array([(math.log10(gains[key]) - math.log10(lo)) / (math.log10(hi) - math.log10(lo))
                     for key, lo, hi in PARAMETERS[controller]])


def shipped_gains_cost(controller: str, scenario: str, duration_s: float | None = None) -> dict:
    """The tuning objective J (E6, R; :class:`Objective`) of the shipped
    gains on ``scenario``, the yardstick of a re-tuning there (a re-tuning that ends above it
    did not find better gains than the shipped ones)."""
    u = unit_from_gains(controller, controller_parameters(controller))
    objective = Objective(controller, scenario, duration_s)
    objective(u)
    last = objective.log[-1]
    return {"E6_N": last["E6_N"], "R_N": last["R_N"], "J_N": last["J_N"],
            "inside_search_box": bool(np.all((u >= -1e-9) & (u <= 1.0 + 1e-9)))}


def cost_terms(force6_N, force6_ref_N, torque_Nm, lead_m: float) -> dict:
    """E6, R and J of one run (see the module docstring) [N]."""
    f = np.asarray(force6_N, dtype=float)
    ref = np.asarray(force6_ref_N, dtype=float)
    tau = np.asarray(torque_Nm, dtype=float)
    if not (np.all(np.isfinite(f)) and np.all(np.isfinite(tau))) or f.size < 2:
        return {"E6_N": None, "R_N": None, "J_N": FAILED_COST, "failed": True}
    e6 = float(np.mean(np.abs(f - ref)))
    r = float(np.mean(np.abs(np.diff(tau)))) * 2.0 * math.pi / lead_m
    return {"E6_N": e6, "R_N": r, "J_N": e6 + W_RATE * r, "failed": False}


@dataclass
class Objective:
    """J(u) of one controller on the tuning scenario; counts and logs evaluations
    (one evaluation = the clean and the noisy plant run of one candidate)."""

    controller: str
    scenario_name: str = TUNING_SCENARIO
    duration_s: float | None = None
    position_controller: str = POSITION_CONTROLLER
    noise_std_N: float = TUNING_NOISE_STD_N
    log: list = field(default_factory=list)

    def __post_init__(self):
        self.scenario = load_robot_scenario(self.scenario_name)
        self.table = plan_scenario(self.scenario)     # every candidate runs on the same plan
        self.lead_m = float(controller_parameters(self.controller)["lead_m"])
        self._cache: dict[tuple, float] = {}

    @property
    def n_runs(self) -> int:
        return len(self.log)

    def __call__(self, u) -> float:
        key = tuple(np.round(np.clip(np.asarray(u, dtype=float), 0.0, 1.0), 12))
        if key in self._cache:
            return self._cache[key]
        gains = gains_from_unit(self.controller, key)
        t0 = time.perf_counter()
        per_run = {}
        for cond, noise in (("clean", None), ("noisy", self.noise_std_N)):
            try:
                rec = run_in_process(self.scenario, self.position_controller, self.controller,
                                     load_cell_noise_std_N=noise, force_controller_overrides=gains,
                                     duration_s=self.duration_s, table=self.table)
                per_run[cond] = cost_terms(rec.branch_force_N[:, REDUNDANT_BRANCH], rec.branch_force_reference_N[:, REDUNDANT_BRANCH],
                                           rec.torque_command_Nm, self.lead_m)
            except (InputError, FloatingPointError, ValueError, ZeroDivisionError, OverflowError) as exc:
                per_run[cond] = {"E6_N": None, "R_N": None, "J_N": FAILED_COST, "failed": True,
                                 "error": f"{type(exc).__name__}: {exc}"}
        terms = {"failed": any(r["failed"] for r in per_run.values())}
        for name in ("E6_N", "R_N"):
            vals = [r[name] for r in per_run.values()]
            terms[name] = None if None in vals else float(np.mean(vals))
        terms["J_N"] = float(np.mean([r["J_N"] for r in per_run.values()]))
        errors = [r["error"] for r in per_run.values() if "error" in r]
        if errors:
            terms["error"] = errors[0]
        terms.update(runs=per_run, u=list(key), gains=gains, wall_s=time.perf_counter() - t0)
        self.log.append(terms)
        self._cache[key] = terms["J_N"]
        return terms["J_N"]


class _BudgetSpent(Exception):
    pass


def tune(controller: str, budget: int = DEFAULT_BUDGET, n_explore: int = DEFAULT_EXPLORE,
         seed: int = DEFAULT_SEED, scenario: str = TUNING_SCENARIO, duration_s: float | None = None,
         progress=None) -> dict:
    """Tune one force controller by the documented procedure; return the result.

    Returns a dict with ``controller``, ``best_gains`` (YAML overrides),
    ``best`` (E6, R, J of the best candidate, averaged over its clean and noisy
    runs, and ``runs`` with each), ``start`` (of the start point), ``n_runs``
    (candidates evaluated) and ``log`` (every candidate in order).
    """
    budget = integer("budget", budget, 2, None, "tuning")
    n_explore = integer("n_explore", n_explore, 0, None, "tuning")
    if n_explore > budget - 1:
        raise InputError("n_explore", n_explore, f"at most budget - 1 = {budget - 1}", "tuning")
    obj = Objective(controller, scenario, duration_s)
    dim = len(PARAMETERS[controller])

    def counted(u):
        if obj.n_runs >= budget and tuple(np.round(np.clip(u, 0, 1), 12)) not in obj._cache:
            raise _BudgetSpent
        n_before = obj.n_runs
        j = obj(u)
        if obj.n_runs == 1 and obj.log[0]["failed"] and "error" in obj.log[0]:
            # the start point's run cannot even be set up: a usage error, not a bad candidate
            raise InputError("tuning set-up", obj.log[0]["error"], "a runnable scenario and controller", "tuning")
        if progress is not None and obj.n_runs > n_before:
            progress(controller, obj.n_runs, budget, obj.log[-1])
        return j

    start = np.full(dim, 0.5)
    counted(start)
    if n_explore:
        sobol = qmc.Sobol(dim, scramble=True, seed=seed)
        for u in sobol.random(n_explore):
            counted(u)
    best_u = np.asarray(min(obj.log, key=lambda t: t["J_N"])["u"])
    if obj.n_runs < budget:
        simplex = [best_u]
        for i in range(dim):
            v = best_u.copy()
            v[i] = v[i] + NM_INITIAL_STEP if v[i] + NM_INITIAL_STEP <= 1.0 else v[i] - NM_INITIAL_STEP
            simplex.append(v)
        try:
            minimize(counted, best_u, method="Nelder-Mead", bounds=[(0.0, 1.0)] * dim,
                     options={"initial_simplex": np.array(simplex), "maxfev": 10 * budget,
                              "xatol": 1e-3, "fatol": 1e-3})
        except _BudgetSpent:
            pass
    best = min(obj.log, key=lambda t: t["J_N"])
    return {
        "controller": controller,
        "scenario": scenario,
        "duration_s": duration_s if duration_s is not None else obj.scenario.duration_s,
        "position_controller": obj.position_controller,
        "budget": budget, "n_explore": n_explore, "seed": seed, "w_rate": W_RATE,
        "bounds": {k: [lo, hi] for k, lo, hi in PARAMETERS[controller]},
        "fixed": FIXED[controller],
        "best_gains": best["gains"],
        "best": {k: best[k] for k in ("E6_N", "R_N", "J_N", "runs")},
        "noise_std_N": obj.noise_std_N,
        "start": {k: obj.log[0][k] for k in ("E6_N", "R_N", "J_N")},
        "n_runs": obj.n_runs,
        "wall_s": float(sum(t["wall_s"] for t in obj.log)),
        "log": obj.log,
    }


def _tune_job(args):
    """One controller's tuning (a top-level function, so a Dask worker can call it)."""
    controller, kwargs = args
    return tune(controller, **kwargs)


def _print_progress(controller, n, budget, terms):
    if terms["failed"]:
        what = "failed: " + terms.get("error", "non-finite signals")
    else:
        what = f"J = {terms['J_N']:.2f} N (E6 {terms['E6_N']:.2f}, R {terms['R_N']:.2f})"
    print(f"[{controller}] run {n}/{budget}: {what}, {terms['wall_s']:.1f} s", file=sys.stderr, flush=True)


def yaml_lines(result: dict) -> list[str]:
    """The tuned values as YAML lines of the controller's section."""
    return [f"  {k}: {v:.4g}" for k, v in result["best_gains"].items()]


def run_tuning(controllers: list[str] | tuple[str, ...] = tuple(PARAMETERS), budget: int = DEFAULT_BUDGET,
               n_explore: int = DEFAULT_EXPLORE, seed: int = DEFAULT_SEED, scenario: str = TUNING_SCENARIO,
               duration_s: float | None = None, jobs: int = 1, scheduler: str | None = None, out=None,
               command: str = "python -m pusupu_experiments.tuning", progress=_print_progress) -> tuple[Path, dict]:
    """Tune ``controllers`` (names of :data:`PARAMETERS`) by the one procedure and write
    ``tuning.json``; return (folder, its data: ``results``, one :func:`tune` result per
    controller, ``wall_time_s``, ``command``). ``budget``, ``n_explore``, ``seed``,
    ``scenario``, ``duration_s``: :func:`tune`'s; ``jobs`` / ``scheduler``: where the
    controllers are tuned (:func:`pusupu_experiments.cluster.run_jobs`); ``out``: a new or
    empty folder; ``progress``: called after each candidate (None: quiet). Bad input
    raises InputError before the folder is made; a failed job ``cluster.JobFailed``."""
    for c in controllers:
        one_of("--controllers", c, list(PARAMETERS))
    cluster.check_workers("--jobs", jobs, "tuning")
    kwargs = dict(budget=budget, n_explore=n_explore, seed=seed, scenario=scenario, duration_s=duration_s,
                  progress=progress)
    load_robot_scenario(scenario)      # a bad scenario is refused before the folder is made
    if scheduler is not None:
        cluster.check_scheduler(scheduler)
    run_dir = new_run_dir("tuning", out)
    t0 = time.perf_counter()
    # the candidates of one controller depend on each other (Nelder-Mead): the controllers
    # are the independent jobs
    results = cluster.run_jobs(_tune_job, [(c, kwargs) for c in controllers], workers=jobs,
                               scheduler=scheduler, desc="controllers tuned", label=lambda job: job[0])
    data = {"command": command, "wall_time_s": time.perf_counter() - t0, "results": results}
    write_summary(run_dir, data, "tuning.json")
    return run_dir, data


def main(argv: list[str] | None = None) -> int:
    """``python -m pusupu_experiments.tuning``: argparse over :func:`run_tuning`, then print."""
    texts = help_texts("""
        Tune the branch-6 force controllers (PI, fuzzy-PID, FOFPID) by the one
        automatic procedure: the same objective, budget and bounds for each, on the
        tuning_waypoints trajectory (not the Dou circle). The defaults reproduce the
        shipped gains. Prints the best gains as YAML lines and writes tuning.json.""",
                       ["python -m pusupu_experiments.tuning",
                        "python -m pusupu_experiments.tuning --controllers fofpid --budget 40",
                        "python -m pusupu_experiments.tuning --jobs 2 --out runs/tuning"],
                       """
        The objective: per candidate, E6 + the command-rate penalty, averaged over a
        noise-free and a 5 N noisy run. Exit status: 0 done, 1 a tuning job failed,
        2 bad input.""")
    p = argparse.ArgumentParser(prog="python -m pusupu_experiments.tuning", **texts)
    p.add_argument("--controllers", nargs="+", default=list(PARAMETERS), choices=list(PARAMETERS),
                   help="the controllers to tune (default: all three)")
    p.add_argument("--budget", type=int, default=DEFAULT_BUDGET,
                   help=f"candidates per controller, 2 plant runs each ({DEFAULT_BUDGET})")
    p.add_argument("--explore", type=int, default=DEFAULT_EXPLORE, help=f"Sobol points ({DEFAULT_EXPLORE})")
    p.add_argument("--seed", type=int, default=DEFAULT_SEED,
                   help=f"seed of the Sobol exploration ({DEFAULT_SEED})")
    p.add_argument("--scenario", default=TUNING_SCENARIO,
                   help=f"the tuning trajectory: a scenario name or YAML path ({TUNING_SCENARIO})")
    p.add_argument("--duration", type=float, default=None, help="run only the first DURATION s of the scenario")
    p.add_argument("--jobs", type=int, default=1,
                   help="local Dask worker processes, one controller each at a time (result unchanged; "
                        "default 1; 0: serially in this process)")
    p.add_argument("--scheduler", default=None, metavar="ADDRESS",
                   help="tune on the workers of this running Dask scheduler (e.g. tcp://127.0.0.1:8786)")
    p.add_argument("--out", default=None, help="new or empty folder for tuning.json (default runs/...-tuning)")
    args = p.parse_args(argv)
    try:
        run_dir, data = run_tuning(args.controllers, args.budget, args.explore, args.seed, args.scenario,
                                   args.duration, args.jobs, args.scheduler, args.out,
                                   "python -m pusupu_experiments.tuning " + " ".join(argv or sys.argv[1:]))
    except InputError as exc:
        print(f"tuning: error: {exc}", file=sys.stderr)
        return 2
    except cluster.JobFailed as exc:
        print(f"tuning: error: {exc}", file=sys.stderr)
        return 1
    results = data["results"]
    for r in results:
        b, s = r["best"], r["start"]
        print(f"{r['controller']}: J {s['J_N']:.2f} -> {b['J_N']:.2f} N (E6 {b['E6_N']:.2f} N, R {b['R_N']:.2f} N) "
              f"in {r['n_runs']} runs")
        print(f"{r['controller']}:")
        print("\n".join(yaml_lines(r)))
    print(f"wall time {data['wall_time_s']:.0f} s; tuning.json in {run_dir}")
    print(json.dumps({r["controller"]: r["best_gains"] for r in results}))
    return 0


if __name__ == "__main__":
    sys.exit(main())
