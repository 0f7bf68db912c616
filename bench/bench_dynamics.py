"""Benchmark (not a test): the mechanism model's cost on the production path (pusupu_dynamics.fast).

    ./with-venv python bench/bench_dynamics.py [--batch 10000] [--repeats 7] [--calls 10000] [--no-compile]

Prints medians over repeats: samples/s of ``inverse_dynamics`` for a batch of random
reachable states (F', G and the non-redundant, WLS and minimax distributions, condition
numbers included; the compiled kernels, checks included) and per method, and microseconds
per call for one pose; the same batch through the numpy reference (kane + distribution,
which production no longer calls) for comparison. Then median and p99 over ``--calls``
timed calls after warm-up (cycling over 100 states, timer overhead included) of
``fast.plant_terms`` and of the plant's ``kernels.freeze`` (its per-period need), the
time to load the compiled kernels from numba's cache in this process and, unless
--no-compile, the time to compile them from scratch (a fresh interpreter with an empty
NUMBA_CACHE_DIR). Goals (issue 2): >= 100,000 samples/s batched, <= 100 us per single pose.
"""

from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import tempfile
import time

import numpy as np

from pusupu_common.validation import InputError
from pusupu_dynamics import fast
from pusupu_dynamics.distribution import METHODS
from pusupu_dynamics.geometry import Geometry, home_pose
from pusupu_dynamics.inverse_dynamics import inverse_dynamics
from pusupu_dynamics.kane import force_matrix, generalized_force


def states(geom, n, seed=0):
    rng = np.random.default_rng(seed)
    q = np.column_stack([rng.uniform(-0.08, 0.08, (n, 2)), geom.home_height_m + rng.uniform(-0.04, 0.04, n),
                         rng.uniform(-0.08, 0.08, (n, 3))])
    ok = np.ones(n, bool)
    for i in range(0, n, 1000):
        try:
            z = np.zeros_like(q[i:i + 1000])
            fast.solve(geom, q[i:i + 1000], z, z, methods=())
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
    p.add_argument("--calls", type=int, default=10000, help="timed single calls per fast kernel")
    p.add_argument("--no-compile", action="store_true", help="skip timing a from-scratch numba compile")
    p.add_argument("--warm-only", action="store_true", help=argparse.SUPPRESS)
    args = p.parse_args(argv)
    geom = Geometry.default()
    if args.warm_only:   # used by the compile-time measurement in a fresh interpreter
        print(warm_all_kernels(geom))
        return 0
    q, qd, qdd = states(geom, args.batch)
    n = q.shape[0]
    warm_all_kernels(geom)
    tb = median_time(lambda: inverse_dynamics(geom, q, qd, qdd), args.repeats)
    print(f"batched (all three distributions): {n} samples in {tb * 1e3:.1f} ms -> {n / tb:,.0f} samples/s "
          f"(goal >= 100,000)")
    for method in METHODS:
        tm = median_time(lambda: inverse_dynamics(geom, q, qd, qdd, methods=(method,)), args.repeats)
        print(f"batched ({method}): {n / tm:,.0f} samples/s")
    q1, qd1, qdd1 = q[0], qd[0], qdd[0]
    ts = median_time(lambda: inverse_dynamics(geom, q1, qd1, qdd1), args.repeats, inner=200)
    print(f"single pose (all three distributions): {ts * 1e6:.1f} us per call (goal <= 100)")
    ts1 = median_time(lambda: inverse_dynamics(geom, q1, qd1, qdd1, methods=("wls",)), args.repeats, inner=200)
    print(f"single pose (WLS only): {ts1 * 1e6:.1f} us per call")

    def reference():
        G, F = force_matrix(geom, q), generalized_force(geom, q, qd, qdd)
        return [dist().distribute(G, F) for dist in METHODS.values()]

    tr = median_time(reference, args.repeats)
    print(f"numpy reference (not production), all three: {n / tr:,.0f} samples/s")
    bench_fast(geom, q, qd, qdd, args.calls, compile_time=not args.no_compile)
    return 0


def warm_all_kernels(geom) -> float:
    """Call every production kernel once (compiling or loading it from the cache); seconds taken."""
    t0 = time.perf_counter()
    fast.warm(geom, home_pose(geom))
    from pusupu_plant_sim.kernels import MECH_DTYPE, freeze
    mech = np.zeros(1, MECH_DTYPE)
    mech["q"][0] = home_pose(geom)
    freeze(geom.record, mech)
    return time.perf_counter() - t0


def per_call_us(fn, args_list, calls):
    """Median and p99 [us] of single calls fn(*args) (perf_counter_ns around each call)."""
    clock = time.perf_counter_ns
    n_args = len(args_list)
    for i in range(1000):                       # warm-up
        fn(*args_list[i % n_args])
    dt = np.empty(calls)
    for i in range(calls):
        a = args_list[i % n_args]
        t0 = clock()
        fn(*a)
        dt[i] = clock() - t0
    return float(np.median(dt)) * 1e-3, float(np.percentile(dt, 99)) * 1e-3


def bench_fast(geom, q, qd, qdd, calls, compile_time=True):
    if compile_time:
        with tempfile.TemporaryDirectory() as cache:
            env = dict(os.environ, NUMBA_CACHE_DIR=cache)
            out = subprocess.run([sys.executable, __file__, "--warm-only"], env=env, capture_output=True, text=True,
                                 check=True)
        print(f"fast: compile all kernels from scratch (fresh interpreter, empty NUMBA_CACHE_DIR): "
              f"{float(out.stdout.split()[-1]):.1f} s")
    tw = warm_all_kernels(geom)
    print(f"fast: first call of every kernel in this process (cache load; a compile if the cache is "
          f"cold): {tw * 1e3:.0f} ms")
    pv = [(geom, q[i].copy(), qd[i].copy()) for i in range(100)]
    med, p99 = per_call_us(fast.plant_terms, pv, calls)
    print(f"fast: plant_terms (s, J_A, M, h, G as a named tuple): median {med:.2f} us, p99 {p99:.2f} us over "
          f"{calls} calls (goal <= 20)")
    from pusupu_plant_sim.kernels import MECH_DTYPE, freeze
    mechs = []
    for i in range(100):
        m = np.zeros(1, MECH_DTYPE)
        m["q"][0], m["qd"][0] = q[i], qd[i]
        mechs.append((geom.record, m))
    med, p99 = per_call_us(freeze, mechs, calls)
    print(f"plant: kernels.freeze (the same terms + free dynamics, in place): median {med:.2f} us, p99 {p99:.2f} us")


if __name__ == "__main__":
    raise SystemExit(main())
