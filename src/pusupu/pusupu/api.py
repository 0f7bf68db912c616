"""The Python API for scripts: ``import pusupu.api as pusupu``.

* :func:`simulate` runs a scenario on the in-process engine (what ``pusupu simulate``
  does, in this process) and :func:`run_graph` on the ROS 2 graph (``pusupu run`` in a
  child process); both return a :class:`RunResult` (summary, run folder, bag, figures,
  exit code, fault).
* A scenario is a shipped name (``"dou_circle"``), a path to a YAML file, or a dict of the
  scenario keys (``pusupu_scenarios/scenario.py``); controller choices and ``set`` (node
  parameters, ``{"dsp.fofpid.k_p": 0.002}`` or ``["dsp.fofpid.k_p=0.002"]``, as ``--set``
  takes them) are checked as the command line checks them: bad input raises
  :class:`~pusupu_common.validation.InputError` before anything starts or is written.
* :func:`load_run` reads a run folder (either engine) or a bag folder into a
  :class:`RunData`: per-signal numpy arrays on one time vector ``t_s``, SI units
  (:data:`UNITS`); :func:`to_dataframe` makes a pandas DataFrame of it.
* :class:`LiveGraph` is a handle on a running graph (a context manager): it starts
  ``pusupu run`` in its own process on its own ROS domain and talks to the nodes with
  rclpy's own clients: :meth:`~LiveGraph.wait_until` a sim time (``/clock``),
  :meth:`~LiveGraph.get_parameter` / :meth:`~LiveGraph.set_parameter` (the nodes'
  parameter services; a refusal comes back with the node's reason),
  :meth:`~LiveGraph.latest` message of a topic, :meth:`~LiveGraph.stop`, and
  :meth:`~LiveGraph.result` after the end. Leaving the ``with`` block stops the run and
  kills, by process id, what it started.

A dict scenario is written to a temporary YAML file (removed afterwards; the run folder's
``config/`` keeps the validated copy); its name is ``name`` (default ``custom``) and a
relative ``geometry`` path in it is taken relative to the current directory.
"""

from __future__ import annotations

import argparse
import contextlib
import importlib
import io
import os
import re
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from types import SimpleNamespace
from typing import Any

import numpy as np
import yaml

from pusupu_common.validation import InputError, finite, one_of

from pusupu.cli_options import DEFAULT_SCENARIO, FORCE_CONTROLLERS, POSITION_CONTROLLERS

__all__ = ["InputError", "RunResult", "RunData", "SetResult", "RunEnded", "LiveGraph", "simulate", "run_graph",
           "load_run", "to_dataframe", "markdown_table", "set_entries", "scenario_path", "child_processes", "UNITS",
           "POSE_COMPONENTS", "DEFAULT_SCENARIO", "POSITION_CONTROLLERS", "FORCE_CONTROLLERS"]

RUN_FOLDER_LINE = "run folder: "       # the last line every pusupu job prints (README: "printed at the end")


# --------------------------------------------------------------------------- inputs

class CommandInputError(InputError):
    """Bad input found by the ``pusupu`` command itself (exit code 2); the message is its own."""

    def __init__(self, message: str):
        ValueError.__init__(self, message)
        self.quantity, self.value, self.allowed, self.where = "pusupu run", None, message, None


def _check_controllers(position_controller: str, force_controller: str) -> None:
    one_of("position_controller", position_controller, POSITION_CONTROLLERS)
    one_of("force_controller", force_controller, FORCE_CONTROLLERS)


def _yaml_text(value: Any) -> str:
    """``value`` as YAML text that reads back as the same value (PyYAML writes 1e-10 as
    1.0e-10, which YAML 1.1 reads as a float, where ``repr`` would give a string)."""
    text = yaml.safe_dump(value, default_flow_style=True)
    return text.removesuffix("\n...\n").strip()


