"""The lockstep graph against its messaging bound, in one run on this machine.

    ./with-venv python bench/bench_graph.py [--scenario dou_circle] [--n 2000]
        [--state-every 1] [--set NODE.PARAM=VALUE ...] [--out DIR]

1. The rclpy round trip between two processes (bench_rtt.py's ping/pong, imported, on
   the EventsExecutor the nodes use): median and 99th percentile [ms].
2. The lockstep graph (``pusupu run``'s GraphRun: five processes) on the scenario at its
   control rate (dou_circle: 1 kHz): real-time factor = simulated time / wall time from
   the plant's activation to its last step, and the CPU seconds of each process during
   that window (/proc), i.e. where the time goes.
3. The ratio: one lockstep period needs at least one plant -> controller -> plant round
   trip, so the messaging bound is RTF_bound = period / RTT_median; the ratio
   RTF / RTF_bound says how close the graph gets to it.
"""

from __future__ import annotations

import argparse
import io
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
import bench_rtt  # noqa: E402  (the round-trip code, reused rather than copied)


def measure_rtt(n: int, warmup: int, kind: str = "events") -> np.ndarray:
    """Round trips [ms] between two fresh processes, with bench_rtt's own ping/pong."""
    from pusupu_bringup.supervisor import reserve_domain_id
    lease = reserve_domain_id(respect_env=False)
    env = dict(os.environ, ROS_DOMAIN_ID=str(lease.domain_id), ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST")
    pong = subprocess.Popen([sys.executable, bench_rtt.__file__, "--pong", kind], env=env, start_new_session=True)
    try:
        r = subprocess.run([sys.executable, bench_rtt.__file__, "--ping", kind, "--n", str(n),
                            "--warmup", str(warmup)], env=env, capture_output=True, timeout=300)
        if r.returncode != 0:
            raise RuntimeError(f"ping failed: {r.stderr.decode()[-800:]}")
        return np.load(io.BytesIO(r.stdout))
    finally:
        bench_rtt._stop(pong)
        lease.release()


def measure_graph(scenario: str, out: Path, state_every: int, sets: list[str]) -> dict:
    from pusupu_bringup.orchestrator import GraphRun, parse_sets
    run = GraphRun(scenario, "imc", "fofpid", cfg={"state_every_n_steps": state_every},
                   overrides=parse_sets(sets), progress=False)
    run.prepare(out)
    run.execute()
    summary = run.finish()
    if run.fault:
        raise RuntimeError(f"graph run failed: {run.fault['message']} (see {out})")
    return summary


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenario", default="dou_circle")
    ap.add_argument("--n", type=int, default=2000, help="measured round trips")
    ap.add_argument("--warmup", type=int, default=200)
    ap.add_argument("--state-every", type=int, default=1, help="pmac/dsp ControllerState every n-th step")
    ap.add_argument("--set", action="append", default=[], metavar="NODE.PARAM=VALUE")
    ap.add_argument("--out", default=None, help="run folder of the graph run (default: a temporary one)")
    args = ap.parse_args()

    print(f"machine: {os.cpu_count()} CPUs, load average {os.getloadavg()[0]:.2f} at start")
    ms = measure_rtt(args.n, args.warmup)
    med, p99 = float(np.median(ms)), float(np.percentile(ms, 99))
    print(f"rclpy round trip, 2 processes, EventsExecutor, n={args.n}: median {med:.3f} ms, p99 {p99:.3f} ms")

    with tempfile.TemporaryDirectory() as tmp:
        out = Path(args.out) if args.out else Path(tmp) / "graph"
        t = time.perf_counter()
        s = measure_graph(args.scenario, out, args.state_every, args.set)
        total = time.perf_counter() - t
    period_ms = 1e3 / s["control_rate_hz"]
    rtf = s["real_time_factor"]
    step_ms = period_ms / rtf
    bound = period_ms / med
    print(f"lockstep graph, {args.scenario} at {s['control_rate_hz']:g} Hz, {s['steps']['in_bag']} steps, "
          f"ControllerState every {args.state_every}: RTF {rtf:.3f} ({step_ms:.3f} ms wall per step; "
          f"run {s['wall_time_s']:.1f} s, whole command {total:.1f} s)")
    print(f"messaging bound RTF {bound:.2f} (period / RTT median); ratio RTF / bound = {rtf / bound:.3f} "
          f"(= RTT median / wall per step)")
    cpu = s.get("cpu_s_during_run", {})
    if cpu:
        wall = s["wall_time_s"]
        print("CPU during the run [s] (share of the run's wall time): " + ", ".join(
            f"{n} {c:.2f} ({c / wall:.0%})" for n, c in cpu.items()))
        print(f"per step [us]: " + ", ".join(f"{n} {c / s['steps']['in_bag'] * 1e6:.0f}" for n, c in cpu.items()))
    print(f"counts equal on every topic: "
          f"{all(c['published'] == c['recorded'] for c in s['topics'].values())}")
    print(f"load average {os.getloadavg()[0]:.2f} at end")
    return 0


if __name__ == "__main__":
    sys.exit(main())
