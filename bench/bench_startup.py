"""The start-up of ``pusupu run``, phase by phase, on this machine.

    ./with-venv python bench/bench_startup.py [--runs 5] [--scenario dou_circle]
        [--chain-priority P] [--settle-s S]

Runs ``pusupu run --no-progress`` ``--runs`` times, one after another, each a new process
as a user starts it, and prints:

1. per run: each start-up phase's time (summary.json's ``startup``, the phases of
   ``pusupu_bringup.graph_startup.STARTUP_PHASES``: from the process start to the scenario
   checked and planned, the domain held, the run folder written, the five processes
   started, their nodes in the graph with lifecycle services, the recorder active, the
   model nodes configured, the graph connected, everything active), the start-up's total,
   the process's wall time (start to exit), and whether the run was whole: exit code 0, no
   fault, published == recorded on every topic and each chain node's configured status in
   the bag (``scheduling``), so a cut that loses a status or a message shows here;
2. the median, minimum and maximum of each over the runs.

``--settle-s`` runs with graph.yaml's ``settle_s`` (the wait after the graph is connected)
set to S, through the orchestrator's own ``GraphRun`` in the child process, to measure
what that wait costs and whether the runs stay whole without it.

The machines are shared: the load average is printed at the start and the end; compare
medians measured back to back.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np


def child(args) -> int:
    """One run in this process, as ``pusupu run --no-progress`` makes it, with graph.yaml's
    ``settle_s`` replaced (``--child OUT``)."""
    from pusupu_bringup import orchestrator as orch
    from pusupu_bringup.graph_startup import process_start_monotonic
    t0 = process_start_monotonic()
    cfg = orch.graph_defaults()
    cfg["settle_s"] = args.settle_s
    if args.chain_priority is not None:
        cfg["chain_priority"] = args.chain_priority
    run = orch.GraphRun(args.scenario, cfg=cfg, progress=False, t0=t0)
    run.claim_domain()
    run.prepare(args.child)
    code = run.execute()
    run.finish()
    return code or run.finish_code or (1 if run.fault_record is not None else 0)


def one_run(args, out: Path) -> dict:
    if args.settle_s is None:
        argv = [sys.executable, "-m", "pusupu.cli", "run", "--no-progress", "--scenario", args.scenario,
                "--out", str(out)]
        if args.chain_priority is not None:
            argv += ["--chain-priority", str(args.chain_priority)]
    else:
        argv = [sys.executable, __file__, "--child", str(out), "--scenario", args.scenario,
                "--settle-s", str(args.settle_s)]
        if args.chain_priority is not None:
            argv += ["--chain-priority", str(args.chain_priority)]
    t = time.monotonic()
    r = subprocess.run(argv, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True, env=os.environ.copy())
    wall = time.monotonic() - t
    try:
        s = json.loads((out / "summary.json").read_text())
    except (OSError, ValueError):
        s = {}
    topics = s.get("topics") or {}
    whole = (r.returncode == 0 and s.get("fault") is None and bool(topics)
             and all(c["published"] == c["recorded"] for c in topics.values())
             and all(v is not None for v in (s.get("scheduling") or {None: None}).values()))
    startup = s.get("startup") or {}
    row = {p: v["took_s"] for p, v in startup.items() if isinstance(v, dict)}
    row["total_s"] = startup.get("total_s", float("nan"))
    row["process_wall_s"] = wall
    return {"row": row, "whole": whole, "code": r.returncode,
            "fault": (s.get("fault") or {}).get("message") or (r.stderr.strip().splitlines() or [""])[-1]}


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--runs", type=int, default=5, help="runs, one after another (default 5)")
    ap.add_argument("--scenario", default="dou_circle", help="scenario name or file (default dou_circle)")
    ap.add_argument("--chain-priority", type=int, default=None, help="pusupu run --chain-priority (default: its own)")
    ap.add_argument("--settle-s", type=float, default=None,
                    help="graph.yaml's settle_s replaced by this [s] (default: graph.yaml's)")
    ap.add_argument("--child", default=None, help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.child is not None:
        return child(args)
    if args.runs < 1:
        ap.error("--runs must be at least 1")
    print(f"load average at start: {' '.join(f'{x:.2f}' for x in os.getloadavg())}; {os.cpu_count()} CPUs")
    print(f"scenario {args.scenario}, {args.runs} runs"
          + (f", settle_s {args.settle_s}" if args.settle_s is not None else ", graph.yaml's settle_s"))
    from pusupu_bringup.graph_startup import STARTUP_PHASES
    cols = [*STARTUP_PHASES, "total_s", "process_wall_s"]
    results = []
    with tempfile.TemporaryDirectory(prefix="bench_startup_") as tmp:
        for i in range(args.runs):
            res = one_run(args, Path(tmp) / f"run{i}")
            results.append(res)
            print(f"run {i + 1}: " + ", ".join(f"{c} {res['row'].get(c, float('nan')):.2f}" for c in cols)
                  + (" (whole)" if res["whole"] else f" (NOT whole: exit {res['code']}, {res['fault']})"), flush=True)
    print(f"\n{'phase':<16} {'median s':>9} {'min s':>7} {'max s':>7}")
    for c in cols:
        v = np.array([r["row"].get(c, np.nan) for r in results], dtype=float)
        if np.all(np.isnan(v)):
            continue
        print(f"{c:<16} {np.nanmedian(v):9.2f} {np.nanmin(v):7.2f} {np.nanmax(v):7.2f}")
    print(f"whole runs: {sum(r['whole'] for r in results)} of {len(results)}")
    print(f"load average at end: {' '.join(f'{x:.2f}' for x in os.getloadavg())}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