def set_entries(values: Mapping[str, Any] | Iterable[str] | None) -> list[str]:
    """``set`` as the command line's ``--set`` entries: a mapping ``{"node.param": value}``
    or entries ``"node.param=value"`` (value read as YAML), checked there."""
    if values is None:
        return []
    if isinstance(values, Mapping):
        out = []
        for key, value in values.items():
            if not isinstance(key, str):
                raise InputError("set", key, "keys 'NODE.PARAM' (strings), e.g. 'dsp.fofpid.k_p'")
            try:
                out.append(f"{key}={_yaml_text(value)}")
            except yaml.YAMLError:
                raise InputError(f"set[{key!r}]", value, "a number, bool, string or list of them") from None
        return out
    entries = [values] if isinstance(values, str) else list(values)
    if isinstance(values, str) or not all(isinstance(v, str) for v in entries):
        raise InputError("set", values, "a dict {'NODE.PARAM': value} or a list of 'NODE.PARAM=VALUE' strings")
    return entries


@contextlib.contextmanager
def scenario_path(scenario: str | os.PathLike | Mapping, name: str | None = None):
    """The scenario as a file the commands take: a shipped name or a path as it is
    (checked to exist), a dict written to a temporary ``<name>.yaml`` (removed on exit)."""
    from pusupu_scenarios.scenario_files import resolve
    if isinstance(scenario, (str, os.PathLike)):
        if name is not None:
            raise InputError("name", name, "only with a dict scenario (a file's name is its own)")
        yield resolve(os.fspath(scenario))
        return
    if not isinstance(scenario, Mapping):
        raise InputError("scenario", type(scenario).__name__,
                         "a shipped scenario name, a path to a YAML file or a dict of scenario keys")
    name = "custom" if name is None else name
    if not isinstance(name, str) or not re.fullmatch(r"[A-Za-z0-9_][A-Za-z0-9_.-]*", name):
        raise InputError("name", name, "a scenario name of letters, digits, '_', '.' and '-'")
    data = dict(scenario)
    geometry = data.get("geometry")
    if isinstance(geometry, str) and geometry != "default" and not Path(geometry).is_absolute():
        data["geometry"] = str(Path(geometry).absolute())      # relative to the current directory
    try:
        text = yaml.safe_dump(data, sort_keys=False)
    except yaml.YAMLError:
        raise InputError("scenario", "a dict with values YAML cannot hold",
                         "plain values: strings, numbers, bools, lists and dicts of them") from None
    with tempfile.TemporaryDirectory(prefix="pusupu-scenario-") as tmp:
        path = Path(tmp) / f"{name}.yaml"
        path.write_text(text, encoding="utf-8")
        try:
            yield path
        except InputError as exc:      # name the dict, not its temporary file
            if exc.where is None or str(path) not in exc.where:
                raise
            raise InputError(exc.quantity, exc.value, exc.allowed,
                             exc.where.replace(str(path), f"scenario dict {name!r}")) from None


# --------------------------------------------------------------------------- results

@dataclass
class RunResult:
    """What a run left: its folder and summary, and how it ended.

    ``exit_code``: the command's (0 complete, 1 fault, 3 complete but a node's parameters
    were changed while it ran, 128 + N stopped by signal N);
    ``fault``: the summary's ``fault`` (None when there was none); ``bag``: the bag folder
    (graph runs); ``figures``: the PNG files; ``stdout``/``stderr``: what the command printed.
    """

    run_dir: Path
    summary: dict
    exit_code: int
    bag: Path | None = None
    figures: list[Path] = field(default_factory=list)
    fault: dict | None = None
    stdout: str = ""
    stderr: str = ""

    @property
    def ok(self) -> bool:
        return self.exit_code == 0 and self.fault is None

    def load(self) -> "RunData":
        """The run's signals (:func:`load_run`)."""
        return load_run(self.run_dir)


def _run_folder_of(stdout: str) -> Path | None:
    lines = [ln for ln in stdout.splitlines() if ln.startswith(RUN_FOLDER_LINE)]
    return Path(lines[-1][len(RUN_FOLDER_LINE):].strip()) if lines else None


def _result(exit_code: int, stdout: str, stderr: str, out=None) -> RunResult:
    """The RunResult of a command that ended; ``out``: its ``--out``, the folder when the
    command was killed before it printed it."""
    from pusupu_analysis.run_signals import load_summary
    if exit_code == 2:
        raise CommandInputError(stderr.strip().splitlines()[-1] if stderr.strip() else "bad input (exit code 2)")
    run_dir = _run_folder_of(stdout) or (Path(out).absolute() if out is not None else None)
    if run_dir is None:
        raise RuntimeError(f"the command ended (exit code {exit_code}) without a run folder: {stderr[-2000:]}")
    try:
        summary = load_summary(run_dir)
    except InputError:             # killed before it could write one
        summary = {}
    bag = run_dir / "bag"
    return RunResult(run_dir=run_dir, summary=summary, exit_code=exit_code, bag=bag if bag.is_dir() else None,
                     figures=[run_dir / f for f in summary.get("figures") or []], fault=summary.get("fault"),
                     stdout=stdout, stderr=stderr)


