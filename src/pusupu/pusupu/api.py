"""The Python API: ``import pusupu`` (or ``import pusupu.api as pusupu``).

Each function takes plain keyword arguments, checks them before anything starts or is
written (bad input raises :class:`~pusupu_common.validation.InputError`, whose message
names the value and what is allowed) and returns a result object; nothing here prints
or reads what a command prints. The work is done by the package that owns it; this
module is the facade (and the ``pusupu`` command is argparse over the same functions).

* :func:`simulate` runs a scenario on the in-process engine (``pusupu simulate``) and
  :func:`run_graph` on the ROS 2 graph (``pusupu run``, in a child process and its own
  ROS domain); both return a :class:`RunResult` (summary, run folder, bag, figures, exit
  code, fault). :class:`LiveGraph` is a handle on a running graph (a context manager):
  :meth:`~LiveGraph.wait_until` a sim time, :meth:`~LiveGraph.get_parameter` /
  :meth:`~LiveGraph.set_parameter`, :meth:`~LiveGraph.latest` message of a topic,
  :meth:`~LiveGraph.stop`, :meth:`~LiveGraph.result`.
* A scenario is a shipped name (``"dou_circle"``), a path to a YAML file, or a dict of the
  scenario keys (``pusupu_scenarios/scenario.py``; written to a temporary YAML file,
  named ``name``, default ``custom``; a relative ``geometry`` path in it is taken relative
  to the current directory); ``set`` (node parameters) is a dict
  ``{"dsp.fofpid.k_p": 0.002}`` or a list ``["dsp.fofpid.k_p=0.002"]``, as ``--set`` takes them.
* :func:`analyze` recomputes runs' summaries from their bags (``pusupu analyze``),
  :func:`report` writes the HTML report (``pusupu report``), :func:`replay` plays a bag
  onto ROS 2 (``pusupu replay``), :func:`compare` and :func:`sensitivity` run the
  experiments (``pusupu compare``, ``pusupu sensitivity``), :func:`dou_example` Dou's
  numerical example (``pusupu dou``), :func:`repair_bag` repairs a bag (``pusupu bag repair``).
* :func:`load_run` reads a run folder (either engine) or a bag folder into a
  :class:`RunData`: per-signal numpy arrays on one time vector ``t_s``, SI units
  (:data:`UNITS`); :func:`to_dataframe` makes a pandas DataFrame of it.
"""

from __future__ import annotations

import contextlib
import os
import re
import tempfile
from collections.abc import Iterable, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import yaml

from pusupu_common.validation import InputError, finite

from pusupu_analysis.analyze import AnalyzeResult, analyze_runs
from pusupu_analysis.report import DEFAULT_MAX_POINTS, write_report
from pusupu_analysis.run_data import (POSE_COMPONENTS, UNITS, RunData, RunResult, load_run, markdown_table,
                                      to_dataframe)
from pusupu_bag.repair import RepairResult, repair_bag
from pusupu_bag_transport.player import ReplayResult
from pusupu_bag_transport.replay import replay_bag
from pusupu_bringup import live_graph
from pusupu_bringup.driver import GraphOptions
from pusupu_bringup.live_graph import RunEnded, SetResult, child_processes
from pusupu_experiments.compare import DEFAULT_NOISE_STD_N, compare_exit_code, run_compare
from pusupu_experiments.sensitivity import DEFAULT_SEEDS, faulted_runs, run_sensitivity
from pusupu_scenarios.scenario_files import resolve
from pusupu_sim.dou_example import run_dou_example
from pusupu_sim.run_options import DEFAULT_SCENARIO, FORCE_CONTROLLERS, POSITION_CONTROLLERS, check_controllers
from pusupu_sim.simulate import simulate_run

__all__ = ["InputError", "RunResult", "RunData", "SetResult", "RunEnded", "LiveGraph", "StudyResult", "AnalyzeResult",
           "RepairResult", "ReplayResult", "simulate", "run_graph", "analyze", "report", "replay", "compare", "sensitivity",
           "dou_example", "repair_bag", "load_run", "to_dataframe", "markdown_table", "set_entries", "scenario_path",
           "child_processes", "UNITS", "POSE_COMPONENTS", "DEFAULT_SCENARIO", "POSITION_CONTROLLERS",
           "FORCE_CONTROLLERS"]


# --------------------------------------------------------------------------- inputs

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


def _noise(load_cell_noise_std_N: float | None) -> float | None:
    return None if load_cell_noise_std_N is None else finite("load_cell_noise_std_N", load_cell_noise_std_N)


