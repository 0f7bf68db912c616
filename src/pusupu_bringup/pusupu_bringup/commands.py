"""Subcommands of ``pusupu``; each module registers its own arguments."""

from __future__ import annotations

import importlib

# The command's name -> the module that registers it (``register(subparsers)``).
SUBCOMMANDS: dict[str, str] = {"run": "orchestrator", "simulate": "simulate", "dou": "dou_example",
                               "compare": "compare", "bag": "bag_repair"}


def register(sub, command: str | None = None) -> None:
    """Register every subcommand, or only ``command`` when it is one: a command then
    imports its own module alone (``pusupu analyze`` does not load the engine, numba,
    scipy or the ROS graph code of the others)."""
    names = [command] if command in SUBCOMMANDS else list(SUBCOMMANDS)
    for name in names:
        importlib.import_module(f"{__package__}.{SUBCOMMANDS[name]}").register(sub)


# bag replay and the HTML report (a line of their own: other branches edit the table above)
SUBCOMMANDS.update(replay="replay", report="report")

# the plant-sensitivity study of the force-controller ranking
SUBCOMMANDS.update(sensitivity="sensitivity")
# recomputing a graph run's results from its bag
SUBCOMMANDS.update(analyze="analyze")
