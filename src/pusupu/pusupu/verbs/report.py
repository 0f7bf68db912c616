"""``pusupu report``: argparse over :func:`pusupu_analysis.report.write_report`."""

from __future__ import annotations

from pusupu_analysis.report import DEFAULT_MAX_POINTS, write_report

from pusupu_common.cli_help import help_texts


def register(sub) -> None:
    texts = help_texts("""
        One self-contained HTML file of one or more run folders (pusupu run or pusupu
        simulate): per run its summary tables, the papers' numbers and interactive
        plots of the following errors and branch forces; several runs are compared.
        The file opens offline in any browser.""",
                       ["pusupu report runs/latest", "pusupu report runs/A runs/B --out comparison.html"])
    p = sub.add_parser("report", help="one self-contained HTML report (tables, interactive plots) of run folders",
                       **texts)
    p.add_argument("run_dirs", nargs="+", metavar="RUN_DIR", help="run folders; several are compared")
    p.add_argument("--out", default=None, metavar="FILE",
                   help="a new HTML file (an existing one is never overwritten; default RUN_DIR/report.html, "
                        "report-2.html, ... when it exists, or a new runs/ folder for several runs)")
    p.add_argument("--max-points", type=int, default=DEFAULT_MAX_POINTS, metavar="N",
                   help=f"at most N points per plotted trace (min/max envelope; default {DEFAULT_MAX_POINTS})")
    p.set_defaults(func=main)


def main(args) -> int:
    path = write_report(args.run_dirs, args.out, args.max_points)
    print(f"report: {path} ({path.stat().st_size / 1e6:.1f} MB)")
    return 0
