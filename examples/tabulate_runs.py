"""Load two (or more) runs or bags and tabulate them as Markdown.

    ./with-venv python examples/tabulate_runs.py RUN_OR_BAG RUN_OR_BAG [...] [--out DIR]

Each argument is a run folder (``pusupu simulate`` or ``pusupu run``) or a bag folder.
Each is loaded with ``pusupu.load_run`` into a pandas DataFrame (``pusupu.to_dataframe``),
and its row is computed from the signals alone: steps and duration, Wen eq. 31's E per
branch (mean |F_i - F_ref,i| [N]), the largest |F_i| (peak F [N]) and the largest RMS following
error of axes 1-5 [mm]. The table is printed and saved as ``<out>/runs.md`` and
``<out>/runs.csv``.
"""
from __future__ import annotations

import argparse
import sys

import pandas as pd

import pusupu
from pusupu_common.runs import new_run_dir


def row(frame: pd.DataFrame) -> dict:
    """One run's figures from its DataFrame (columns ``branch_force_N[1]`` ...)."""
    out = {"steps": len(frame), "duration [s]": float(frame.index[-1] - frame.index[0])}
    for i in range(1, 7):
        out[f"E{i} [N]"] = (frame[f"branch_force_N[{i}]"] - frame[f"branch_force_reference_N[{i}]"]).abs().mean()
    out["peak F [N]"] = frame.filter(like="branch_force_N[").abs().to_numpy().max()
    errors_mm = frame.filter(like="position_error_m[") * 1e3
    out["max RMS error [mm]"] = float(((errors_mm ** 2).mean() ** 0.5).max())
    return out


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("runs", nargs="+", metavar="RUN_OR_BAG", help="run folders or bag folders (two or more)")
    parser.add_argument("--out", default=None, help="a new or empty folder (default: a new one under runs/)")
    args = parser.parse_args(argv)
    if len(args.runs) < 2:
        parser.error("give two or more runs or bags")
    try:
        frames = {path: pusupu.to_dataframe(pusupu.load_run(path)) for path in args.runs}
        out = new_run_dir("example-tabulate-runs", args.out)
    except pusupu.InputError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    table = pd.DataFrame({path: row(frame) for path, frame in frames.items()}).T
    table.index.name = "run"
    table["steps"] = table["steps"].astype(int)
    text = pusupu.markdown_table(table, "{:.3f}")
    (out / "runs.md").write_text(text)
    table.to_csv(out / "runs.csv")
    print(text, end="")
    print(f"output folder: {out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
