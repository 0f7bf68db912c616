#!/usr/bin/env python3
"""Benchmark of the Dask task engine on ``pusupu compare``; prints figures, asserts nothing.

Wall time of one ``pusupu compare --quick --seeds N`` (the API, ``run_compare``) run
serially in this process (``--jobs 0``), on a LocalCluster of 1 worker process and of 2,
alternating the three ways ``--repeats`` times, and the speed-ups serial / 1 worker and
serial / 2 workers (medians). The Dask times include starting and closing the cluster,
as a user's command pays them. Every way must give the same numbers; the script says
whether they did.

Run: ./with-venv python bench/bench_compare.py [--seeds 3] [--repeats 3] [--full]
(``--full``: the whole Dou circle instead of the --quick slice). The machine is shared,
so read ratios and medians.

What the times are made of: each new process (this one for the serial way, each worker
for the Dask ways) first pays its imports and the loading of the numba kernels and of
each controller (several seconds; the first runs of a process are the slow ones), and a
LocalCluster costs its start and close on top. The workers can pay off only when the
runs outweigh those fixed costs (many seeds, long runs, the tuning).
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

import numpy as np

from pusupu_experiments import compare

WAYS = (("serial", 0), ("1 worker", 1), ("2 workers", 2))


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--seeds", type=int, default=3)
    p.add_argument("--repeats", type=int, default=3)
    p.add_argument("--full", action="store_true", help="the whole circle, not the --quick slice")
    args = p.parse_args()
    times: dict[str, list[float]] = {name: [] for name, _ in WAYS}
    tables = {}
    with tempfile.TemporaryDirectory() as tmp:
        for r in range(args.repeats):
            for name, jobs in WAYS:
                t0 = time.perf_counter()
                _, result = compare.run_compare(quick=not args.full, out=Path(tmp) / f"{r}-{jobs}", jobs=jobs,
                                                seeds=args.seeds)
                times[name].append(time.perf_counter() - t0)
                tables[name] = result["tables"]
                print(f"repeat {r + 1}: {name}: {times[name][-1]:.1f} s", flush=True)
    n_runs = len(compare.matrix()) // 2 * (1 + args.seeds)
    print(f"\npusupu compare {'' if args.full else '--quick '}--seeds {args.seeds}: {n_runs} runs, "
          f"median of {args.repeats}")
    med = {name: float(np.median(t)) for name, t in times.items()}
    for name, _ in WAYS:
        print(f"  {name:9s}: {med[name]:6.1f} s  (all: {', '.join(f'{t:.1f}' for t in times[name])})")
    print(f"  speed-up serial / 1 worker : {med['serial'] / med['1 worker']:.2f}")
    print(f"  speed-up serial / 2 workers: {med['serial'] / med['2 workers']:.2f}")
    print(f"  speed-up 1 / 2 workers     : {med['1 worker'] / med['2 workers']:.2f}")
    same = all(tables[name] == tables["serial"] for name in tables)
    print(f"  tables identical in all three ways: {'yes' if same else 'NO'}")


if __name__ == "__main__":
    main()
