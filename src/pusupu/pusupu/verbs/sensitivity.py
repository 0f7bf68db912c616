"""``pusupu sensitivity``: argparse over :func:`pusupu_experiments.sensitivity.run_sensitivity`."""

from __future__ import annotations

import sys

from pusupu_experiments import compare, sensitivity
from pusupu_experiments.sensitivity import DEFAULT_SEEDS, QUICK_DURATION_S, summary_counts

from pusupu_common.cli_help import help_texts


def register(sub) -> None:
    texts = help_texts("""
        Which force controller wins as the plant changes: the comparisons of pusupu
        compare over a grid of friction scale x PMAC -> DSP link delay x load-cell
        bandwidth, on paired noise seeds, with 95 % confidence intervals. Writes
        sensitivity.json, a heat map per table and report.md into a new run folder.""",
                       ["pusupu sensitivity --quick --seeds 2",
                        "pusupu sensitivity --friction-scales 1 --delays 1 --bandwidths 50 --seeds 5",
                        "pusupu sensitivity --retune --retune-budget 40"],
                       "Exit status: 0 done, 1 a run faulted (named in report.md), 2 bad input.")
    p = sub.add_parser("sensitivity", help="which force controller wins over friction, link delay and load-cell "
                                           "bandwidth, with confidence intervals", **texts)
    p.add_argument("--friction-scales", default="0,1,2", metavar="LIST",
                   help="factors on the shipped friction, comma-separated (default 0,1,2)")
    p.add_argument("--delays", default="0,1,3", metavar="LIST",
                   help="PMAC -> DSP link delays [control periods], comma-separated (default 0,1,3)")
    p.add_argument("--bandwidths", default="0,200,50", metavar="LIST",
                   help="load-cell bandwidths [Hz], 0 = ideal, comma-separated (default 0,200,50)")
    p.add_argument("--seeds", type=int, default=DEFAULT_SEEDS,
                   help=f"noise seeds per controller and point, paired (default {DEFAULT_SEEDS})")
    p.add_argument("--jobs", type=int, default=1, metavar="N",
                   help="local Dask worker processes (default 1; 0: serially in this process); the numbers "
                        "do not depend on it")
    p.add_argument("--scheduler", default=None, metavar="ADDRESS",
                   help="run on the workers of this running Dask scheduler instead (e.g. tcp://127.0.0.1:8786)")
    p.add_argument("--quick", action="store_true",
                   help=f"only the first {QUICK_DURATION_S:g} s of the circle (smoke test; numbers are not results)")
    p.add_argument("--retune", action="store_true",
                   help="also re-tune the force controllers at the corner plants and the shipped plant "
                        "(long: see --retune-budget)")
    p.add_argument("--retune-budget", type=int, default=200,
                   help="candidates per controller and plant of the re-tuning (default 200, the procedure's)")
    p.add_argument("--out", default=None, help="write into this new or empty folder instead of runs/")
    p.set_defaults(func=main)


def main(args) -> int:
    command = "pusupu sensitivity" + "".join(
        f" {flag} {value}" for flag, value, default in (
            ("--friction-scales", args.friction_scales, "0,1,2"), ("--delays", args.delays, "0,1,3"),
            ("--bandwidths", args.bandwidths, "0,200,50"), ("--seeds", args.seeds, DEFAULT_SEEDS),
            ("--retune-budget", args.retune_budget, 200)) if value != default) \
        + (" --quick" if args.quick else "") + (" --retune" if args.retune else "")
    run_dir, result = sensitivity.run_sensitivity(args.friction_scales, args.delays, args.bandwidths, args.seeds,
                                                  args.jobs, args.quick, args.retune, args.retune_budget, args.out,
                                                  command, args.scheduler, progress=True)
    for table, *_ in compare.TABLES:
        c = summary_counts(result["tables"][table])
        print(f"{table}: new significantly better at {len(c['new_significant'])}, base at "
              f"{len(c['base_significant'])}, not significant at {len(c['not_significant'])}, "
              f"not compared at {len(c['not_compared'])} of {len(result['tables'][table])} points")
    print(f"wall time {result['wall_time_s']:.0f} s; report: {run_dir / 'report.md'}")
    faults = sensitivity.faulted_runs(result)
    if faults:
        print(f"pusupu sensitivity: {len(faults)} run(s) faulted (named in report.md)", file=sys.stderr)
        return 1
    return 0
