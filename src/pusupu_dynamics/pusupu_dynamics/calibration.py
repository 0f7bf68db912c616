"""Calibration of the default geometry against Dou's numerical example (Dou 3.2, Fig. 3).

The papers give masses but no geometry. We fix a plausible laboratory-size geometry
(shipped YAML) and calibrate ONE parameter, the half-angle delta between the two
platform joints of a pair (joints at c_k -+ delta around the pair centres
c = 0, 120, 240 deg, same pairing as the rails), so that the peak non-redundant branch
force max_{i,t} |F_qi| on Dou's circle (branch 6 removed, sampled every 1 ms) equals
660 N. The peak decreases monotonically with delta over [20, 40] deg (the pair
partners become less parallel, the 5-branch G better conditioned), so a bracketing
root finder (scipy.optimize.brentq) gives a unique delta. Reproduce with::

    python -m pusupu_dynamics.calibration          # prints delta and the three peaks

and copy the printed ``joint_angles_deg`` into ``config/geometry_default.yaml``.
"""

from __future__ import annotations

import argparse
import json

import numpy as np
from scipy.optimize import brentq

from .geometry import Geometry
from .inverse_dynamics import run_trajectory
from .papers import DOU_PEAK_BRANCH_FORCE_N
from .trajectory import DouCircle

PAIR_CENTRES_DEG = (120.0, 240.0, 240.0, 0.0, 0.0, 120.0)   # branches 1..6: pairs (6,1), (2,3), (4,5)
PAIR_SIGNS = (1.0, -1.0, 1.0, -1.0, 1.0, -1.0)
TARGET_NON_REDUNDANT_PEAK_N = DOU_PEAK_BRANCH_FORCE_N["numerical"]["non_redundant"]   # Dou 3.2, Fig. 3


def joint_angles_for_half_angle(delta_deg: float) -> list[float]:
    """Platform joint angles [deg] of branches 1..6 for the pair half-angle delta."""
    return [round(c + s * delta_deg, 6) for c, s in zip(PAIR_CENTRES_DEG, PAIR_SIGNS)]


def peaks(geom: Geometry, dt_s: float = 0.001) -> dict[str, float]:
    """Largest |F_qi| [N] over branches and time on Dou's circle, per method."""
    res = run_trajectory(geom, DouCircle(geom), dt_s=dt_s)
    return {k: float(np.abs(d.branch_force_N).max()) for k, d in res.distributions.items()}


def calibrate(geom: Geometry | None = None, target_N: float = TARGET_NON_REDUNDANT_PEAK_N,
              bracket_deg=(20.0, 40.0), dt_s: float = 0.001) -> float:
    """The pair half-angle delta [deg] (to 0.001 deg) giving the target non-redundant peak."""
    geom = Geometry.default() if geom is None else geom

    def err(delta):
        g = geom.with_values(joint_angles_deg=joint_angles_for_half_angle(delta))
        return peaks(g, dt_s)["non_redundant"] - target_N

    return round(brentq(err, *bracket_deg, xtol=1e-4), 3)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--target", type=float, default=TARGET_NON_REDUNDANT_PEAK_N, help="target peak [N]")
    args = parser.parse_args(argv)
    geom = Geometry.default()
    delta = calibrate(geom, args.target)
    g = geom.with_values(joint_angles_deg=joint_angles_for_half_angle(delta))
    print(json.dumps({"joint_pair_half_angle_deg": delta, "joint_angles_deg": joint_angles_for_half_angle(delta),
                      "peak_branch_force_N": peaks(g)}, indent=2))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
