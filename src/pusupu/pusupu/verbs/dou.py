"""``pusupu dou``: argparse over :func:`pusupu_sim.dou_example.run_dou_example`."""

from __future__ import annotations

from pathlib import Path

from pusupu_sim.dou_example import run_dou_example

from pusupu_common.cli_help import help_texts


def register(sub) -> None:
    texts = help_texts("""
        Dou et al.'s numerical example (Dou 2014, section 3.2, Figs. 3 and 4), no
        control loop: the platform runs once round the 200 mm circle, and at every
        sample the inverse dynamics and three force distributions (non-redundant,
        weighted least squares, minimax). Prints the peak branch forces; writes
        peak_forces.txt, the figures and summary.json into a new run folder.""",
                       ["pusupu dou", "pusupu dou --dt 0.0005 --out runs/dou"])
    p = sub.add_parser("dou", help="Dou's numerical example", **texts)
    p.add_argument("--out", metavar="DIR", default=None,
                   help="write into this (new or empty) folder instead of a new runs/<stamp>-dou")
    p.add_argument("--geometry", metavar="PATH", default=None,
                   help="geometry YAML with the keys of the shipped geometry_default.yaml")
    p.add_argument("--dt", type=float, default=0.001, help="sample period [s] (default 0.001)")
    p.set_defaults(func=main)


def main(args) -> int:
    summary = run_dou_example(args.out, args.geometry, args.dt)
    print((Path(summary["run_dir"]) / "peak_forces.txt").read_text(), end="")
    print(f"run folder: {summary['run_dir']}")
    return 0
