"""The ``pusupu`` command: one entry point with subcommands."""

from __future__ import annotations

import argparse
import sys


def build_parser(command: str | None = None) -> argparse.ArgumentParser:
    """The ``pusupu`` parser: with every subcommand, or with ``command`` alone when it
    names one (its module is then the only one imported)."""
    parser = argparse.ArgumentParser(
        prog="pusupu",
        description="Emulator of the 6PUS-UPU redundantly actuated parallel robot's control system.")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", required=True)
    from . import commands
    commands.register(sub, command)
    return parser


def main(argv: list[str] | None = None) -> int:
    from pusupu_common.validation import InputError

    from .runs import NotWritten

    argv = sys.argv[1:] if argv is None else argv
    parser = build_parser(argv[0] if argv else None)
    args = parser.parse_args(argv)
    try:
        return int(args.func(args) or 0)
    except InputError as exc:
        # Bad input: say what was wrong and what is allowed, no traceback.
        print(f"pusupu {args.command}: error: {exc}", file=sys.stderr)
        return 2
    except NotWritten as exc:
        # an output that did not fit (a full disk): named, nothing half written, no traceback
        print(f"pusupu {args.command}: the results are incomplete: {exc}", file=sys.stderr)
        return 1


if __name__ == "__main__":
    sys.exit(main())
