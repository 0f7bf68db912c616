"""Compare two force controllers on one scenario, in process, and print E per branch.

    ./with-venv python examples/compare_force_controllers.py [--scenario dou_circle]
        [--controllers pi fofpid] [--position-controller imc] [--out DIR]

Each controller runs with ``pusupu.simulate`` (the in-process engine, as ``pusupu
simulate`` does) into ``<out>/<controller>/``; the table (Wen eq. 31's E per branch,
mean |F_i - F_ref,i| [N], and the change from the first controller to the second) is
printed and saved as ``<out>/table.md``.
"""
from __future__ import annotations

import argparse
import sys

import pandas as pd

import pusupu
from pusupu_common.runs import new_run_dir


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--scenario", default="dou_circle", help="a shipped scenario name or a YAML file")
    parser.add_argument("--controllers", nargs=2, default=["pi", "fofpid"], choices=pusupu.FORCE_CONTROLLERS,
                        metavar="NAME", help="the two force controllers (default pi fofpid)")
    parser.add_argument("--position-controller", default="imc", choices=pusupu.POSITION_CONTROLLERS)
    parser.add_argument("--out", default=None, help="a new or empty folder (default: a new one under runs/)")
    args = parser.parse_args(argv)
    try:
        out = new_run_dir("example-compare-force-controllers", args.out)
        results = {c: pusupu.simulate(args.scenario, position_controller=args.position_controller,
                                      force_controller=c, out=out / c) for c in args.controllers}
    except pusupu.InputError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    base, new = args.controllers
    table = pd.DataFrame({f"E {c} [N]": r.summary["branch_force_error_N"]["mean_abs"] for c, r in results.items()},
                         index=pd.Index(range(1, 7), name="branch"))
    table[f"change {base} -> {new} [%]"] = 100.0 * (table[f"E {new} [N]"] / table[f"E {base} [N]"] - 1.0)
    text = (f"Scenario {args.scenario}, positions {args.position_controller}: E per branch\n\n"
            + pusupu.markdown_table(table, "{:.3f}"))
    (out / "table.md").write_text(text)
    print(text, end="")
    faults = [c for c, r in results.items() if not r.ok]
    for c in faults:
        print(f"{c}: {results[c].fault}", file=sys.stderr)
    print(f"output folder: {out}")
    return 1 if faults else 0


if __name__ == "__main__":
    sys.exit(main())
