"""The plant's tick timing: cost per tick and of one status summary as a run grows.

    ./with-venv python bench/bench_tick_timing.py [--ticks 5000 60000 600000] [--base REV]

The plant records every tick's lateness (``pusupu_common.realtime.TickTiming``) and
sends a status with its median, p99 and maximum every ``status_period_s`` (0.25 s) of
wall time for the whole run; in real time that status goes out in the idle time
between two ticks, so what it costs is a pause of the servo loop. This prints, for
runs of ``--ticks`` ticks (1 kHz: 5 s, 60 s, 10 min), the CPU per tick of recording
(``published`` + ``answered``, Python floats as the node passes them) and the median of
seven summaries at the end. With ``--base REV`` the ``realtime.py`` of that git
revision runs too, alternating with the working tree's.
"""

from __future__ import annotations

import argparse
import inspect
import statistics
import tempfile
import time
from pathlib import Path

import numpy as np

from bench_recorder import REPO, load_module, module_at  # one way to load a revision's file (bench/ is first on sys.path)

REALTIME = "src/pusupu_common/pusupu_common/realtime.py"


def measure(module, ticks: int, dt_s: float = 1e-3) -> tuple[float, float]:
    """(CPU per tick [us], median summary [ms]) for one run of ``ticks`` ticks whose
    lateness is -400 +- 50 us, as in a healthy 1 kHz run."""
    lateness = np.random.default_rng(0).normal(-4e-4, 5e-5, ticks).tolist()
    # the servo loop's timing; an older revision's has no mode and takes the time of the summary
    new = "realtime" in inspect.signature(module.TickTiming).parameters
    timing = module.TickTiming(dt_s, 0.8, realtime=True) if new else module.TickTiming(dt_s, 0.8)
    at = () if new else (ticks * dt_s,)
    timing.start(0.0)
    c0 = time.process_time()
    for k in range(ticks):
        timing.published(k, k * dt_s)
        timing.answered(k, k * dt_s + 0.8 * dt_s + lateness[k])
    per_tick_us = (time.process_time() - c0) / ticks * 1e6
    summaries = []
    for _ in range(7):
        c0 = time.process_time()
        timing.summary(*at)
        summaries.append(time.process_time() - c0)
    return per_tick_us, statistics.median(summaries) * 1e3


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--ticks", type=int, nargs="+", default=[5_000, 60_000, 600_000])
    ap.add_argument("--base", default=None, help="git revision whose realtime.py to compare with")
    args = ap.parse_args(argv)
    with tempfile.TemporaryDirectory(prefix="bench_tick_timing_") as tmp:
        modules = {}
        if args.base:
            modules["base"] = module_at(args.base, REALTIME, Path(tmp), "realtime_base")
        modules["new"] = load_module(REPO / REALTIME, "realtime_new")
        for ticks in args.ticks:
            for name, module in modules.items():
                per_tick_us, summary_ms = measure(module, ticks)
                print(f"{name:4s} {ticks:7d} ticks: {per_tick_us:5.2f} us CPU per tick, "
                      f"summary {summary_ms:6.2f} ms (median of 7)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
