"""The friction's work in the sub-step of a reversal (docs/design.md §7.6).

    ./with-venv python tools/friction_reversal_work.py

One torque-mode drive with the shipped drive and the shipped friction of a branch
(``config/plant.yaml``, reflected on the shaft), the plant's sub-step at 1 kHz (1 ms / 6).
The shaft starts at omega_0 > 0 while the drive holds a torque of -f T_S (f > 1: above
breakaway), so it decelerates, stops and reverses. Per sub-step the friction torque T_f
is held (``kernels.drive_substep``), so its work is exactly -T_f (theta+ - theta). The
sub-step that contains the zero crossing holds the torque that ends it at rest (stick) or
one that opposes the coming motion (slide): during the part of that sub-step in which the
shaft still moves forward, that torque pushes with the motion, and the friction's work
over the sub-step can be positive. Prints each case's positive work, the sub-step and
branch it came from, and the friction's total work over the run.
"""
from __future__ import annotations

import numpy as np

from pusupu_plant_sim.drive import DriveBank, default_drive_params
from pusupu_plant_sim.plant import default_plant_config

FRACTIONS = (1.05, 1.2, 1.5, 2.0, 3.0)
SPEEDS_RAD_S = (0.01, 0.1, 1.0, 5.0)
DT_SUB_S = 1.0e-3 / 6
STEPS = 4000


def reversal(params, fric, fraction: float, omega0: float):
    """[(sub-step, omega at its start, omega at its end, friction work [J], stuck)] of one run."""
    bank = DriveBank([params], ["torque"], DT_SUB_S)
    bank.set_friction(*fric)
    torque = -fraction * fric[1]
    bank.set_equilibrium([0.0], [torque])
    x, held = bank.kernel_arguments()[:2]     # the state and the held inputs (i_ref, T_load + T_f)
    x[0, 3] = omega0
    rows = []
    for k in range(STEPS):
        theta, omega = x[0, 4], x[0, 3]
        bank.step([torque], [0.0])
        t_f = held[1]                          # no external load: the held load torque is T_f
        rows.append((k, omega, x[0, 3], -t_f * (x[0, 4] - theta), x[0, 3] == 0.0))
    return rows


def main() -> int:
    params = default_drive_params()
    cfg = default_plant_config()
    fric = tuple(float(v[0]) for v in cfg.friction.shaft_terms([params.screw_m_per_rad] * 6))
    print(f"shaft friction: T_C {fric[0]:.4f} N m, T_S {fric[1]:.4f} N m, b {fric[2]:.3g} N m s/rad, "
          f"omega_S {fric[3]:.3f} rad/s; sub-step {DT_SUB_S * 1e6:.1f} us")
    print(f"{'torque/T_S':>10s} {'omega_0':>8s} {'positive work [J]':>18s} {'sub-step':>8s} {'branch':>6s} "
          f"{'omega before':>13s} {'after':>10s} {'total work [J]':>15s} {'sub-steps > 0':>13s}")
    worst = 0.0
    for f in FRACTIONS:
        for w0 in SPEEDS_RAD_S:
            rows = reversal(params, fric, f, w0)
            total = sum(r[3] for r in rows)
            pos = [r for r in rows if r[3] > 0.0]
            if not pos:
                print(f"{f:10.2f} {w0:8.2f} {'none':>18s} {'':>8s} {'':>6s} {'':>13s} {'':>10s} {total:15.4g} {0:13d}")
                continue
            k, before, after, work, stuck = max(pos, key=lambda r: r[3])
            worst = max(worst, work)
            print(f"{f:10.2f} {w0:8.2f} {work:18.3g} {k:8d} {'stick' if stuck else 'slide':>6s} "
                  f"{before:13.3g} {after:10.3g} {total:15.4g} {len(pos):13d}")
    print(f"largest positive work in one sub-step: {worst:.3g} J")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
