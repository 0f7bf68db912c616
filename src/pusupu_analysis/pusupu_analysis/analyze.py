"""A run's summary and figures, recomputed from its signals (``pusupu analyze``): :func:`analyze_runs`.

PATH is a ``pusupu run`` folder (holding ``bag/``; its ``params.yaml`` and
``config/scenario.yaml`` give what the bag does not hold: the scenario, the gains,
the parameters), a bag folder (``metadata.yaml`` and its ``.mcap`` files, also one
another tool wrote) or a ``pusupu simulate`` folder of a robot scenario (its
``signals.npz``, with the scenario, controllers, noise and gains its ``summary.json``
names). The results are computed by :mod:`pusupu_analysis.results` and
:func:`~pusupu_analysis.run_record.robot_summary`, the code ``pusupu run`` and ``pusupu
simulate`` make their own summaries with, and written into a new folder (the input is
never changed): for one PATH ``summary.json`` and the figures; for several, one
subfolder per PATH and a comparison of the chosen ``--keys`` (``comparison.md``,
``comparison.json``). A missing or damaged bag, a folder that is none of the three, a
bag without the topics the summary needs (named, with those it has) or an unknown key:
exit 2, nothing written.
"""

from __future__ import annotations

import json
import re
import zipfile
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from pusupu_common import contract
from pusupu_common.runs import Writes, new_run_dir, write_summary, write_text
from pusupu_common.validation import InputError

from pusupu_analysis.run_record import RunRecord, robot_summary, write_robot_figures
from pusupu_analysis.run_signals import load_summary

# E per branch, the position error per axis, the peak branch force
DEFAULT_KEYS = ("branch_force_error_N.mean_abs", "position_error_mm.rms", "max_peak_branch_force_N")
# keys only the live run knows: never in analyze's summary (the graph contract's)
LIVE_KEYS = contract.LIVE_SUMMARY_KEYS
# keys only a run folder gives (its params.yaml and scenario copy): absent for a bag alone
RUN_FOLDER_KEYS = ("scenario", "gains", "parameters_at_start", "parameter_changes", "parameters_changed_during_run",
                   "parameter_changes_without_effect")
# what a pusupu simulate folder's summary.json gives besides its signals.npz (the facts
# the signals do not hold; robot_summary recomputes every number from the signals)
SIMULATE_FACTS = ("scenario", "kind", "position_controller", "force_controller", "redundant", "distribution",
                  "control_rate_hz", "load_cell_noise_std_N", "plant_substeps", "following_error_level", "gains",
                  "load_cell_clipped_readings", "link")


ALLOWED_PATHS = ("a pusupu run folder (holding bag/), a bag folder (holding metadata.yaml and .mcap files) or a "
                 "pusupu simulate folder of a robot scenario (holding signals.npz and summary.json)")


@dataclass
class Input:
    """One PATH: its bag folder and, for a run folder, the run folder; for a ``pusupu
    simulate`` folder, no bag and its ``signals.npz``."""
    path: Path
    bag: Path | None
    run_dir: Path | None
    signals: Path | None = None


def resolve_input(path: str) -> Input:
    """A run folder (holding ``bag/``), a bag folder (holding ``metadata.yaml``) or a
    simulate folder (holding ``signals.npz``)."""
    p = Path(path)
    if not p.exists():
        raise InputError("PATH", path, ALLOWED_PATHS + "; it does not exist")
    if not p.is_dir():
        raise InputError("PATH", path, ALLOWED_PATHS + "; this is a file")
    if not (p / "bag").is_dir() and (p / "signals.npz").is_file():
        return Input(p, None, p, p / "signals.npz")
    run_dir = p if (p / "bag").is_dir() else None
    bag = p / "bag" if run_dir is not None else p
    if not (bag / "metadata.yaml").is_file():
        if run_dir is None and (p / "summary.json").is_file():
            raise InputError("PATH", path, ALLOWED_PATHS + "; this folder has a summary.json but neither bag/ "
                             "nor signals.npz (pusupu dou, compare, sensitivity and single-axis runs have no "
                             "signals to analyse)")
        raise InputError(f"bag folder {bag}", "without metadata.yaml",
                         "a rosbag2 bag folder: metadata.yaml beside its .mcap files (PATH: " + ALLOWED_PATHS + ")")
    return Input(p, bag, run_dir)