# --------------------------------------------------------------------------- runs

def simulate(scenario: str | os.PathLike | Mapping = DEFAULT_SCENARIO, position_controller: str = "imc",
             force_controller: str = "fofpid", set: Mapping | Iterable[str] | None = None,
             load_cell_noise_std_N: float | None = None, out: str | os.PathLike | None = None,
             name: str | None = None) -> RunResult:
    """Run ``scenario`` on the in-process engine, in this process (``pusupu simulate``).

    Args:
        scenario: a shipped scenario name, a path to a scenario YAML (robot or single
            axis) or a dict of scenario keys.
        position_controller: controller of axes 1-5, one of :data:`POSITION_CONTROLLERS`.
        force_controller: controller of branch 6, one of :data:`FORCE_CONTROLLERS`.
        set: controller gains, ``{"dsp.fofpid.k_p": 0.002}`` or ``["dsp.fofpid.k_p=0.002"]``.
        load_cell_noise_std_N: load-cell noise [N, 1 sigma] instead of the scenario's.
        out: a new or empty folder (default: a new one under the runs root).
        name: the name of a dict scenario (default ``custom``).

    Returns:
        The :class:`RunResult`: ``run_dir`` (``summary.json``, figures, ``signals.npz``),
        ``summary``, ``exit_code`` (0, or 1 for a fault or a file not written), ``fault``.

    Raises:
        InputError: bad input, before anything is written.
    """
    check_controllers(position_controller, force_controller)
    entries = set_entries(set)
    noise = _noise(load_cell_noise_std_N)
    with scenario_path(scenario, name) as path:
        return simulate_run(path, position_controller, force_controller, tuple(entries), noise,
                            None if out is None else os.fspath(out))


def graph_options(scenario: str | os.PathLike = DEFAULT_SCENARIO, position_controller: str = "imc",
                  force_controller: str = "fofpid", set: Mapping | Iterable[str] | None = None,
                  load_cell_noise_std_N: float | None = None, out: str | os.PathLike | None = None,
                  realtime: bool = False, chain_priority: int | None = None, **more) -> GraphOptions:
    """The :class:`~pusupu_bringup.driver.GraphOptions` of a run on the graph (the
    arguments of :func:`run_graph`; ``more``: any other of its fields, e.g. ``rate``,
    ``command_timeout_s``, ``lock_parameters``); ``scenario`` a name or a path."""
    check_controllers(position_controller, force_controller)
    return GraphOptions(scenario=os.fspath(scenario), position_controller=position_controller,
                        force_controller=force_controller, load_cell_noise_std_N=_noise(load_cell_noise_std_N),
                        set=tuple(set_entries(set)), realtime=bool(realtime), chain_priority=chain_priority,
                        out=None if out is None else os.fspath(out), progress=False, **more)


class LiveGraph(live_graph.LiveGraph):
    """A graph run in its own process and ROS domain, and a handle on it::

        with pusupu.LiveGraph("dou_circle", force_controller="pi") as graph:
            graph.wait_until(1.0)                                   # sim time [s]
            graph.set_parameter("plant", "load_cell_noise_std_N", 5.0)
            print(graph.latest("/pusupu/load_cell").wrench.force.z)
        result = graph.result()                                     # after the end

    The arguments are :func:`run_graph`'s, checked here as ``pusupu run`` checks them
    (InputError, nothing started or written). The domain is this process's
    ``ROS_DOMAIN_ID`` when set, else a free one reserved for the run; discovery is limited
    to this machine. Leaving the ``with`` block stops the run and kills, by process id,
    what it started. Methods: :class:`pusupu_bringup.live_graph.LiveGraph`.
    """

    def __init__(self, scenario: str | os.PathLike | Mapping = DEFAULT_SCENARIO, position_controller: str = "imc",
                 force_controller: str = "fofpid", set: Mapping | Iterable[str] | None = None,
                 load_cell_noise_std_N: float | None = None, out: str | os.PathLike | None = None,
                 realtime: bool = False, name: str | None = None, chain_priority: int | None = None, **more):
        stack = contextlib.ExitStack()
        try:
            path = stack.enter_context(scenario_path(scenario, name))
            options = graph_options(path, position_controller, force_controller, set, load_cell_noise_std_N, out,
                                    realtime, chain_priority, **more)
        except BaseException:
            stack.close()
            raise
        super().__init__(options, stack)


