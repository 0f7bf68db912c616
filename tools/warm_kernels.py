#!/usr/bin/env python3
"""Compile (once) and cache every numba kernel, so that the graph's nodes and
the tests start in well under a second instead of each compiling for ~20 s.
Run by tools/bootstrap.py whenever a kernel source changes."""

import numpy as np

from pusupu_dynamics import fast
from pusupu_dynamics.geometry import Geometry, home_pose
from pusupu_plant_sim.plant import Plant


def main() -> None:
    g = Geometry.default()
    q = home_pose(g)
    fast.warm(g, q)
    plant = Plant(g, q, 0.001, initial_branch_force_6_N=100.0)
    plant.measure()
    plant.step(np.zeros(5), 0.1)


if __name__ == "__main__":
    main()