def _command_args(register, argv: list[str]) -> argparse.Namespace:
    """``argv`` parsed by the subcommand's own parser (its options and defaults)."""
    parser = argparse.ArgumentParser(prog="pusupu")
    register(parser.add_subparsers(dest="command", required=True))
    return parser.parse_args(argv)


def _options(scenario: Path, position_controller: str, force_controller: str, entries: list[str],
             load_cell_noise_std_N: float | None, out) -> list[str]:
    argv = ["--scenario", str(scenario), "--position-controller", position_controller,
            "--force-controller", force_controller]
    for e in entries:
        argv += ["--set", e]
    if load_cell_noise_std_N is not None:
        argv += ["--load-cell-noise-std", repr(finite("load_cell_noise_std_N", load_cell_noise_std_N))]
    if out is not None:
        argv += ["--out", os.fspath(out)]
    return argv


def simulate(scenario: str | os.PathLike | Mapping = DEFAULT_SCENARIO, position_controller: str = "imc",
             force_controller: str = "fofpid", set: Mapping | Iterable[str] | None = None,
             load_cell_noise_std_N: float | None = None, out: str | os.PathLike | None = None,
             name: str | None = None) -> RunResult:
    """Run ``scenario`` on the in-process engine, in this process: ``pusupu simulate`` with
    these options (its folder: ``summary.json``, figures, ``signals.npz``). ``out``: a new or
    empty folder (default: a new one under the runs root). Bad input raises InputError,
    with nothing written."""
    from pusupu_sim import simulate as command
    _check_controllers(position_controller, force_controller)
    entries = set_entries(set)
    with scenario_path(scenario, name) as path:
        args = _command_args(command.register, ["simulate", *_options(path, position_controller, force_controller,
                                                                     entries, load_cell_noise_std_N, out)])
        stdout, stderr = io.StringIO(), io.StringIO()
        with contextlib.redirect_stdout(stdout), contextlib.redirect_stderr(stderr):
            code = int(command.main(args) or 0)
    return _result(code, stdout.getvalue(), stderr.getvalue(), out)


def run_graph(scenario: str | os.PathLike | Mapping = DEFAULT_SCENARIO, position_controller: str = "imc",
              force_controller: str = "fofpid", set: Mapping | Iterable[str] | None = None,
              load_cell_noise_std_N: float | None = None, out: str | os.PathLike | None = None,
              realtime: bool = False, name: str | None = None, timeout_s: float | None = None,
              chain_priority: int | None = None) -> RunResult:
    """Run ``scenario`` on the ROS 2 graph: ``pusupu run`` with these options, in its own
    process and ROS domain, waited for (at most ``timeout_s``, then stopped). Bad input
    raises InputError before anything starts."""
    with LiveGraph(scenario, position_controller, force_controller, set, load_cell_noise_std_N, out, realtime,
                   name, chain_priority) as graph:
        return graph.wait(timeout_s)


# --------------------------------------------------------------------------- signals

# Unit of every signal :func:`load_run` returns (the names of run_signals.load_signals and
# of a single-axis run's signals.npz); for a vector, one unit per component when they differ.
UNITS: dict[str, str | tuple[str, ...]] = {
    "t_s": "s",
    "slider_reference_m": "m", "encoder_position_m": "m", "slider_position_m": "m", "position_error_m": "m",
    "branch_force_N": "N", "branch_force_reference_N": "N", "load_cell_N": "N",
    "speed_command_rad_s": "rad/s", "torque_command_Nm": "N m", "motor_torque_Nm": "N m",
    "constraint_torque_Nm": "N m",
    "pose": ("m", "m", "m", "rad", "rad", "rad"),
    # single-axis runs (one drive)
    "reference_m": "m", "position_m": "m", "error_m": "m", "current_A": "A",
}
POSE_COMPONENTS = ("x", "y", "z", "alpha", "beta", "gamma")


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
        return UNITS[name]

    def to_dataframe(self):
        return to_dataframe(self)


