"""``pusupu analyze PATH [PATH ...]``: a graph run's summary and figures, recomputed from its bag.

PATH is a ``pusupu run`` folder (holding ``bag/``; its ``params.yaml`` and
``config/scenario.yaml`` give what the bag does not hold: the scenario, the gains,
the parameters) or a bag folder (``metadata.yaml`` and its ``.mcap`` files, also one
another tool wrote). The results are computed by :mod:`pusupu_bringup.results`, the
code ``pusupu run`` makes its own summary with, and written into a new folder (the
input is never changed): for one PATH ``summary.json`` and the figures; for several,
one subfolder per PATH and a comparison of the chosen ``--keys`` (``comparison.md``,
``comparison.json``). A missing or damaged bag, a folder without ``metadata.yaml``, a
bag without the topics the summary needs (named, with those it has) or an unknown key:
exit 2, nothing written.
"""

from __future__ import annotations

import argparse
import json
import re
from dataclasses import dataclass
from pathlib import Path

from pusupu_common.validation import InputError

from .runs import new_run_dir, write_summary

# E per branch, the position error per axis, the peak branch force
DEFAULT_KEYS = ("branch_force_error_N.mean_abs", "position_error_mm.rms", "max_peak_branch_force_N")
# keys only the live run knows: never in analyze's summary (the README lists them)
LIVE_KEYS = ("nodes", "ros_domain_id", "cpu_s_during_run", "cpu_us_per_step", "wall_time_s", "real_time_factor", "fault",
             "finish_error", "dou_example", "max_abs_diff_vs_inprocess", "startup", "parameters_locked")
# keys only a run folder gives (its params.yaml and scenario copy): absent for a bag alone
RUN_FOLDER_KEYS = ("scenario", "gains", "parameters_at_start", "parameter_changes", "parameters_changed_during_run",
                   "parameter_changes_without_effect")


