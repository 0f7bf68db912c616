"""The ``pusupu`` command: one entry point with subcommands, each a verb of :mod:`pusupu.verbs`
(``help_texts``: :mod:`pusupu_common.cli_help`)."""

from __future__ import annotations

import argparse
import sys

from pusupu_common.runs import NotWritten
from pusupu_common.validation import InputError

from pusupu import commands
from pusupu_common.cli_help import help_texts

WHAT = """\
Emulator of the 6PUS-UPU redundantly actuated parallel robot's control system:
the PMAC position loops, the DSP force loop and the plant, as a ROS 2 graph or
in one process, with the papers' examples and comparisons."""

EXAMPLES = ("pusupu run", "pusupu simulate --scenario dou_circle_noise", "pusupu report runs/latest",
            "pusupu run --help")


def build_parser(command: str | None = None) -> argparse.ArgumentParser:
    """The ``pusupu`` parser: with every subcommand, or with ``command`` alone when it
    names one (its module is then the only one imported)."""
    parser = argparse.ArgumentParser(
        prog="pusupu", **help_texts(WHAT, EXAMPLES, "pusupu COMMAND --help: what a command does, its options, "
                                                     "examples."))
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", required=True)
    commands.register(sub, command)
    return parser


def main(argv: list[str] | None = None) -> int:
    """The ``pusupu`` command: ``argv`` (default: the process's) parsed, the subcommand's
    verb called; its exit code (2 for bad input, named on stderr)."""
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
