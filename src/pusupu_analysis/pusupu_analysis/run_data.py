"""A run's outcome and its signals as arrays: :class:`RunResult` (what a run left: its
folder, summary and exit code), :func:`load_run` (a run folder of either engine, or a
bag folder, as a :class:`RunData`: per-signal numpy arrays on one time vector ``t_s``,
SI units :data:`UNITS`), :func:`to_dataframe` (a pandas DataFrame of it) and
:func:`markdown_table`."""

from __future__ import annotations

import os
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from pusupu_common.contract import POSE_COMPONENTS, UNITS
from pusupu_common.validation import InputError

from pusupu_analysis.run_signals import load_bag_signals, load_signals, load_summary

__all__ = ["RunResult", "RunData", "load_run", "to_dataframe", "markdown_table", "run_result", "UNITS",
           "POSE_COMPONENTS"]


@dataclass
class RunResult:
    """What a run left: its folder and summary, and how it ended.

    ``exit_code``: the command's (0 complete, 1 fault, 3 complete but a node's parameters
    were changed while it ran, 128 + N stopped by signal N);
    ``fault``: the summary's ``fault`` (None when there was none); ``bag``: the bag folder
    (graph runs); ``figures``: the PNG files; ``problems``: what went wrong besides a
    fault, in words (a file that could not be written, a run stopped before its summary).
    """

    run_dir: Path
    summary: dict
    exit_code: int
    bag: Path | None = None
    figures: list[Path] = field(default_factory=list)
    fault: dict | None = None
    problems: list[str] = field(default_factory=list)

    @property
    def ok(self) -> bool:
        """Complete: exit code 0 and no fault."""
        return self.exit_code == 0 and self.fault is None

    def load(self) -> "RunData":
        """The run's signals (:func:`load_run`)."""
        return load_run(self.run_dir)

def run_result(run_dir: str | os.PathLike, exit_code: int, problems: list[str] | None = None,
               summary: dict | None = None) -> RunResult:
    """The :class:`RunResult` of the run in ``run_dir`` from its ``summary.json`` (or
    ``summary`` when given; none at all, for a run killed before it wrote one: empty)."""
    run_dir = Path(run_dir)
    if summary is None:
        try:
            summary = load_summary(run_dir)
        except InputError:             # killed before it could write one
            summary = {}
    bag = run_dir / "bag"
    return RunResult(run_dir=run_dir, summary=summary, exit_code=int(exit_code), bag=bag if bag.is_dir() else None,
                     figures=[run_dir / f for f in summary.get("figures") or []], fault=summary.get("fault"),
                     problems=list(problems or []))


# the unit of every signal and the pose's component names: the contract's tables


@dataclass(eq=False)
class RunData(Mapping):
    """The signals of one run, one row per control step on the time vector ``t_s`` [s]:
    ``data["branch_force_N"]`` is an (n, 6) array [N], branches 1-6 in columns 0-5 (axes
    1-5 for ``position_error_m`` and ``speed_command_rad_s``; ``pose`` is x, y, z [m],
    alpha, beta, gamma [rad]). Units: :data:`UNITS`, :meth:`unit`. A signal the run does
    not carry is absent (a graph run has no true slider positions)."""

    t_s: np.ndarray
    signals: dict[str, np.ndarray]
    summary: dict
    source: Path

    def __getitem__(self, name: str) -> np.ndarray:
        if name == "t_s":
            return self.t_s
        if name not in self.signals:
            raise KeyError(f"{name!r}: this run has " + ", ".join(self.signals))
        return self.signals[name]

    def __iter__(self):
        return iter(self.signals)

    def __len__(self) -> int:
        return len(self.signals)

    def time(self, name: str) -> np.ndarray:
        """The time vector of ``name`` [s] (every signal is sampled once per control step)."""
        self[name]
        return self.t_s

    def unit(self, name: str) -> str | tuple[str, ...]:
        """The unit of signal ``name`` (:data:`UNITS`; a tuple, one per component, for ``pose``)."""
        return UNITS[name]

    def to_dataframe(self):
        """This run as a pandas DataFrame (:func:`to_dataframe`)."""
        return to_dataframe(self)