def load_run(path: str | os.PathLike) -> RunData:
    """The signals of a run folder (``pusupu simulate``: ``signals.npz``; ``pusupu run``: its
    bag) or of a bag folder (inside a run folder: that run's; alone: read as a lockstep
    bag whose control rate is that of its stamps), by ``run_signals.load_signals``."""
    from pusupu_analysis.run_signals import load_bag_signals, load_signals, load_summary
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
    import pandas as pd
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
    """A DataFrame as a Markdown table (the index as the first column)."""
    def cell(v) -> str:
        if isinstance(v, (float, np.floating)):
            return float_format.format(v)
        return str(v).replace("|", "\\|")
    head = [cell(frame.index.name or "")] + [cell(str(c)) for c in frame.columns]
    lines = ["| " + " | ".join(head) + " |", "|" + "|".join("---" for _ in head) + "|"]
    for row in frame.itertuples(name=None):        # each column keeps its own type
        lines.append("| " + " | ".join(cell(v) for v in row) + " |")
    return "\n".join(lines) + "\n"


# --------------------------------------------------------------------------- the live graph

class RunEnded(RuntimeError):
    """The run ended (complete, a fault, a signal) before what was waited for happened."""


@dataclass
class SetResult:
    """The answer to :meth:`LiveGraph.set_parameter`: ``successful``, else the node's
    ``reason``; ``sim_time_s``: the latest /clock this handle had seen when it asked."""

    node: str
    name: str
    value: Any
    successful: bool
    reason: str
    sim_time_s: float

    def __bool__(self) -> bool:
        return self.successful


def _pusupu_command() -> list[str]:
    """The ``pusupu`` console script beside this interpreter (a venv's bin/), else on PATH."""
    here = Path(sys.executable).parent / "pusupu"
    if here.is_file() and os.access(here, os.X_OK):
        return [str(here)]
    found = shutil.which("pusupu")
    return [found] if found else [sys.executable, "-m", "pusupu.cli"]


def _stat(pid: int) -> list[str] | None:
    """The fields of ``/proc/<pid>/stat`` after the command name (state, ppid, ...), None if gone."""
    try:
        return Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    except (OSError, IndexError):
        return None


def child_processes(pid: int) -> dict[int, str]:
    """The processes whose parent is ``pid`` (the run's nodes, under the orchestrator):
    pid -> start time (so that a pid the kernel gave to another process later is told apart)."""
    out = {}
    for d in Path("/proc").iterdir():
        if d.name.isdigit():
            fields = _stat(int(d.name))
            if fields is not None and len(fields) > 19 and fields[1] == str(pid):
                out[int(d.name)] = fields[19]
    return out


