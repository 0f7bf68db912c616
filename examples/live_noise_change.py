"""Change the load-cell noise of a running graph and plot the effect.

    ./with-venv python examples/live_noise_change.py [--noise 5.0] [--at 0.5] [--out DIR]

Starts ``pusupu run`` on a short scenario (a 10 mm move, then a hold; 4 s of sim time)
whose load cell reads the branch force without noise, filter or drift (only its 0.0048 N
steps), through ``pusupu.LiveGraph``. At sim time ``--at`` it sets the plant's
``load_cell_noise_std_N`` to ``--noise`` through the plant's parameter service, shows
that a read-only parameter is refused with the plant's reason, and reads the newest
load-cell message. After the run it loads the bag and measures the load-cell noise
(load cell minus the simulated branch force 6) before and after the change, at the sim
time the bag recorded for it. Writes ``<out>/run/`` (the graph run) and
``<out>/noise_change.png``.
"""
from __future__ import annotations

import argparse
import sys

import numpy as np

import pusupu
from pusupu_common.runs import new_run_dir

SCENARIO = {
    "kind": "robot", "description": "a 10 mm move, then a hold; an ideal load cell", "control_rate_hz": 1000,
    "settle_s": 3.75, "geometry": "default", "distribution": "wls", "redundant": True,
    "trajectory": {"type": "waypoints", "times_s": [0.0, 0.25],
                   "poses": [[0.0, 0.0, 0.30, 0.0, 0.0, 0.0], [0.01, 0.005, 0.30, 0.0, 0.005, 0.0]]},
    "load_cell": {"noise_std_N": 0.0, "bandwidth_hz": 0.0, "bias_drift_N_s": 0.0, "bits": 20, "seed": 3},
}


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--noise", type=float, default=5.0, help="the new noise, 1 sigma [N] (default 5)")
    parser.add_argument("--at", type=float, default=0.5, help="sim time of the change [s] (default 0.5)")
    parser.add_argument("--out", default=None, help="a new or empty folder (default: a new one under runs/)")
    args = parser.parse_args(argv)
    try:
        out = new_run_dir("example-live-noise-change", args.out)
        graph = pusupu.LiveGraph(SCENARIO, name="noise_change", force_controller="pi", out=out / "run")
        graph.check_sim_time(args.at)
    except pusupu.InputError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    with graph:
        seen = graph.wait_until(args.at)
        noise = graph.get_parameter("plant", "load_cell_noise_std_N")
        print(f"sim time {seen:.3f} s: load_cell_noise_std_N = {noise} (negative: the scenario's, here 0)")
        refused = graph.set_parameter("plant", "control_rate_hz", 500.0)
        print(f"set control_rate_hz = 500: {'accepted' if refused else 'refused: ' + refused.reason}")
        change = graph.set_parameter("plant", "load_cell_noise_std_N", args.noise)
        if not change:
            print(f"the plant refused the noise {args.noise} N: {change.reason}", file=sys.stderr)
            return 1
        print(f"set load_cell_noise_std_N = {args.noise} at sim time {change.sim_time_s:.3f} s (as seen here)")
        print(f"newest load cell reading: {graph.latest('/pusupu/load_cell').wrench.force.z:.3f} N")
        result = graph.wait()
    # exit code 3: the run is complete, and says that its parameters changed (this change)
    if result.fault is not None or result.exit_code != 3:
        print(f"the run failed (exit code {result.exit_code}): {result.fault}", file=sys.stderr)
        return 1
    (recorded,) = [c for c in result.summary["parameter_changes"] if c["parameter"] == "load_cell_noise_std_N"]
    t_change = recorded["sim_time_s"]
    data = pusupu.load_run(result.run_dir)
    t = data.t_s
    residual_N = data["load_cell_N"] - data["branch_force_N"][:, 5]
    # the plant takes the change from its next step on: the step stamped t_change still had the old noise
    before, after = residual_N[t <= t_change + 1e-9], residual_N[t > t_change + 1e-9]
    print(f"change recorded at sim time {t_change:.3f} s")
    print(f"before: noise std {np.std(before):.4f} N over {before.size} samples")
    print(f"after:  noise std {np.std(after):.4f} N over {after.size} samples")

    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, (top, bottom) = plt.subplots(2, 1, sharex=True, figsize=(8, 5))
    top.plot(t, data["load_cell_N"], lw=0.6, label="load cell")
    top.plot(t, data["branch_force_N"][:, 5], lw=1.0, label="branch force 6 (simulated)")
    top.set_ylabel("force [N]")
    top.legend(loc="upper right")
    bottom.plot(t, residual_N, lw=0.6)
    bottom.set_ylabel("load cell - F_6 [N]")
    bottom.set_xlabel("sim time [s]")
    for ax in (top, bottom):
        ax.axvline(t_change, color="k", ls="--", lw=0.8)
    top.set_title(f"load_cell_noise_std_N 0 -> {args.noise:g} N at {t_change:.3f} s (graph run)")
    fig.tight_layout()
    fig.savefig(out / "noise_change.png", dpi=100)
    plt.close(fig)
    print(f"figure: {out / 'noise_change.png'}")
    print(f"output folder: {out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
