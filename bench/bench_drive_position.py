"""Cost of the drive bank and the position controllers per 1 ms control period.

Usage: ./with-venv python bench/bench_drive_position.py [--substeps 4] [--periods 5000]

Prints median and 99th percentile [us] of:
  * the 6-axis DriveBank (5 speed-mode, 1 torque-mode) advanced over one control period
    (``--substeps`` DriveBank.step calls of dt/substeps each), and one sub-step alone;
  * each position controller's step() for 5 axes.
Single thread, time.perf_counter_ns around each call; inputs vary so nothing is cached.
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from pusupu_plant_sim.drive import make_drive_bank
from pusupu_position_ctrl import CONTROLLERS, make_position_controller


def stats(ns: np.ndarray) -> str:
    us = ns / 1e3
    return f"median {np.median(us):8.2f} us   p99 {np.percentile(us, 99):8.2f} us"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--substeps", type=int, default=4, help="drive sub-steps per 1 ms period")
    ap.add_argument("--periods", type=int, default=5000)
    a = ap.parse_args()
    dt = 1.0e-3
    rng = np.random.default_rng(0)
    bank = make_drive_bank(dt / a.substeps)
    cmds = rng.normal(0.0, 5.0, (a.periods, 6))
    loads = rng.normal(0.0, 0.2, (a.periods, 6))
    per_period = np.empty(a.periods)
    per_sub = []
    for k in range(a.periods):
        c, l_ = cmds[k], loads[k]
        t0 = time.perf_counter_ns()
        for _ in range(a.substeps):
            bank.step(c, l_)
        per_period[k] = time.perf_counter_ns() - t0
    for k in range(a.periods):
        t0 = time.perf_counter_ns()
        bank.step(cmds[k], loads[k])
        per_sub.append(time.perf_counter_ns() - t0)
    print(f"DriveBank, 6 axes, {a.substeps} sub-steps per 1 ms period: {stats(per_period)}")
    print(f"DriveBank, 6 axes, one sub-step:                   {stats(np.array(per_sub))}")
    refs = rng.normal(0.0, 1e-3, (a.periods, 5))
    meas = refs + rng.normal(0.0, 1e-5, (a.periods, 5))
    for name in CONTROLLERS:
        ctl = make_position_controller(name, dt, n_axes=5)
        ts = np.empty(a.periods)
        for k in range(a.periods):
            t0 = time.perf_counter_ns()
            ctl.step(refs[k], meas[k])
            ts[k] = time.perf_counter_ns() - t0
        print(f"position controller {name:10s} (5 axes), per tick:     {stats(ts)}")


if __name__ == "__main__":
    main()