def run_graph(scenario: str | os.PathLike | Mapping = DEFAULT_SCENARIO, position_controller: str = "imc",
              force_controller: str = "fofpid", set: Mapping | Iterable[str] | None = None,
              load_cell_noise_std_N: float | None = None, out: str | os.PathLike | None = None,
              realtime: bool = False, name: str | None = None, timeout_s: float | None = None,
              chain_priority: int | None = None, **more) -> RunResult:
    """Run ``scenario`` on the ROS 2 graph (``pusupu run``), in its own process and ROS
    domain, and wait for its end.

    Args: those of :func:`simulate`, and
        realtime: on the wall clock instead of lockstep (``--realtime``).
        timeout_s: wall time after which the run is stopped as Ctrl-C stops it (None: none).
        chain_priority: SCHED_FIFO priority of plant, pmac and dsp (0: normal scheduling).
        more: other fields of :class:`~pusupu_bringup.driver.GraphOptions`
            (``rate``, ``command_timeout_s``, ``lock_parameters``, ``compare_inprocess``).

    Returns:
        The :class:`RunResult` (``bag``: the run's bag folder; ``exit_code`` as ``pusupu
        run``'s: 0 complete, 1 fault, 3 parameters changed while it ran, 128 + N signal N).

    Raises:
        InputError: bad input, before anything starts.
    """
    with LiveGraph(scenario, position_controller, force_controller, set, load_cell_noise_std_N, out, realtime,
                   name, chain_priority, **more) as graph:
        return graph.wait(timeout_s)


# --------------------------------------------------------------------------- after a run

def analyze(paths: str | os.PathLike | Iterable[str | os.PathLike], out: str | os.PathLike | None = None,
            keys: Iterable[str] | None = None, figures: bool = True) -> AnalyzeResult:
    """Recompute runs' summaries and figures from their signals (``pusupu analyze``).

    Args:
        paths: a ``pusupu run`` folder, a bag folder or a ``pusupu simulate`` folder, or
            a list of them (then compared).
        out: a new or empty folder (default: a new one under the runs root).
        keys: summary keys of the comparison table, dotted for nested ones (default
            ``pusupu_analysis.analyze.DEFAULT_KEYS``).
        figures: draw each run's figures.

    Returns:
        The :class:`~pusupu_analysis.analyze.AnalyzeResult` (``folder``, ``summaries``,
        ``table``, ``exit_code``).

    Raises:
        InputError: a path that is none of these, a damaged bag, an unknown key; nothing written.
    """
    items = [paths] if isinstance(paths, (str, os.PathLike)) else list(paths)
    return analyze_runs([os.fspath(p) for p in items], None if out is None else os.fspath(out),
                        None if keys is None else list(keys), bool(figures))


def report(run_dirs: str | os.PathLike | Iterable[str | os.PathLike], out: str | os.PathLike | None = None,
           max_points: int = DEFAULT_MAX_POINTS) -> Path:
    """One self-contained HTML report of one or more run folders (``pusupu report``).

    Args:
        run_dirs: a run folder or a list of them (several are compared).
        out: a new HTML file (default ``RUN_DIR/report.html`` for one run, a new folder
            under the runs root for several); an existing file is never overwritten.
        max_points: at most this many points per plotted trace (>= 10).

    Returns:
        The path of the HTML file.

    Raises:
        InputError: a folder that is no run folder, a bad ``out``; nothing written.
    """
    items = [run_dirs] if isinstance(run_dirs, (str, os.PathLike)) else list(run_dirs)
    return write_report(items, out, max_points)


def replay(bag: str | os.PathLike, rate: float = 1.0, loop: bool = False, topics: Iterable[str] | None = None,
           start_offset_s: float = 0.0, duration_s: float | None = None, start_paused: bool = False,
           clock: str = "auto", wait_for_subscribers: int = 0, ack_timeout_s: float = 10.0,
           node_name: str = "pusupu_replay", progress: bool = False) -> ReplayResult:
    """Play a bag (or a run folder's bag) onto ROS 2 on this process's ``ROS_DOMAIN_ID``
    (``pusupu replay``); waits until it has played. The arguments:
    :func:`pusupu_bag_transport.replay.replay_bag`. Returns the :class:`ReplayResult`
    (``exit_code`` 0 when played, 128 + N when signal N stopped it; ``published``,
    ``play_s``, ``unacknowledged``). Raises InputError before anything is published."""
    return replay_bag(os.fspath(bag), rate=rate, loop=loop, topics=None if topics is None else list(topics),
                      start_offset_s=start_offset_s, duration_s=duration_s, start_paused=start_paused, clock=clock,
                      wait_for_subscribers=wait_for_subscribers, ack_timeout_s=ack_timeout_s, node_name=node_name,
                      progress=progress)


