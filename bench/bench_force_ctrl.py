"""Cost per control tick of each branch-6 force controller (issue 4 item 7).

Runs every controller from the shipped YAML for ``--ticks`` ticks (default
60000: one minute of control at 1 kHz) on random inputs (a reference around
300 N with a slow sine plus white load-cell noise), times each ``step()`` call
with ``time.perf_counter_ns`` (the timer's own cost, ~0.1 us, is included) and
prints median, 99th and 99.9th percentile and maximum in microseconds (on a
shared machine the maximum is OS preemption, not the controller). Goal: FOFPID p99 < 50 us;
the fuzzy-PID (the same fuzzy surface, without the fractional filters) is reported against it too.

    ./with-venv python bench/bench_force_ctrl.py [--ticks N] [--dt-s 0.001] [--check]
"""

from __future__ import annotations

import argparse
import sys
import time

import numpy as np

from pusupu_force_ctrl.factory import make_force_controller

GOAL_P99_US = 50.0

CASES = [
    ("pi", {}),
    ("fuzzy_pid", {}),
    ("fofpid", {}),                                   # improved Oustaloup (default)
    ("fofpid", {"method": "oustaloup"}),
    ("fofpid", {"method": "grunwald_letnikov"}),      # reference, memory from YAML
]


def bench(name: str, overrides: dict, ticks: int, dt_s: float, seed: int = 0) -> np.ndarray:
    ctrl = make_force_controller(name, dt_s, overrides)
    rng = np.random.default_rng(seed)
    t = np.arange(ticks) * dt_s
    ref = (300.0 + 100.0 * np.sin(2 * np.pi * 0.5 * t)).tolist()
    meas = (np.array(ref) + 20.0 * rng.standard_normal(ticks)).tolist()
    for k in range(min(2000, ticks)):       # warm-up
        ctrl.step(ref[k], meas[k])
    ctrl.reset()
    out = np.empty(ticks, dtype=np.int64)
    clock = time.perf_counter_ns
    step = ctrl.step
    for k in range(ticks):
        t0 = clock()
        step(ref[k], meas[k])
        out[k] = clock() - t0
    return out / 1000.0


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--ticks", type=int, default=60000)
    ap.add_argument("--dt-s", type=float, default=1e-3)
    ap.add_argument("--check", action="store_true", help=f"exit 1 if FOFPID p99 >= {GOAL_P99_US} us")
    args = ap.parse_args(argv)
    print(f"force controller cost per tick, {args.ticks} ticks, dt = {args.dt_s * 1e3:g} ms, "
          f"Python {sys.version.split()[0]}")
    print(f"{'controller':<34} {'median us':>10} {'p99 us':>10} {'p99.9 us':>10} {'max us':>10}")
    worst = fuzzy_p99 = 0.0
    for name, over in CASES:
        us = bench(name, over, args.ticks, args.dt_s)
        label = name + (f" ({over['method']})" if over else "")
        med, p99, p999, mx = np.median(us), np.percentile(us, 99), np.percentile(us, 99.9), us.max()
        print(f"{label:<34} {med:>10.2f} {p99:>10.2f} {p999:>10.2f} {mx:>10.1f}")
        if name == "fofpid" and not over:
            worst = p99
        if name == "fuzzy_pid":
            fuzzy_p99 = p99
    ok = worst < GOAL_P99_US
    print(f"goal: FOFPID (improved Oustaloup) p99 < {GOAL_P99_US:g} us: {'met' if ok else 'NOT met'} ({worst:.2f} us); "
          f"fuzzy-PID p99 {fuzzy_p99:.2f} us")
    return 0 if (ok or not args.check) else 1


if __name__ == "__main__":
    sys.exit(main())