def register(sub) -> None:
    p = sub.add_parser("analyze", help="recompute a graph run's summary.json and figures from its bag; compare runs",
                       description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("paths", nargs="+", metavar="PATH", help="a pusupu run folder (holding bag/) or a bag folder")
    p.add_argument("--out", default=None, help="write into this new or empty folder instead of runs/")
    p.add_argument("--keys", nargs="+", default=None, metavar="KEY",
                   help="summary keys of the comparison table, dotted for nested ones (default: "
                        + " ".join(DEFAULT_KEYS) + ")")
    p.add_argument("--figures", action=argparse.BooleanOptionalAction, default=True,
                   help="draw the run's figures (default: yes)")
    p.set_defaults(func=main)


@dataclass
class Input:
    """One PATH: its bag folder and, for a run folder, the run folder."""
    path: Path
    bag: Path
    run_dir: Path | None


def resolve_input(path: str) -> Input:
    """A run folder (holding ``bag/``) or a bag folder (holding ``metadata.yaml``)."""
    p = Path(path)
    allowed = "a pusupu run folder (holding bag/) or a bag folder (holding metadata.yaml and .mcap files)"
    if not p.exists():
        raise InputError("PATH", path, allowed + "; it does not exist")
    if not p.is_dir():
        raise InputError("PATH", path, allowed + "; this is a file")
    run_dir = p if (p / "bag").is_dir() else None
    bag = p / "bag" if run_dir is not None else p
    if not (bag / "metadata.yaml").is_file():
        raise InputError(f"bag folder {bag}", "without metadata.yaml",
                         "a rosbag2 bag folder: metadata.yaml beside its .mcap files")
    return Input(p, bag, run_dir)


def analyze_input(inp: Input):
    """The summary of one input and what made it (RunBag, RunContext)."""
    from . import results
    ctx = results.context_from_run_folder(inp.run_dir) if inp.run_dir is not None else results.RunContext()
    rb = results.read_run_bag(inp.bag, ctx, require=True)
    if rb.n_steps == 0:
        raise InputError(f"bag {inp.bag}", "no step with a message on every lockstep topic",
                         "a bag with the steps of a run (from step 0 on)")
    summary = results.summary_from_run_bag(rb, ctx, bag_path="bag" if inp.run_dir is not None
                                           else str(inp.bag.absolute()))
    summary["analyzed_from"] = {"path": str(inp.path.absolute()), "bag": str(inp.bag.absolute()),
                                "context": "run folder (params.yaml, config/scenario.yaml)" if ctx.scenario
                                else "the bag alone"}
    return summary, rb, ctx


def key_value(summary: dict, key: str):
    """The value of a dotted key (``position_error_mm.rms``); KeyError if absent."""
    v = summary
    for part in key.split("."):
        if not isinstance(v, dict) or part not in v:
            raise KeyError(key)
        v = v[part]
    return v


def _leaf_keys(d: dict, prefix: str = "") -> list[str]:
    out = []
    for k, v in d.items():
        if isinstance(v, dict) and v:
            out += _leaf_keys(v, f"{prefix}{k}.")
        elif isinstance(v, (int, float, list)) and not isinstance(v, bool):
            out.append(prefix + k)
    return out


def check_keys(summaries: list[dict], keys: list[str]) -> None:
    """Every key must be a number or a list of numbers in every summary."""
    for key in keys:
        for s in summaries:
            try:
                v = key_value(s, key)
            except KeyError:
                v = None
            ok = isinstance(v, (int, float)) and not isinstance(v, bool) or (
                isinstance(v, list) and all(isinstance(x, (int, float)) for x in v))
            if not ok:
                raise InputError("--keys", key, "summary keys with a number or a list of numbers in every run: "
                                 + ", ".join(sorted(_leaf_keys(s))))


def _columns(key: str, value) -> list[tuple[str, object]]:
    if isinstance(value, list):              # branches and axes are numbered from 1
        return [(f"{key}[{i + 1}]", x) for i, x in enumerate(value)]
    return [(key, value)]


def comparison(labels: list[str], summaries: list[dict], keys: list[str]) -> tuple[str, dict]:
    """The comparison table of ``keys`` (Markdown, and the same as JSON); a list value
    gets a column per element, ``key[1]`` ... (branch or axis 1 ...)."""
    rows = [[c for key in keys for c in _columns(key, key_value(s, key))] for s in summaries]
    header = [name for name, _ in rows[0]]
    for r in rows[1:]:
        if [name for name, _ in r] != header:
            raise InputError("--keys", keys, "keys with the same number of values in every run")
    lines = ["| run | " + " | ".join(header) + " |", "|---|" + "---|" * len(header)]
    for label, r in zip(labels, rows):
        lines.append(f"| {label} | " + " | ".join(f"{v:.6g}" for _, v in r) + " |")
    data = {"keys": list(keys), "columns": header,
            "runs": [{"label": label, "path": s["analyzed_from"]["path"], "values": {k: key_value(s, k) for k in keys}}
                     for label, s in zip(labels, summaries)]}
    return "\n".join(lines) + "\n", data


def _has(summary: dict, keys: list[str]) -> bool:
    try:
        check_keys([summary], keys)
    except InputError:
        return False
    return True


def _labels(inputs: list[Input]) -> list[str]:
    """A folder name per input: ``01-<name>``, ``02-<name>``, ..."""
    width = max(2, len(str(len(inputs))))
    return [f"{i + 1:0{width}d}-" + (re.sub(r"[^A-Za-z0-9_.-]+", "_", inp.path.absolute().name) or "bag")
            for i, inp in enumerate(inputs)]


def main(args) -> int:
    from . import results
    inputs = [resolve_input(p) for p in args.paths]
    keys = list(args.keys or DEFAULT_KEYS)
    several = len(inputs) > 1
    done = []
    for inp in inputs:                       # everything read and checked before anything is written
        summary, rb, ctx = analyze_input(inp)
        done.append((summary, rb if not several else None, ctx))
    summaries = [s for s, _, _ in done]
    if several or args.keys:
        check_keys(summaries, keys)
    labels = _labels(inputs)
    out = new_run_dir("analyze-" + (labels[0][labels[0].index("-") + 1:] if not several else "comparison"), args.out)
    for inp, label, (summary, rb, ctx) in zip(inputs, labels, done):
        folder = out / label if several else out
        folder.mkdir(exist_ok=True)
        if args.figures:
            if rb is None:                   # several runs: read again, one in memory at a time
                rb = results.read_run_bag(inp.bag, ctx, require=True)
            summary["figures"] = results.write_figures(folder, rb, ctx)
        write_summary(folder, summary)
        del rb
    if several:
        table, data = comparison(labels, summaries, keys)
        (out / "comparison.md").write_text(table)
        (out / "comparison.json").write_text(json.dumps(data, indent=2) + "\n")
        print(table, end="")
    else:
        s = summaries[0]
        table, _ = comparison([s.get("scenario") or inputs[0].bag.name], summaries, keys) if _has(s, keys) else ("", 0)
        print(f"{s.get('scenario') or inputs[0].bag}: {s['steps']['in_bag']} steps from the bag")
        print(table, end="")
    print(f"analysis folder: {out}")
    return 0