class LiveGraph:
    """``pusupu run`` in its own process and ROS domain, and a handle on it::

        with pusupu.LiveGraph("dou_circle", force_controller="pi") as graph:
            graph.wait_until(1.0)                                   # sim time [s]
            graph.set_parameter("plant", "load_cell_noise_std_N", 5.0)
            print(graph.latest("/pusupu/load_cell").wrench.force.z)
        result = graph.result()                                     # after the end

    The arguments are :func:`run_graph`'s, checked in this process as ``pusupu run`` checks
    them (InputError, nothing started). The domain is this process's ``ROS_DOMAIN_ID`` when
    set, else a free one reserved for the run (``supervisor.reserve_domain_id``); discovery
    is limited to this machine. The rclpy node (``pusupu_api``, its own Context) is made
    on first use of a live method.
    """

    def __init__(self, scenario: str | os.PathLike | Mapping = DEFAULT_SCENARIO, position_controller: str = "imc",
                 force_controller: str = "fofpid", set: Mapping | Iterable[str] | None = None,
                 load_cell_noise_std_N: float | None = None, out: str | os.PathLike | None = None,
                 realtime: bool = False, name: str | None = None, chain_priority: int | None = None):
        from pusupu_bringup import graph_params as gp
        from pusupu_bringup.orchestrator import GraphRun
        from pusupu.cli_options import check_controller_arguments

        _check_controllers(position_controller, force_controller)
        entries = set_entries(set)
        self._stack = contextlib.ExitStack()
        try:
            path = self._stack.enter_context(scenario_path(scenario, name))
            check_controller_arguments(SimpleNamespace(load_cell_noise_std=load_cell_noise_std_N))
            # every check pusupu run makes before it starts (scenario, plan, parameters)
            cfg = {} if chain_priority is None else {"chain_priority": chain_priority}
            run = GraphRun(str(path), position_controller, force_controller, load_cell_noise_std_N,
                           realtime=bool(realtime), cfg=cfg, overrides=gp.parse_sets(entries), progress=False)
        except BaseException:
            self._stack.close()
            raise
        self.scenario_name = run.scenario.name
        self.out = out
        self.end_time_s = (run.n_steps - 1) * run.dt_ns * 1e-9      # the last step's sim time
        self.argv = [*_pusupu_command(), "run", "--no-progress",
                     *_options(path, position_controller, force_controller, entries, load_cell_noise_std_N, out)]
        if realtime:
            self.argv.append("--realtime")
        if chain_priority is not None:
            self.argv += ["--chain-priority", str(int(chain_priority))]
        self.proc: subprocess.Popen | None = None
        self.domain_id: int | None = None
        self._lease = None
        self._ros = None
        self._clock_ns = -1
        self._events = 0                   # callbacks run (latest() drains until none is left)
        self._latest: dict[str, tuple[bytes, type]] = {}
        self._params: dict[str, Any] = {}
        self._logs: tuple | None = None
        self._result: RunResult | None = None

    # -- process
    def start(self) -> "LiveGraph":
        """Start ``pusupu run`` (its output kept for :meth:`result`)."""
        from pusupu_bringup.supervisor import reserve_domain_id
        if self.proc is not None:
            raise RuntimeError("this LiveGraph was started already")
        self._lease = reserve_domain_id(respect_env=True)
        self.domain_id = self._lease.domain_id
        env = dict(os.environ, ROS_DOMAIN_ID=str(self.domain_id), PYTHONUNBUFFERED="1",
                   ROS_AUTOMATIC_DISCOVERY_RANGE=os.environ.get("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST"))
        self._logs = (tempfile.TemporaryFile(), tempfile.TemporaryFile())
        # own session: a Ctrl-C at the terminal reaches this script, which then stops the run
        self.proc = subprocess.Popen(self.argv, env=env, stdout=self._logs[0], stderr=self._logs[1],
                                     stdin=subprocess.DEVNULL, start_new_session=True)
        return self

    def __enter__(self) -> "LiveGraph":
        try:
            return self.start()
        except BaseException:
            self.close()
            raise

    def __exit__(self, *exc) -> None:
        self.close()

    @property
    def running(self) -> bool:
        return self.proc is not None and self.proc.poll() is None

    def stop(self, timeout_s: float = 120.0) -> RunResult:
        """Stop the run as Ctrl-C does (SIGINT: the nodes stop, the bag is closed, the summary
        written; exit code 130); SIGTERM after ``timeout_s``, then SIGKILL of it and its
        nodes, by process id. Returns :meth:`result`."""
        if self.proc is None:
            raise RuntimeError("this LiveGraph was not started")
        nodes = child_processes(self.proc.pid)
        for sig, wait_s in ((signal.SIGINT, timeout_s), (signal.SIGTERM, 30.0)):
            if self.proc.poll() is not None:
                break
            with contextlib.suppress(ProcessLookupError):
                os.kill(self.proc.pid, sig)
            with contextlib.suppress(subprocess.TimeoutExpired):
                self.proc.wait(timeout=wait_s)
        if self.proc.poll() is None:
            with contextlib.suppress(ProcessLookupError):
                os.kill(self.proc.pid, signal.SIGKILL)
            self.proc.wait()
        for pid, started in nodes.items():      # they end with the orchestrator; any left, by pid
            fields = _stat(pid)
            if fields is not None and fields[19] == started and fields[0] != "Z":
                with contextlib.suppress(ProcessLookupError):
                    os.kill(pid, signal.SIGKILL)
        return self.result()

    def wait(self, timeout_s: float | None = None) -> RunResult:
        """Wait for the run's end (at most ``timeout_s``, then :meth:`stop`); :meth:`result`."""
        if self.proc is None:
            raise RuntimeError("this LiveGraph was not started")
        end = None if timeout_s is None else time.monotonic() + timeout_s
        while self.proc.poll() is None:
            if end is not None and time.monotonic() > end:
                return self.stop()
            if self._ros is not None:
                self._spin(0.05)          # keep this node's subscriptions drained meanwhile
            else:
                with contextlib.suppress(subprocess.TimeoutExpired):
                    self.proc.wait(timeout=0.2)
        return self.result()

    def result(self) -> RunResult:
        """The ended run's :class:`RunResult` (InputError when ``pusupu run`` refused its input)."""
        if self.proc is None or self.proc.poll() is None:
            raise RuntimeError("the run has not ended: wait() or stop() first")
        if self._result is None:
            out, err = (self._read_log(f) for f in self._logs)
            self._result = _result(self.proc.returncode, out, err, self.out)
        return self._result

    @staticmethod
    def _read_log(f) -> str:
        f.seek(0)
        return f.read().decode("utf-8", errors="replace")

    def close(self) -> None:
        """Stop the run if it still runs, close the rclpy node, release the domain."""
        try:
            if self.running:
                self.stop()
        finally:
            if self._ros is not None:
                self._ros.close()
                self._ros = None
            if self._lease is not None:
                self._lease.release()
                self._lease = None
            self._stack.close()

    # -- rclpy
    def _node(self):
        if self.proc is None:
            raise RuntimeError("this LiveGraph was not started (use it in a with block, or start())")
        if self._ros is None:
            from rosgraph_msgs.msg import Clock

            from pusupu_ros import lockstep as ls

            from pusupu_bringup.supervisor import LifecycleClient
            self._ros = LifecycleClient(self.domain_id, node_name="pusupu_api")
            self._ros.node.create_subscription(Clock, ls.TOPIC_CLOCK, self._on_clock, ls.CLOCK_QOS)
        return self._ros.node

    def _on_clock(self, msg) -> None:
        from pusupu_ros import lockstep as ls
        self._events += 1
        self._clock_ns = max(self._clock_ns, ls.stamp_ns(msg.clock))

    def _spin(self, seconds: float) -> None:
        self._ros.executor.spin_once(timeout_sec=seconds)

    def _drain(self) -> None:
        """Run every callback that is ready now."""
        for _ in range(10_000):
            before = self._events
            self._ros.executor.spin_once(timeout_sec=0.0)
            if self._events == before:
                return

    def _ended(self, what: str) -> RunEnded:
        return RunEnded(f"the run ended (exit code {self.proc.returncode}) at sim time {self.sim_time_s:.3f} s, "
                        f"before {what}")

    def _await_future(self, future, timeout_s: float, what: str):
        end = time.monotonic() + timeout_s
        while not future.done():
            if time.monotonic() > end:
                raise TimeoutError(f"no answer to {what} within {timeout_s:g} s")
            self._ros.executor.spin_once(timeout_sec=0.05)
        return future.result()

    @property
    def sim_time_s(self) -> float:
        """The latest sim time seen on ``/clock`` [s] (-1 before the first; /clock comes every
        ``clock_every_n_steps``-th step, 10 ms at 1 kHz by default)."""
        return self._clock_ns * 1e-9 if self._clock_ns >= 0 else -1.0

    def check_sim_time(self, sim_time_s: float) -> float:
        """``sim_time_s`` [s] if this run reaches it (in [0, its last step's sim time]), else InputError."""
        from pusupu_common.validation import in_range
        return in_range("sim_time_s", sim_time_s, 0.0, self.end_time_s, f"{self.scenario_name} (its last step)")

    def wait_until(self, sim_time_s: float, timeout_s: float = 600.0) -> float:
        """Wait until ``/clock`` reaches ``sim_time_s`` [s] (in [0, the run's last step]);
        returns the sim time seen. :class:`RunEnded` if the run ends first."""
        self.check_sim_time(sim_time_s)
        self._node()
        end = time.monotonic() + timeout_s
        while self._clock_ns < round(sim_time_s * 1e9):
            if self.proc.poll() is not None:
                self._drain()
                if self._clock_ns >= round(sim_time_s * 1e9):
                    break
                raise self._ended(f"sim time {sim_time_s:g} s")
            if time.monotonic() > end:
                raise TimeoutError(f"sim time {sim_time_s:g} s not reached within {timeout_s:g} s of wall time "
                                   f"(at {self.sim_time_s:.3f} s)")
            self._spin(0.05)
        return self.sim_time_s

    def _param_client(self, node: str, timeout_s: float):
        from rclpy.parameter_client import AsyncParameterClient
        node = node.lstrip("/")
        if node not in self._params:
            self._params[node] = AsyncParameterClient(self._node(), node)
        client = self._params[node]
        end = time.monotonic() + timeout_s
        while not client.services_are_ready():
            if self.proc.poll() is not None:
                raise self._ended(f"node /{node}'s parameter services answered")
            if time.monotonic() > end:
                raise TimeoutError(f"node /{node} offers no parameter services after {timeout_s:g} s "
                                   f"(nodes of this run: {', '.join(self._ros.node_names())})")
            self._spin(0.05)
        return client

    def get_parameter(self, node: str, name: str, timeout_s: float = 60.0) -> Any:
        """The value of parameter ``name`` of ``node`` (``plant``, ``dsp``, ...), through its
        ``get_parameters`` service; InputError when the node does not declare it."""
        from rcl_interfaces.msg import ParameterType
        from rclpy.parameter import parameter_value_to_python
        client = self._param_client(node, timeout_s)
        values = self._await_future(client.get_parameters([name]), timeout_s, f"get {node}.{name}").values
        if len(values) != 1 or values[0].type == ParameterType.PARAMETER_NOT_SET:     # not declared
            names = self._await_future(client.list_parameters(), timeout_s, f"list {node}").result.names
            raise InputError(f"parameter of node {node}", name, "one it declares: " + ", ".join(sorted(names)))
        return parameter_value_to_python(values[0])

    def set_parameter(self, node: str, name: str, value: Any, timeout_s: float = 60.0) -> SetResult:
        """Set parameter ``name`` of ``node`` through its ``set_parameters`` service (as
        ``ros2 param set`` does). The node decides: a read-only parameter or a value out of
        range is refused, and the :class:`SetResult` (false) carries the node's reason. A
        whole number for a double parameter (by the node's schema) is sent as a double."""
        from rclpy.parameter import Parameter

        from pusupu_bringup import graph_params as gp
        schema = gp.SCHEMAS.get(node.lstrip("/"))
        if (schema is not None and name in schema and schema[name].type == "double"
                and isinstance(value, int) and not isinstance(value, bool)):
            value = float(value)
        client = self._param_client(node, timeout_s)
        self._drain()
        asked = self.sim_time_s
        (res,) = self._await_future(client.set_parameters([Parameter(name, value=value)]), timeout_s,
                                    f"set {node}.{name}").results
        return SetResult(node.lstrip("/"), name, value, bool(res.successful), res.reason, asked)

    def latest(self, topic: str, timeout_s: float = 60.0):
        """The newest message received on ``topic`` (deserialized, its ROS type). The first
        call subscribes (the graph contract's QoS; raw bytes, deserialized only here) and
        waits for a message; later calls take what arrived since."""
        from rclpy.serialization import deserialize_message

        from pusupu_ros import lockstep as ls
        node = self._node()
        if topic not in self._latest:
            type_name = ls.TOPIC_TYPES.get(topic) or dict(node.get_topic_names_and_types()).get(topic, [None])[0]
            if type_name is None:
                raise InputError("topic", topic, "one of " + ", ".join(ls.TOPIC_TYPES) + " or another topic of "
                                 "the graph")
            pkg, _, cls_name = type_name.split("/")
            cls = getattr(importlib.import_module(f"{pkg}.msg"), cls_name)
            qos = ls.QOS[ls.TOPIC[topic].qos] if topic in ls.TOPIC else ls.DATA_QOS
            self._latest[topic] = (b"", cls)

            def keep(data: bytes, topic=topic, cls=cls) -> None:
                self._events += 1
                self._latest[topic] = (data, cls)
            node.create_subscription(cls, topic, keep, qos, raw=True)
        end = time.monotonic() + timeout_s
        self._drain()
        while not self._latest[topic][0]:
            if self.proc.poll() is not None:
                raise self._ended(f"a message on {topic}")
            if time.monotonic() > end:
                raise TimeoutError(f"no message on {topic} within {timeout_s:g} s")
            self._spin(0.05)
        data, cls = self._latest[topic]
        return deserialize_message(data, cls)

