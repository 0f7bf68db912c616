"""``pusupu bag repair``: argparse over :func:`pusupu_bag.repair.repair_bag`."""

from __future__ import annotations

import sys

from pusupu_bag.repair import RepairWriteError, repair_bag

from pusupu_common.cli_help import help_texts


def register(sub) -> None:
    p = sub.add_parser("bag", help="bag tools: repair",
                       **help_texts("Tools for the bags pusupu run writes.",
                                    ["pusupu bag repair runs/latest/bag", "pusupu bag repair --help"]))
    tools = p.add_subparsers(dest="bag_command", metavar="TOOL", required=True)
    texts = help_texts("""
        A complete bag from a crashed or truncated one, as ros2 bag reindex and mcap
        recover make it: every message of every intact chunk, bytes unchanged, with
        its topic's type and QoS, in a new bag (BAG-repaired beside BAG unless --out
        or --in-place). The original is changed only with --in-place.""",
                       ["pusupu bag repair runs/latest/bag",
                        "pusupu bag repair runs/latest/bag --out runs/repaired-bag",
                        "pusupu bag repair runs/latest/bag --in-place"],
                       """
        Exit status: 0 repaired (or copied when undamaged), 2 bad input (nothing
        written).""")
    r = tools.add_parser("repair", help="a complete bag from a crashed or truncated one", **texts)
    r.add_argument("bag", metavar="BAG", help="bag directory (metadata.yaml + .mcap) or .mcap file")
    where = r.add_mutually_exclusive_group()
    where.add_argument("--out", metavar="DIR", default=None,
                       help="write the repaired bag into this new or empty folder (default: BAG-repaired beside BAG)")
    where.add_argument("--in-place", action="store_true",
                       help="replace the original bag's .mcap and metadata.yaml with the repaired ones")
    r.set_defaults(func=main)


def main(args) -> int:
    try:
        result = repair_bag(args.bag, args.out, args.in_place)
    except RepairWriteError as exc:
        print(f"pusupu bag repair: error: {exc}", file=sys.stderr)
        return 1
    if result.complete_before:
        print(f"{args.bag}: no damage found; copied as it is")
    for line in result.damage:
        print(f"damaged: {line}")
    for topic, n in sorted(result.counts.items()):
        print(f"  {topic}: {n} messages")
    print(f"repaired bag ({result.message_count} messages): {result.out}")
    return 0
