"""The ``pusupu`` command: one entry point with subcommands."""

from __future__ import annotations

import argparse
import sys


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="pusupu",
        description="Emulator of the 6PUS-UPU redundantly actuated parallel robot's control system.")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", required=True)
    from . import commands
    commands.register(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    from pusupu_common.validation import InputError

    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return int(args.func(args) or 0)
    except InputError as exc:
        # Bad input: say what was wrong and what is allowed, no traceback.
        print(f"pusupu {args.command}: error: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
