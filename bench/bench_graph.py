"""The lockstep graph against its messaging bound, in one run on this machine.

    ./with-venv python bench/bench_graph.py [--scenario dou_circle] [--n 2000]
        [--state-every N [N ...]] [--repeat R] [--set NODE.PARAM=VALUE ...] [--out DIR]

1. The rclpy round trip between two processes (bench_rtt.py's ping/pong, imported, on
   the EventsExecutor the nodes use): median and 99th percentile [ms].
2. The lockstep graph (``pusupu run``'s GraphRun: five processes) on the scenario at its
   control rate (dou_circle: 1 kHz): real-time factor = simulated time / wall time from
   the plant's activation to its last step, and the CPU seconds of each process during
   that window (/proc), i.e. where the time goes.
3. The ratio: one lockstep period needs at least one plant -> controller -> plant round
   trip, so the messaging bound is RTF_bound = period / RTT_median; the ratio
   RTF / RTF_bound says how close the graph gets to it.

These machines are shared and noisy (the same command gives RTF 0.6 to 1.0 minutes
apart): ``--repeat R`` runs the graph R times and ``--state-every 1 10`` alternates the
settings run by run, then prints the median, min and max of each, so settings are
compared back to back rather than across minutes. Without ``--state-every`` the graph
runs with the shipped default (pusupu_bringup/config/graph.yaml).
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
import bench_rtt  # noqa: E402  (the round-trip code, reused rather than copied)


def measure_graph(scenario: str, out: Path, state_every: int | None, sets: list[str]) -> dict:
    from pusupu_bringup.orchestrator import GraphRun, parse_sets
    cfg = {} if state_every is None else {"state_every_n_steps": state_every}
    run = GraphRun(scenario, "imc", "fofpid", cfg=cfg, overrides=parse_sets(sets), progress=False)
    run.prepare(out)
    run.execute()
    summary = run.finish()
    if run.fault:
        raise RuntimeError(f"graph run failed: {run.fault['message']} (see {out})")
    return summary


def report_run(s: dict, label: str, total_s: float, rtt_median_ms: float) -> dict:
    """Print one graph run; return its RTF and CPU per step [us] per process."""
    period_ms = 1e3 / s["control_rate_hz"]
    rtf = s["real_time_factor"]
    n = s["steps"]["in_bag"]
    bound = period_ms / rtt_median_ms
    print(f"lockstep graph, {label} at {s['control_rate_hz']:g} Hz, {n} steps: RTF {rtf:.3f} "
          f"({period_ms / rtf:.3f} ms wall per step; run {s['wall_time_s']:.1f} s, whole command {total_s:.1f} s); "
          f"ratio RTF / messaging bound {rtf / bound:.3f}")
    cpu = s.get("cpu_s_during_run", {})
    per_step = {name: c / n * 1e6 for name, c in cpu.items()}
    if cpu:
        wall = s["wall_time_s"]
        print("  CPU during the run [s] (share of the run's wall time): " + ", ".join(
            f"{name} {c:.2f} ({c / wall:.0%})" for name, c in cpu.items()))
        print("  per step [us]: " + ", ".join(f"{name} {us:.0f}" for name, us in per_step.items())
              + f"; sum {sum(per_step.values()):.0f}")
    print(f"  counts equal on every topic: {all(c['published'] == c['recorded'] for c in s['topics'].values())}")
    return {"rtf": rtf, "cpu_us": sum(per_step.values())}


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenario", default="dou_circle")
    ap.add_argument("--n", type=int, default=2000, help="measured round trips")
    ap.add_argument("--warmup", type=int, default=200)
    ap.add_argument("--state-every", type=int, nargs="+", default=[None],
                    help="pmac/dsp ControllerState every n-th step; several values alternate run by run "
                         "(default: graph.yaml's)")
    ap.add_argument("--repeat", type=int, default=1, help="graph runs per --state-every value")
    ap.add_argument("--set", action="append", default=[], metavar="NODE.PARAM=VALUE")
    ap.add_argument("--out", default=None, help="run folder of the (last) graph run (default: a temporary one)")
    args = ap.parse_args()
    if args.repeat < 1:
        ap.error(f"--repeat {args.repeat}: must be >= 1")

    print(f"machine: {os.cpu_count()} CPUs, load average {os.getloadavg()[0]:.2f} at start")
    ms = bench_rtt.measure("events", args.n, args.warmup, respect_env=False, timeout_s=300.0)
    med, p99 = float(np.median(ms)), float(np.percentile(ms, 99))
    print(f"rclpy round trip, 2 processes, EventsExecutor, n={args.n}: median {med:.3f} ms, p99 {p99:.3f} ms; "
          f"messaging bound RTF {1.0 / med:.2f} at 1 kHz (period / RTT median)")

    results: dict = {v: [] for v in args.state_every}
    for _ in range(args.repeat):
        for every in args.state_every:
            label = f"{args.scenario}, ControllerState every {every or 'default (graph.yaml)'}"
            with tempfile.TemporaryDirectory() as tmp:
                out = Path(args.out) if args.out else Path(tmp) / "graph"
                if out.exists() and args.out:
                    import shutil
                    shutil.rmtree(out)
                t = time.perf_counter()
                s = measure_graph(args.scenario, out, every, args.set)
                results[every].append(report_run(s, label, time.perf_counter() - t, med))
    if args.repeat > 1 or len(args.state_every) > 1:
        print("summary (median [min, max] over the runs):")
        for every, rs in results.items():
            rtf = np.array([r["rtf"] for r in rs])
            cpu = np.array([r["cpu_us"] for r in rs])
            print(f"  ControllerState every {every or 'default'}: RTF {np.median(rtf):.3f} [{rtf.min():.3f}, "
                  f"{rtf.max():.3f}], CPU per step {np.median(cpu):.0f} us [{cpu.min():.0f}, {cpu.max():.0f}], "
                  f"runs with RTF >= 1.0: {int((rtf >= 1.0).sum())} of {len(rtf)}")
    print(f"load average {os.getloadavg()[0]:.2f} at end")
    return 0


if __name__ == "__main__":
    sys.exit(main())
