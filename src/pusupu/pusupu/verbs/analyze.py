"""``pusupu analyze``: argparse over :func:`pusupu_analysis.analyze.analyze_runs`."""

from __future__ import annotations

import argparse
import sys

from pusupu_analysis.analyze import DEFAULT_KEYS, analyze_runs

from pusupu_common.cli_help import help_texts


def register(sub) -> None:
    texts = help_texts("""
        Recompute a run's summary.json and figures into a new folder (the input is
        never changed): a pusupu run folder or a bag folder (also one another tool
        wrote) from its bag, a pusupu simulate folder from its signals.npz.
        Several PATHs: one subfolder each and a comparison table of --keys
        (comparison.md, comparison.json).""",
                       ["pusupu analyze runs/latest",
                        "pusupu analyze runs/A runs/B --keys duration_s --no-figures"],
                       """
        Exit status: 0 done, 2 bad input (a missing or damaged bag, an unknown key;
        nothing written).""")
    p = sub.add_parser("analyze", help="recompute a graph run's summary.json and figures from its bag; compare runs",
                       **texts)
    p.add_argument("paths", nargs="+", metavar="PATH", help="a pusupu run folder (holding bag/), a bag folder or a pusupu simulate folder (signals.npz)")
    p.add_argument("--out", default=None, help="write into this new or empty folder instead of runs/")
    p.add_argument("--keys", nargs="+", default=None, metavar="KEY",
                   help="summary keys of the comparison table, dotted for nested ones (default: "
                        + " ".join(DEFAULT_KEYS) + ")")
    p.add_argument("--figures", action=argparse.BooleanOptionalAction, default=True,
                   help="draw the run's figures (default: yes)")
    p.set_defaults(func=main)


def main(args) -> int:
    result = analyze_runs(args.paths, args.out, args.keys, args.figures)
    if len(result.summaries) == 1:
        s = result.summaries[0]
        if result.source == "signals.npz":
            print(f"{s['scenario']}: {result.steps} steps from signals.npz")
        else:
            print(f"{s.get('scenario') or result.bags[0]}: {result.steps} steps from the bag")
    print(result.table, end="")
    print(f"analysis folder: {result.folder}")
    for line in result.problems:
        print(f"pusupu analyze: {line}", file=sys.stderr)
    return result.exit_code
