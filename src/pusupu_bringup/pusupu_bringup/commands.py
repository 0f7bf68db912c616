"""Subcommands of ``pusupu``; each module registers its own arguments."""

from __future__ import annotations

import importlib

# One module per subcommand, each with ``register(subparsers)``.
SUBCOMMAND_MODULES: list[str] = ["orchestrator", "simulate", "dou_example", "compare"]
SUBCOMMAND_MODULES += ["replay", "report"]


def register(sub) -> None:
    for name in SUBCOMMAND_MODULES:
        importlib.import_module(f"{__package__}.{name}").register(sub)
