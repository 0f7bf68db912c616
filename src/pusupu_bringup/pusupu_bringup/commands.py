"""Subcommands of ``pusupu``; each module registers its own arguments."""

from __future__ import annotations

import importlib

# One module per subcommand, each with ``register(subparsers)``.
SUBCOMMAND_MODULES: list[str] = ["orchestrator", "simulate", "dou_example", "compare", "bag_repair"]


def register(sub) -> None:
    for name in SUBCOMMAND_MODULES:
        importlib.import_module(f"{__package__}.{name}").register(sub)


# bag replay and the HTML report (a line of their own: other branches edit the list above)
SUBCOMMAND_MODULES += ["replay", "report"]

# the plant-sensitivity study of the force-controller ranking
SUBCOMMAND_MODULES += ["sensitivity"]
# recomputing a graph run's results from its bag
SUBCOMMAND_MODULES += ["analyze"]