def _fact(summary: dict, key: str, kinds: tuple, where: str):
    v = summary.get(key)
    if key not in summary or not isinstance(v, kinds) or isinstance(v, bool) and bool not in kinds:
        raise InputError(f"key '{key}' of summary.json", v if key in summary else "missing",
                         "what pusupu simulate writes there (" + "/".join(k.__name__ for k in kinds) + ")", where)
    return v


def simulate_record(inp: Input):
    """A ``pusupu simulate`` folder read back: its :class:`RunRecord` (``signals.npz``)
    and summary (``summary.json``); InputError for a single-axis run, a summary without
    the facts analyze needs (:data:`SIMULATE_FACTS`) or signals that are not a robot
    run's."""
    summary = load_summary(inp.path)
    where = str(inp.path / "summary.json")
    if summary.get("kind") != "robot":
        raise InputError("kind of summary.json", summary.get("kind"), "'robot' (analyze recomputes a robot "
                         "run's summary; a single-axis run has its own metrics)", where)
    _fact(summary, "scenario", (str,), where)
    _fact(summary, "position_controller", (str,), where)
    _fact(summary, "force_controller", (str,), where)
    _fact(summary, "redundant", (bool,), where)
    _fact(summary, "distribution", (str,), where)
    _fact(summary, "control_rate_hz", (int, float), where)
    _fact(summary, "load_cell_noise_std_N", (int, float), where)
    names = [f for f in RunRecord.__dataclass_fields__ if f not in ("wall_time_s", "meta")]
    try:
        with np.load(inp.signals, allow_pickle=False) as npz:
            missing = [n for n in names if n not in npz.files]
            if missing:
                raise InputError(f"signals.npz {inp.signals}", "without " + ", ".join(missing),
                                 "the signals of a pusupu simulate run of a robot scenario: " + ", ".join(names))
            arrays = {n: np.asarray(npz[n], dtype=float) for n in names}
    except (OSError, ValueError, EOFError, zipfile.BadZipFile) as exc:
        raise InputError(f"signals.npz {inp.signals}", type(exc).__name__,
                         f"a numpy .npz archive as pusupu simulate writes it ({exc})") from None
    n = len(arrays["t_s"])
    bad = [k for k, a in arrays.items() if a.shape[:1] != (n,)]
    if n < 2 or bad:
        raise InputError(f"signals.npz {inp.signals}", f"{n} steps" + (f", {', '.join(bad)} of another length"
                                                                        if bad else ""),
                         "one row per control step in every signal, at least 2 steps")
    record = RunRecord(**arrays, meta={"n_substeps": summary.get("plant_substeps"),
                                       "following_error": summary.get("following_error_level", "OK"),
                                       "load_cell_clipped": summary.get("load_cell_clipped_readings"),
                                       "link": summary.get("link")})
    return record, summary


def analyze_simulate(inp: Input):
    """The summary of a ``pusupu simulate`` folder: every number recomputed from its
    signals by :func:`robot_summary` (the one ``simulate`` wrote it with), the facts from
    its summary, the live-only keys left out; and the record (for the figures)."""
    # the bag readers (mcap, pusupu_bag), which a simulate folder and pusupu analyze --help do not need
    from pusupu_analysis.results import ScenarioFacts  # lazy: 0.42 s (median of 3, timed after this module)
    record, old = simulate_record(inp)
    facts = ScenarioFacts(name=old["scenario"], redundant=old["redundant"], distribution=old["distribution"],
                          control_rate_hz=old["control_rate_hz"])
    summary = robot_summary(record, facts, old["position_controller"], old["force_controller"],
                            old["load_cell_noise_std_N"])
    for k in LIVE_KEYS:
        summary.pop(k, None)
    summary["engine"] = old.get("engine", "in_process")
    if "gains" in old:
        summary["gains"] = old["gains"]
    summary["analyzed_from"] = {"path": str(inp.path.absolute()), "signals": str(inp.signals.absolute()),
                                "context": "simulate folder (signals.npz, the facts of summary.json: "
                                           + ", ".join(SIMULATE_FACTS) + ")"}
    return summary, record, f"{old['position_controller']} + {old['force_controller']}"