def dou_example(out: str | os.PathLike | None = None, geometry: str | os.PathLike | None = None,
                dt_s: float = 0.001) -> dict:
    """Dou's numerical example (``pusupu dou``): the inverse dynamics and three force
    distributions round the 200 mm circle, sampled every ``dt_s`` [s], on ``geometry``
    (a geometry YAML; None: the shipped one), written to ``out`` (None: a new folder
    under the runs root). Returns its summary (``run_dir``, ``peak_branch_force_N`` by
    method, ...)."""
    return run_dou_example(out, geometry, dt_s)


# --------------------------------------------------------------------------- experiments

@dataclass
class StudyResult:
    """What :func:`compare` or :func:`sensitivity` wrote: ``run_dir`` (``report.md`` and the
    JSON of every number), ``data`` (that JSON's content) and ``exit_code`` (0 complete,
    1 a run faulted, 128 + N stopped by signal N)."""

    run_dir: Path
    data: dict
    exit_code: int

    @property
    def report(self) -> Path:
        """The study's ``report.md``."""
        return self.run_dir / "report.md"


def compare(noise_std_N: float = DEFAULT_NOISE_STD_N, quick: bool = False, out: str | os.PathLike | None = None,
            engine: str = "in_process", seeds: int = 1, jobs: int = 1, scheduler: str | None = None,
            progress: bool = False) -> StudyResult:
    """Wen's Tables III and IV: the force controllers compared on the Dou circle
    (``pusupu compare``).

    Args:
        noise_std_N: load-cell noise of the noisy runs [N, 1 sigma], > 0.
        quick: only the first 0.4 s of the circle (a smoke test).
        out: a new or empty folder (default: a new one under the runs root).
        engine: ``"in_process"`` or ``"graph"`` (each run a graph run, one at a time).
        seeds: noise seeds per noisy cell (paired; >= 2 gives intervals and t-tests).
        jobs: local Dask worker processes (0: serially here); scheduler: a Dask scheduler's address.
        progress: a progress bar on stderr.

    Returns:
        The :class:`StudyResult` (``data``: compare.json's content).

    Raises:
        InputError: bad input, before anything is written.
    """
    run_dir, data = run_compare(noise_std_N, quick, None if out is None else os.fspath(out), jobs,
                                "pusupu.compare()", engine, progress=progress, seeds=seeds, scheduler=scheduler)
    return StudyResult(run_dir, data, compare_exit_code(data))


def sensitivity(friction_scales: Iterable[float] = (0.0, 1.0, 2.0), delays: Iterable[int] = (0, 1, 3),
                bandwidths_hz: Iterable[float] = (0.0, 200.0, 50.0), seeds: int = DEFAULT_SEEDS, jobs: int = 1,
                quick: bool = False, retune: bool = False, retune_budget: int = 200,
                out: str | os.PathLike | None = None, scheduler: str | None = None,
                progress: bool = False) -> StudyResult:
    """Which force controller wins as the plant changes (``pusupu sensitivity``).

    Args:
        friction_scales: factors on the shipped friction (0: none).
        delays: PMAC -> DSP link delays [control periods].
        bandwidths_hz: load-cell bandwidths [Hz] (0: an ideal load cell).
        seeds: paired noise seeds per controller and point (>= 2).
        jobs: local Dask worker processes (0: serially here); scheduler: a Dask scheduler's address.
        quick: only the first 0.4 s of the circle.
        retune: also re-tune the force controllers at the corner plants, with
            ``retune_budget`` candidates per controller.
        out: a new or empty folder (default: a new one under the runs root).
        progress: a progress bar per phase on stderr.

    Returns:
        The :class:`StudyResult` (``data``: sensitivity.json's content).

    Raises:
        InputError: bad input, before anything is written.
    """
    def listed(values) -> list:
        return [values] if isinstance(values, (int, float)) else list(values)
    run_dir, data = run_sensitivity(listed(friction_scales), listed(delays), listed(bandwidths_hz), seeds, jobs,
                                    quick, retune, retune_budget, None if out is None else os.fspath(out),
                                    "pusupu.sensitivity()", scheduler, progress)
    return StudyResult(run_dir, data, 1 if faulted_runs(data) else 0)