def load_run(path: str | os.PathLike) -> RunData:
    """The signals of ``path`` as a :class:`RunData`: a run folder (``pusupu simulate``:
    ``signals.npz``; ``pusupu run``: its bag) or a bag folder (inside a run folder: that
    run's; alone: read as a lockstep bag whose control rate is that of its stamps), by
    ``run_signals.load_signals``. InputError for a folder that is neither."""
    p = Path(path)
    if (p / "summary.json").is_file():
        run_dir = p
    elif (p / "metadata.yaml").is_file() or list(p.glob("*.mcap")):
        if (p.parent / "summary.json").is_file() and (p.parent / "bag").resolve() == p.resolve():
            run_dir = p.parent
        else:
            arrays, rate = load_bag_signals(p)
            return _run_data(arrays, {"control_rate_hz": rate, "realtime_mode": False}, p)
    else:
        raise InputError("run", str(p), "a run folder (with summary.json) or a bag folder (metadata.yaml, *.mcap)")
    return _run_data(load_signals(run_dir), load_summary(run_dir), run_dir)


def _run_data(arrays: dict, summary: dict, source: Path) -> RunData:
    arrays = dict(arrays)
    t = arrays.pop("t_s")
    return RunData(t_s=t, signals=arrays, summary=summary, source=Path(source))


def _columns(name: str, values: np.ndarray) -> list[tuple[str, np.ndarray, str]]:
    unit = UNITS.get(name, "")
    if values.ndim == 1:
        return [(name, values, unit)]
    labels = POSE_COMPONENTS if name == "pose" else [str(i + 1) for i in range(values.shape[1])]
    units = unit if isinstance(unit, tuple) else (unit,) * values.shape[1]
    return [(f"{name}[{lab}]", values[:, i], u) for i, (lab, u) in enumerate(zip(labels, units))]


def to_dataframe(run: "RunResult | RunData | Mapping | str | os.PathLike"):
    """A pandas DataFrame of a run's signals: of a :class:`RunResult` (what :func:`simulate`
    and :func:`run_graph` return), a :class:`RunData`, a path for :func:`load_run`, or
    signals already loaded (a mapping of arrays with ``t_s``, as
    ``run_signals.load_signals`` gives them). Index ``t_s`` [s], one column per scalar
    signal (``load_cell_N``) and per component of a vector (``branch_force_N[1]`` ..
    ``branch_force_N[6]``, branches and axes numbered from 1; ``pose[x]`` ..
    ``pose[gamma]``); ``frame.attrs["units"]`` maps every column to its unit."""
    import pandas as pd        # lazy: pandas costs ~2 s of imports (measured under load), only a DataFrame needs it
    data = _run_data_of(run)
    cols: dict[str, np.ndarray] = {}
    units: dict[str, str] = {}
    for name, values in data.signals.items():
        for col, v, u in _columns(name, np.asarray(values)):
            cols[col], units[col] = v, u
    frame = pd.DataFrame(cols, index=pd.Index(data.t_s, name="t_s"))
    frame.attrs["units"] = units
    frame.attrs["source"] = str(data.source)
    return frame


def _run_data_of(run) -> RunData:
    """``run`` as a RunData: a RunData, a RunResult's run, a path, or a mapping of arrays."""
    if isinstance(run, RunData):
        return run
    if isinstance(run, RunResult):
        return run.load()
    if isinstance(run, (str, os.PathLike)):
        return load_run(run)
    if isinstance(run, Mapping) and "t_s" in run:
        arrays = {str(k): np.asarray(v) for k, v in run.items()}
        t = arrays["t_s"]
        bad = [k for k, v in arrays.items() if v.ndim not in (1, 2) or len(v) != len(t)]
        if t.ndim != 1 or bad:
            raise InputError("run signals", ", ".join(bad) or "t_s",
                             f"arrays of one row per step of t_s ({len(t)} steps), 1 or 2 dimensions")
        return _run_data(arrays, {}, Path("<signals>"))      # no folder: given in memory
    raise InputError("run", type(run).__name__, "a RunResult, a RunData, a path of a run or bag folder, or a "
                     "mapping of signal arrays with 't_s'")


def markdown_table(frame, float_format: str = "{:.3f}") -> str:
    """``frame`` (a pandas DataFrame) as a Markdown table, the index as the first column,
    each float cell formatted by ``float_format``, ``|`` escaped."""
    def cell(v) -> str:
        if isinstance(v, (float, np.floating)):
            return float_format.format(v)
        return str(v).replace("|", "\\|")
    head = [cell(frame.index.name or "")] + [cell(str(c)) for c in frame.columns]
    lines = ["| " + " | ".join(head) + " |", "|" + "|".join("---" for _ in head) + "|"]
    for row in frame.itertuples(name=None):        # each column keeps its own type
        lines.append("| " + " | ".join(cell(v) for v in row) + " |")
    return "\n".join(lines) + "\n"