def analyze_input(inp: Input):
    """The summary of one input and what made it (RunBag, RunContext; for a simulate
    folder, its RunRecord and the figures' label)."""
    from pusupu_analysis import results  # lazy: the bag readers, 0.42 s (see analyze_simulate)
    if inp.signals is not None:
        return analyze_simulate(inp)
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


@dataclass
class AnalyzeResult:
    """What :func:`analyze_runs` wrote: ``folder`` (the new analysis folder), one summary
    per input (``summaries``, in the inputs' order, each written to ``folder`` or, for
    several, to ``folder/<label>``: ``labels``), the comparison ``table`` (Markdown, empty
    for one input whose summary lacks the keys), ``steps`` (of the one input; 0 for
    several) and where they came from (``source``: ``"signals.npz"`` or ``"bag"``),
    ``problems`` (files not written, in words), ``bags`` (each input's bag folder, None
    for a simulate folder) and ``exit_code`` (0, or 1 when a file is
    missing)."""

    folder: Path
    summaries: list[dict]
    labels: list[str]
    table: str
    steps: int = 0
    source: str = "bag"
    problems: list[str] = field(default_factory=list)
    bags: list[Path | None] = field(default_factory=list)

    @property
    def exit_code(self) -> int:
        return 1 if self.problems else 0


def analyze_runs(paths: list[str | Path], out: str | Path | None = None, keys: list[str] | None = None,
                 figures: bool = True) -> AnalyzeResult:
    """Recompute the summary and figures of each of ``paths`` (``pusupu analyze``): a
    ``pusupu run`` folder, a bag folder or a ``pusupu simulate`` folder of a robot
    scenario, each read and checked before anything is written (InputError otherwise).
    ``out``: a new or empty folder (default: a new one under the runs root); ``keys``:
    the summary keys of the comparison table, dotted for nested ones (default
    :data:`DEFAULT_KEYS`); ``figures``: draw each run's figures."""
    from pusupu_analysis import results  # lazy: the bag readers, 0.42 s (see analyze_simulate)
    if isinstance(paths, (str, Path)) or not paths:
        raise InputError("paths", paths, "a list of one or more run or bag folders")
    inputs = [resolve_input(str(p)) for p in paths]
    key_list = list(keys or DEFAULT_KEYS)
    several = len(inputs) > 1
    done = []
    for inp in inputs:                       # everything read and checked before anything is written
        summary, rb, ctx = analyze_input(inp)
        done.append((summary, rb if not several else None, ctx))
    summaries = [s for s, _, _ in done]
    if several or keys:
        check_keys(summaries, key_list)
    labels = _labels(inputs)
    folder = new_run_dir("analyze-" + (labels[0][labels[0].index("-") + 1:] if not several else "comparison"), out)
    writes = Writes()                        # a file that does not fit: the others still written, all named
    for inp, label, (summary, rb, ctx) in zip(inputs, labels, done):
        sub = folder / label if several else folder
        sub.mkdir(exist_ok=True)
        lost = len(writes.lost)
        if figures:
            if inp.signals is not None:      # a simulate folder: its record, and the label simulate gave
                if rb is None:
                    rb, _ = simulate_record(inp)
                summary["figures"] = writes(write_robot_figures, sub, rb, ctx) or []
            else:
                if rb is None:               # several runs: read again, one in memory at a time
                    rb = results.read_run_bag(inp.bag, ctx, require=True)
                summary["figures"] = writes(results.write_figures, sub, rb, ctx) or []
        if len(writes.lost) > lost:
            summary["files_not_written"] = [p.name for p in writes.lost[lost:]]
        writes(write_summary, sub, summary)
        del rb
    steps, source = 0, "bag"
    if several:
        table, data = comparison(labels, summaries, key_list)
        writes(write_text, folder / "comparison.md", table)
        writes(write_text, folder / "comparison.json", json.dumps(data, indent=2) + "\n")
    else:
        s = summaries[0]
        table = comparison([s.get("scenario") or inputs[0].bag.name], summaries, key_list)[0] \
            if _has(s, key_list) else ""
        if inputs[0].signals is not None:
            steps, source = len(done[0][1].t_s), "signals.npz"
        else:
            steps = s["steps"]["in_bag"]
    return AnalyzeResult(folder=folder, summaries=summaries, labels=labels, table=table, steps=steps, source=source,
                         problems=[writes.message()] if writes.lost else [], bags=[inp.bag for inp in inputs])
