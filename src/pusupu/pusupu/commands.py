"""Subcommands of ``pusupu``; each is a verb module of :mod:`pusupu.verbs` with
``register(subparsers)`` (its arguments) and ``main(args)`` (one API call, then print)."""

from __future__ import annotations

import importlib

# The command's name -> the verb module that registers it (``register(subparsers)``).
SUBCOMMANDS: dict[str, str] = {
    "run": "pusupu.verbs.run", "simulate": "pusupu.verbs.simulate", "dou": "pusupu.verbs.dou",
    "compare": "pusupu.verbs.compare", "bag": "pusupu.verbs.bag", "replay": "pusupu.verbs.replay",
    "report": "pusupu.verbs.report",
    "sensitivity": "pusupu.verbs.sensitivity",  # the plant-sensitivity study of the force-controller ranking
    "analyze": "pusupu.verbs.analyze",          # a graph run's results recomputed from its bag
}


def register(sub, command: str | None = None) -> None:
    """Register every subcommand, or only ``command`` when it is one: a command then
    imports its own verb and library alone (``pusupu analyze`` does not load the engine,
    numba, scipy or the ROS graph code of the others)."""
    names = [command] if command in SUBCOMMANDS else list(SUBCOMMANDS)
    for name in names:
        importlib.import_module(SUBCOMMANDS[name]).register(sub)
