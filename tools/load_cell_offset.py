"""How far the load cell's reading sits from the recorded branch-6 force, and why
(docs/design.md §7.3, §7.4).

    ./with-venv python tools/load_cell_offset.py [--scenario dou_circle] [--rates 1000,2000,4000]

Runs the scenario in process (imc + fofpid, the defaults of ``pusupu simulate``) at each
control rate and prints, over the run, the median and the 5-95 % spread of

* ``cell - F6``: the reading minus the recorded branch force F_6(t_k) (exact kinematics
  at t_k, what E and the figures use);
* ``cell - filter(F6)``: the reading minus the recorded force passed through the same
  amplifier filter, sub-step by sub-step, the force taken linear between two t_k. This
  removes the filter's lag; what is left is what the cell saw inside the periods that
  the recorded force does not have: the within-period linearisation of the slider's
  height and, in the damper's slider-speed term, the Jacobian J_A frozen at t_k
  (§7.3). It shrinks in proportion to the period.
"""
from __future__ import annotations

import argparse
import dataclasses

import numpy as np

from pusupu_sim.engine import run_in_process
from pusupu_scenarios.scenario import load_robot_scenario


def filtered(force_N: np.ndarray, cell, n_sub: int, dt_sub_s: float) -> np.ndarray:
    """The cell's filter (exact ZOH per sub-step, as the plant runs it) on F_6 taken
    linear between the t_k, at rest on F_6(0); one output per t_k."""
    Ad, Bd = cell.discrete_filter(dt_sub_s)
    y = np.array([force_N[0], 0.0])
    out = np.empty_like(force_N)
    out[0] = force_N[0]
    for k in range(len(force_N) - 1):
        for j in range(n_sub):
            u = force_N[k] + (force_N[k + 1] - force_N[k]) * j / n_sub
            y = Ad @ y + Bd * u
        out[k + 1] = y[0]
    return out


def spread(x: np.ndarray) -> str:
    p5, p50, p95 = np.percentile(x, [5, 50, 95])
    return f"median {p50:+.3f} N, 5-95 % [{p5:+.3f}, {p95:+.3f}] N"


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--scenario", default="dou_circle")
    ap.add_argument("--rates", default="1000,2000,4000", help="control rates [Hz], comma-separated")
    args = ap.parse_args(argv)
    base = load_robot_scenario(args.scenario)
    for rate in (float(r) for r in args.rates.split(",")):
        sc = base.with_changes(control_rate_hz=rate)
        rec = run_in_process(sc, "imc", "fofpid")
        cell = sc.plant_config.load_cell
        f6 = rec.branch_force_N[:, 5]
        ref = filtered(f6, cell, rec.meta["n_substeps"], rec.meta["dt_sub_s"])
        # the cell's bias drift is in the reading, not in the force: take it out of both
        drift = cell.bias_N + cell.bias_drift_N_s * rec.t_s
        d_raw = rec.load_cell_N - f6
        d_kin = rec.load_cell_N - drift - ref
        print(f"{rate:6.0f} Hz ({rec.meta['n_substeps']} sub-steps, {len(f6)} steps): "
              f"cell - F6 {spread(d_raw)}; cell - filter(F6) {spread(d_kin)}")
    print(f"(filter: {cell.filter_order}. order, {cell.bandwidth_hz:g} Hz; quantum {cell.resolution_N:.4f} N)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
