"""Subcommands of ``pusupu``; each module registers its own arguments."""

from __future__ import annotations

import importlib

# The command's name -> the module that registers it (``register(subparsers)``).
SUBCOMMANDS: dict[str, str] = {
    "run": "pusupu_bringup.orchestrator", "simulate": "pusupu_sim.simulate", "dou": "pusupu_sim.dou_example",
    "compare": "pusupu_experiments.compare", "bag": "pusupu_bag.repair", "replay": "pusupu_bag_transport.player",
    "report": "pusupu_analysis.report",
    "sensitivity": "pusupu_experiments.sensitivity",  # the plant-sensitivity study of the force-controller ranking
    "analyze": "pusupu_analysis.analyze",             # a graph run's results recomputed from its bag
}


def register(sub, command: str | None = None) -> None:
    """Register every subcommand, or only ``command`` when it is one: a command then
    imports its own module alone (``pusupu analyze`` does not load the engine, numba,
    scipy or the ROS graph code of the others)."""
    names = [command] if command in SUBCOMMANDS else list(SUBCOMMANDS)
    for name in names:
        importlib.import_module(SUBCOMMANDS[name]).register(sub)

