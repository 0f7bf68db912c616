#!/usr/bin/env python3
"""Compile (once) and cache every numba kernel, so that the graph's nodes and
the tests start in well under a second instead of each compiling for ~20 s.

Run by tools/bootstrap.py whenever a kernel source changes, with the kernel sources as
arguments: their cached code (``__pycache__/<module>.*.nbi``, ``.nbc``) is removed first,
because numba sees a change of a kernel's own file only, not of a kernel it calls in
another file (``fast.solve_kernel`` calls ``mechanism_kernels`` and
``distribution_kernels``; ``pusupu_plant_sim.kernels`` calls ``mechanism_kernels``).
Without arguments it only compiles what is not cached."""

import sys
from pathlib import Path

import numpy as np

from pusupu_dynamics import fast
from pusupu_dynamics.geometry import Geometry, home_pose
from pusupu_force_ctrl import make_force_controller
from pusupu_plant_sim.plant import Plant
from pusupu_position_ctrl import make_position_controller
from pusupu_position_ctrl.role import PmacRole


def clear_cache(sources: list[Path]) -> None:
    """Remove numba's cached code of the kernel source files ``sources``."""
    for source in sources:
        for cached in (source.parent / "__pycache__").glob(f"{source.stem}.*.nb[ic]"):
            cached.unlink()


def main(sources: list[Path]) -> None:
    clear_cache(sources)
    g = Geometry.default()
    q = home_pose(g)
    fast.warm(g, q)
    plant = Plant(g, q, 0.001, initial_branch_force_6_N=100.0)
    m = plant.measure()
    plant.step(np.zeros(5), 0.1)
    # the controllers' kernels, with the argument types the nodes and the engine pass
    pmac = PmacRole(make_position_controller("imc", 0.001, n_axes=5))
    pmac.step(np.zeros(5), m.encoder_position_m[:5])
    make_position_controller("imc", 0.001, n_axes=1).step(np.zeros(1), np.zeros(1))
    make_force_controller("fofpid", 0.001).step(100.0, m.load_cell_N)


if __name__ == "__main__":
    main([Path(a) for a in sys.argv[1:]])
