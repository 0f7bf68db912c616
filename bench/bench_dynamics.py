"""Benchmark (not a test): inverse dynamics + force distribution throughput and single-pose cost.

    ./with-venv python bench/bench_dynamics.py [--batch 10000] [--repeats 7]

Prints medians over repeats: samples/s for a batch of random reachable states
(F', G and the non-redundant, WLS and minimax distributions, condition numbers
included) and microseconds per call for one pose (what a 1 kHz planner pays per tick).
Goals (issue 2): >= 100,000 samples/s batched, <= 100 us per single pose.
"""

from __future__ import annotations

import argparse
import statistics
import time

import numpy as np

from pusupu_common.validation import InputError
from pusupu_dynamics.geometry import Geometry
from pusupu_dynamics.inverse_dynamics import inverse_dynamics
from pusupu_dynamics.kinematics import inverse_kinematics


def states(geom, n, seed=0):
    rng = np.random.default_rng(seed)
    q = np.column_stack([rng.uniform(-0.08, 0.08, (n, 2)), geom.home_height_m + rng.uniform(-0.04, 0.04, n),
                         rng.uniform(-0.08, 0.08, (n, 3))])
    ok = np.ones(n, bool)
    for i in range(0, n, 1000):
        try:
            inverse_kinematics(geom, q[i:i + 1000])
        except InputError:
            ok[i:i + 1000] = False   # coarse: drop a chunk that has an unreachable pose
    q = q[ok]
    qd = rng.uniform(-0.3, 0.3, q.shape)
    qdd = rng.uniform(-3.0, 3.0, q.shape)
    return q, qd, qdd


def median_time(fn, repeats, inner=1):
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        for _ in range(inner):
            fn()
        times.append((time.perf_counter() - t0) / inner)
    return statistics.median(times)


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--batch", type=int, default=10000)
    p.add_argument("--repeats", type=int, default=7)
    args = p.parse_args(argv)
    geom = Geometry.default()
    q, qd, qdd = states(geom, args.batch)
    n = q.shape[0]
    inverse_dynamics(geom, q, qd, qdd)   # warm-up
    tb = median_time(lambda: inverse_dynamics(geom, q, qd, qdd), args.repeats)
    print(f"batched: {n} samples in {tb * 1e3:.1f} ms -> {n / tb:,.0f} samples/s (goal >= 100,000)")
    q1, qd1, qdd1 = q[0], qd[0], qdd[0]
    ts = median_time(lambda: inverse_dynamics(geom, q1, qd1, qdd1), args.repeats, inner=200)
    print(f"single pose (all three distributions): {ts * 1e6:.0f} us per call (goal <= 100)")
    ts1 = median_time(lambda: inverse_dynamics(geom, q1, qd1, qdd1, methods=("wls",)), args.repeats, inner=200)
    print(f"single pose (WLS only): {ts1 * 1e6:.0f} us per call")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
