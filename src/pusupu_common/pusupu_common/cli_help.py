"""The ``--help`` texts of the commands: :func:`help_texts`."""

from __future__ import annotations

import argparse
import inspect


def help_texts(what: str, examples: tuple[str, ...] | list[str], notes: str = "") -> dict:
    """The ``ArgumentParser`` / ``add_parser`` keywords of a command's ``--help``, a text for
    users: ``what`` the command does (a few lines) above the options, its ``examples`` (one
    command line each) and ``notes`` (a few lines: outputs, exit status) below them, all
    printed as written. How a command works belongs in its module docstring and
    docs/design.md, not here."""
    epilog = "examples:\n" + "\n".join(f"  {line}" for line in examples)
    if notes:
        epilog += "\n\n" + inspect.cleandoc(notes)
    return {"description": inspect.cleandoc(what), "epilog": epilog,
            "formatter_class": argparse.RawDescriptionHelpFormatter}
