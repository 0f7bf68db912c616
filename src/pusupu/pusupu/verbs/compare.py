"""``pusupu compare``: argparse over :func:`pusupu_experiments.compare.run_compare`."""

from __future__ import annotations

import sys

from pusupu_experiments import cluster
from pusupu_experiments.compare import (CONDITIONS, DEFAULT_NOISE_STD_N, ENGINES, QUICK_DURATION_S, TABLES,
                                        compare_exit_code, run_compare)

from pusupu_common.cli_help import help_texts


def register(sub) -> None:
    texts = help_texts("""
        Wen et al.'s force-controller comparisons on the Dou circle, each without and
        with load-cell noise: Table III, PI against fuzzy-PID under the three-loop
        position controller; Table IV, fuzzy-PID against FOFPID under the 2-DOF IMC.
        Writes report.md (the tables beside the paper's numbers), compare.json and
        figures into a new run folder.""",
                       ["pusupu compare --quick", "pusupu compare --seeds 5 --jobs 2", "pusupu compare --engine graph"],
                       """
        Per branch E = mean |F - F_ref| [N]; with --seeds N (N >= 2) the mean over N
        paired noise seeds with its 95 % interval and a paired t-test per ranking.
        Exit status: 0 done, 1 a run faulted (named in the report), 2 bad input,
        128+N stopped by signal N (a partial report names the missing runs).""")
    p = sub.add_parser("compare", help="Wen's Tables III and IV: force controllers compared on the Dou circle",
                       **texts)
    p.add_argument("--out", default=None, help="write into this new or empty folder instead of runs/")
    p.add_argument("--noise-std", type=float, default=DEFAULT_NOISE_STD_N, metavar="N",
                   help=f"load-cell noise of the noisy runs, 1 sigma [N] (default {DEFAULT_NOISE_STD_N:g})")
    p.add_argument("--quick", action="store_true",
                   help=f"only the first {QUICK_DURATION_S:g} s of the circle, on either engine "
                        "(smoke test; numbers are not results)")
    p.add_argument("--engine", choices=ENGINES, default="in_process",
                   help="in_process (default): the in-process engine; graph: each run a pusupu run of the "
                        "ROS 2 graph, one after another, in its own subfolder with its bag")
    p.add_argument("--seeds", type=int, default=1, metavar="N",
                   help="run every noisy cell with N load-cell noise seeds (1, 2, .., N) and report the mean "
                        "E with its 95 %% confidence interval and a paired t-test per ranking (default 1)")
    p.add_argument("--jobs", type=int, default=1,
                   help="local Dask worker processes for the in_process runs (numbers unchanged; default 1; "
                        "0: serially in this process); the graph engine runs one at a time")
    p.add_argument("--scheduler", default=None, metavar="ADDRESS",
                   help="run the in_process runs on the workers of this running Dask scheduler "
                        "(e.g. tcp://127.0.0.1:8786) instead of a local cluster")
    p.set_defaults(func=main)


def main(args) -> int:
    command = ("pusupu compare" + (" --quick" if args.quick else "")
               + (f" --engine {args.engine}" if args.engine != "in_process" else "")
               + (f" --noise-std {args.noise_std:g}" if args.noise_std != DEFAULT_NOISE_STD_N else "")
               + (f" --seeds {args.seeds}" if args.seeds != 1 else ""))
    # the in-process runs' bar always (it is one line per finished run when stderr is a file);
    # a graph run's progress only on a terminal, as pusupu run
    try:
        run_dir, result = run_compare(args.noise_std, args.quick, args.out, args.jobs, command, args.engine,
                                      progress=args.engine == "in_process" or sys.stderr.isatty(),
                                      seeds=args.seeds, scheduler=args.scheduler)
    except cluster.JobFailed as exc:
        print(f"pusupu compare: error: {exc}", file=sys.stderr)
        return 1
    for table, pos, base, new in TABLES:
        for cond in CONDITIONS:
            c = result["tables"][table][cond]
            if "not_compared" in c:
                print(f"{table} {cond}: {c['verdict']}")
                continue
            print(f"{table} {cond}: E6 {base} {c['E_base_N'][5]:.2f} N, {new} {c['E_new_N'][5]:.2f} N; "
                  f"{c['verdict']}")
    print(f"wall time {result['wall_time_s']:.0f} s; report: {run_dir / 'report.md'}", file=sys.stdout)
    if result["stopped"]:
        print(f"pusupu compare: stopped by {result['stopped']['signal']}; partial report, missing: "
              + ", ".join(result["missing"]), file=sys.stderr)
    elif result["faults"]:
        print("pusupu compare: " + "; ".join(f"{k}: {m}" for k, m in result["faults"].items()), file=sys.stderr)
    return compare_exit_code(result)
