#!/usr/bin/env python3
"""Benchmark of the in-process engine (issue 3 item 8); prints figures, asserts nothing.

* the plant's cost per 1 kHz control period (measure + step with its sub-steps), as
  shipped (friction, load-cell filter and link on) and with those phenomena off, in
  the same process, so their cost is a ratio on the same machine load;
* each controller's cost per tick (three_loop, imc for 5 axes; pi, fuzzy_pid, fofpid);
* the real-time factor of the full robot (planner table + pmac + dsp + plant) on the
  Dou circle, in one process on one core (this script is single-threaded), by the wall
  clock and by this thread's CPU time.

Run: ./with-venv python bench/bench_engine.py [--repeats 5]
Medians over repeats; the machine is shared, so compare ratios, not absolutes.
"""

from __future__ import annotations

import argparse
import dataclasses
import os
import time

import numpy as np

os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

from pusupu_sim.engine import build_components, plan_scenario, run_in_process  # noqa: E402
from pusupu_scenarios.scenario import load_robot_scenario  # noqa: E402
from pusupu_force_ctrl import make_force_controller  # noqa: E402
from pusupu_force_ctrl.role import LinkParams  # noqa: E402
from pusupu_position_ctrl import make_position_controller  # noqa: E402


def percentiles_us(samples) -> str:
    a = np.asarray(samples) * 1e6
    return f"median {np.median(a):7.1f} us   p99 {np.percentile(a, 99):7.1f} us"


def without_phenomena(scenario):
    """The scenario with friction off, an ideal load cell and no PMAC -> DSP link."""
    plant = scenario.plant_config
    return scenario.with_changes(
        plant_config=dataclasses.replace(plant, friction=dataclasses.replace(plant.friction, enabled=False),
                                         load_cell=dataclasses.replace(plant.load_cell, bandwidth_hz=0.0)),
        link=LinkParams())


def bench_plant(scenario, ticks: int, label: str = "") -> None:
    table, pmac, dsp, plant = build_components(scenario, "imc", "fofpid")
    pc = time.perf_counter
    measure, step = [], []
    for k in range(ticks):
        t0 = pc()
        m = plant.measure()
        t1 = pc()
        u = pmac.step(table.slider_position_m[k, :5], m.encoder_position_m[:5]).speed_rad_s
        tq = dsp.step(float(table.branch_force_N[k, 5]), m.load_cell_N)
        t2 = pc()
        plant.step(u, tq)
        t3 = pc()
        measure.append(t1 - t0)
        step.append(t3 - t2)
    total = np.asarray(measure) + np.asarray(step)
    print(f"plant, {plant.n_substeps} sub-steps per period{label}:")
    print(f"  measure            {percentiles_us(measure)}")
    print(f"  step               {percentiles_us(step)}")
    print(f"  measure + step     {percentiles_us(total)}")


def bench_controllers(ticks: int) -> None:
    rng = np.random.default_rng(0)
    print("controllers per tick (random inputs):")
    for name in ("three_loop", "imc"):
        c = make_position_controller(name, 0.001, n_axes=5)
        refs = rng.normal(0, 1e-3, (ticks, 5))
        meas = refs + rng.normal(0, 1e-4, (ticks, 5))
        times = []
        for k in range(ticks):
            t0 = time.perf_counter()
            c.step(refs[k], meas[k])
            times.append(time.perf_counter() - t0)
        print(f"  {name:10s} (5 axes) {percentiles_us(times)}")
    for name in ("pi", "fuzzy_pid", "fofpid"):
        c = make_force_controller(name, 0.001)
        refs = 200 + rng.normal(0, 50, ticks)
        meas = refs + rng.normal(0, 5, ticks)
        times = []
        for k in range(ticks):
            t0 = time.perf_counter()
            c.step(float(refs[k]), float(meas[k]))
            times.append(time.perf_counter() - t0)
        print(f"  {name:10s} (axis 6) {percentiles_us(times)}")


def bench_rtf(scenario, repeats: int) -> None:
    """Real-time factor = simulated time / the loop's wall time (RunRecord.wall_time_s), and
    / this thread's CPU time of the run (time.thread_time, the setpoint table planned
    beforehand): on a loaded machine the wall clock counts the time other processes hold
    the core, the CPU time does not."""
    table = plan_scenario(scenario)
    rtfs, cpu_rtfs = [], []
    for _ in range(repeats):
        cpu0 = time.thread_time()
        rec = run_in_process(scenario, "imc", "fofpid", table=table)
        cpu_s = time.thread_time() - cpu0
        rtfs.append(float(rec.t_s[-1]) / rec.wall_time_s)
        cpu_rtfs.append(float(rec.t_s[-1]) / cpu_s)
    print(f"full robot, Dou circle, imc + fofpid, 1 kHz, goal >= 30:\n"
          f"  real-time factor (wall clock) median {np.median(rtfs):5.1f} (runs: {', '.join(f'{r:.1f}' for r in rtfs)})\n"
          f"  real-time factor (CPU time)   median {np.median(cpu_rtfs):5.1f} "
          f"(runs: {', '.join(f'{r:.1f}' for r in cpu_rtfs)})")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--ticks", type=int, default=3000)
    args = ap.parse_args()
    scenario = load_robot_scenario("dou_circle")
    run_in_process(scenario.with_changes(settle_s=0.0), "imc", "fofpid")  # warm caches (numba, fuzzy grid)
    bench_plant(scenario, args.ticks, " (shipped: friction, load-cell filter, link)")
    bench_plant(without_phenomena(scenario), args.ticks, " (those off)")
    bench_controllers(args.ticks)
    bench_rtf(scenario, args.repeats)


if __name__ == "__main__":
    main()
