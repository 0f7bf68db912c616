"""The results of a graph run, from its bag: one implementation for ``pusupu run``'s
summary (``GraphRun._finish``), ``pusupu analyze`` and :func:`run_signals.load_signals`.

* :func:`read_run_bag`: the bag read once into numpy columns
  (:func:`pusupu_bag.columns.read_columns`; the lockstep topics' fixed layouts of
  :data:`pusupu_common.contract.LAYOUTS` as the fast path), the signals per control step k =
  stamp / dt (:class:`~pusupu_analysis.run_record.RunRecord`), the statuses on
  ``/diagnostics`` and the ``/parameter_events``.
* :func:`summary_from_run_bag`: the summary keys the bag (and, for what the bag does not
  hold, :class:`RunContext`) gives; :func:`write_figures`: the run's figures.
* :func:`context_from_run_folder`: the context a run folder recorded beside its bag
  (``params.yaml``, ``config/scenario.yaml``); a bag alone has only what its statuses say.
* :func:`compare_with_inprocess`: ``--compare-inprocess``'s differences.

Which keys come from where: docs/reference/summary-keys.md.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from functools import lru_cache
from pathlib import Path

import numpy as np

from pusupu_common import contract
from pusupu_common.cdr_layout import definition_layout
from pusupu_common.runs import SCENARIO_COPY, scenario_source_of_copy
from pusupu_common.timebase import control_period_ns
from pusupu_common.validation import InputError

import pusupu_bag as bagmod
from pusupu_scenarios import scenario_files as sf

from pusupu_analysis import run_params
from pusupu_analysis.run_record import RunRecord, robot_summary, write_robot_figures

# the signals of a run (topic -> {column: (field paths, values per message)}) and the pose
# (``with_pose``: the record's ``pose``, and --compare-inprocess's two signals as
# recorded): the graph contract's
SIGNAL_FIELDS = contract.SIGNAL_FIELDS
POSE_FIELDS = contract.POSE_FIELDS
SCALAR_SIGNALS = ("load_cell_N", "torque_command_Nm")
TOPICS_COUNTS_SOURCE = ("published: the nodes' final /diagnostics status ('published TOPIC' key-values); "
                        "recorded: messages in the bag (for /diagnostics, the statuses of planner, pmac, dsp "
                        "and plant)")


def required_topics() -> list[str]:
    """The topics a run's summary needs: the signals' and ``/diagnostics``."""
    return [*SIGNAL_FIELDS, contract.TOPIC_DIAGNOSTICS]


@dataclass
class RunContext:
    """What a run's summary needs besides its bag (None: not known). ``pusupu run`` knows
    all of it; :func:`context_from_run_folder` reads it from a run folder; for a bag alone
    the step period comes from the stamps, the controllers and the distribution from
    the nodes' statuses, and the run is read as a lockstep run."""
    dt_ns: int | None = None
    realtime: bool | None = None
    run_token: str | None = None
    scenario: object | None = None          # a RobotScenario or its ScenarioFacts
    position_controller: str | None = None
    force_controller: str | None = None
    noise_std_N: float | None = None         # the load-cell noise at the start (None: the bag's)
    node_params: dict | None = None          # {node: {parameter: value}} as the nodes started
    planned_steps: int | None = None


@dataclass(frozen=True)
class ScenarioFacts:
    """What a run's summary says of its scenario (:func:`robot_summary`'s fields; None:
    not known). A live run passes its whole RobotScenario instead, which has them too."""
    name: str | None
    redundant: bool | None
    distribution: str | None
    control_rate_hz: float


def scenario_facts(data: dict, copy: Path) -> ScenarioFacts:
    """The facts of a run folder's scenario copy, read without building the scenario: the
    copy was validated as a whole when the run started, and building it again (geometry,
    trajectory: numba, scipy and a JIT compile) took 160 MB that analysing a 10-minute
    bag cannot spare. The keys are checked by the loader's own checks
    (:mod:`pusupu_scenarios.scenario_files`)."""
    where = str(copy)
    for key in ("control_rate_hz", "distribution", "redundant"):
        if key not in data:
            raise InputError(f"key '{key}'", "missing", "a robot scenario as pusupu run copies it", where)
    source = scenario_source_of_copy(copy)
    return ScenarioFacts(name=(source or copy).stem, redundant=sf.redundant(data, where),
                         distribution=sf.distribution(data, where), control_rate_hz=sf.control_rate_hz(data, where))


def context_from_run_folder(run_dir: str | Path) -> RunContext:
    """The context a ``pusupu run`` folder recorded: ``params.yaml`` (every node's
    parameters as it started) and ``config/scenario.yaml`` (the scenario as validated;
    its name from the copy's first line; :func:`scenario_facts`). A folder without them
    gives an empty context. The load-cell noise: the plant's parameter when it overrode
    the scenario's, else what the plant's configured status in the bag says."""
    run_dir = Path(run_dir)
    params_file, copy = run_dir / "params.yaml", run_dir / "config" / SCENARIO_COPY
    if not params_file.is_file() or not copy.is_file():
        return RunContext()
    params = run_params.read_run_params(params_file)
    kind, data = sf.scenario_kind(copy)
    if kind != "robot":
        raise InputError("kind", kind, "'robot' (a pusupu run folder's scenario)", str(copy))
    sc = scenario_facts(data, copy)
    plant = params.get("plant", {})
    noise = plant.get("load_cell_noise_std_N", -1.0)
    return RunContext(dt_ns=control_period_ns(sc.control_rate_hz), realtime=bool(plant.get("realtime", False)),
                      scenario=sc, position_controller=params.get("pmac", {}).get("controller"),
                      force_controller=params.get("dsp", {}).get("controller"),
                      noise_std_N=noise if noise >= 0 else None,
                      node_params=params, planned_steps=plant.get("n_steps"))


def status_number(v):
    """A status value as a number (int when whole), the text when it is none, None as None;
    ``"nan"`` (a figure not measured yet, e.g. the lateness of a plant status sent before
    its first timed tick) is None too, so a summary stays valid JSON."""
    if v is None:
        return None
    try:
        f = float(v)
    except ValueError:
        return v
    if not math.isfinite(f):
        return None
    return int(f) if f.is_integer() else f


@dataclass(frozen=True)
class Status:
    """One DiagnosticStatus of the bag: its array's stamp [ns], the node (hardware_id),
    level, name, message and key-values (the run token removed)."""
    stamp_ns: int
    node: str
    level: int
    name: str
    message: str
    values: dict


@dataclass
class RunBag:
    """A graph run's bag read back: ``record`` (the signals of the steps present on every
    lockstep topic from step 0 on; what a bag does not carry, such as the true slider
    positions, is NaN), ``arrays`` (the signals by name), ``statuses`` (this run's, in log
    order), ``diagnostics_from_model_nodes`` (how many of them are planner's, pmac's,
    dsp's and plant's), the step period and mode used, and the columnar bag itself."""
    bag: bagmod.ColumnarBag
    record: object
    arrays: dict
    n_steps: int
    dt_ns: int
    realtime: bool
    statuses: list
    diagnostics_from_model_nodes: int
    n_substeps: int | None = None
    last_joint_state_ns: int | None = None
    final: dict = field(default_factory=dict)     # node -> values of its last status with counts

    @property
    def parameter_events(self) -> list:
        return self.bag.messages.get(contract.TOPIC_PARAMETER_EVENTS, [])

    def status_values(self, node: str, message: str) -> dict | None:
        """The key-values of ``node``'s last status with ``message`` (None if none)."""
        found = [s.values for s in self.statuses if s.node == node and s.message == message]
        return found[-1] if found else None


@lru_cache(maxsize=None)
def _definition(type_name: str) -> str:
    return bagmod.message_definition(type_name)


@lru_cache(maxsize=None)
def _layout(topic: str) -> bagmod.CdrLayout:
    """The fast layout of a lockstep topic, from its installed definition and the
    contract's strings and array lengths (the walk the publishers' CDR templates use)."""
    type_name = contract.TOPIC_TYPES[topic]
    definitions = bagmod.definition_fields(type_name, _definition(type_name))
    size, numbers, fixed = definition_layout(type_name, definitions, contract.LAYOUTS[topic])
    return bagmod.CdrLayout(size + 4, tuple(fixed), numbers)      # + the 4-byte encapsulation


def _steps(cols: dict, dt_ns: int) -> tuple[np.ndarray, np.ndarray | None]:
    """The steps k = stamp // dt a topic has (sorted, unique) and the row of each: the
    last message of that step in log-time order (None: rows 0, 1, ... as they are)."""
    lt, stamp = cols["log_time_ns"], cols["stamp_ns"]
    order = np.argsort(lt, kind="stable") if len(lt) > 1 and np.any(np.diff(lt) < 0) else None
    k = (stamp if order is None else stamp[order]) // dt_ns
    if order is None and (len(k) < 2 or bool(np.all(np.diff(k) > 0))):
        return k, None
    uk, first_reversed = np.unique(k[::-1], return_index=True)
    rows = len(k) - 1 - first_reversed
    return uk, (rows if order is None else order[rows])


def _leading(uk: np.ndarray) -> int:
    """How many steps 0, 1, 2, ... are all present in the sorted unique steps ``uk``."""
    bad = np.flatnonzero(uk != np.arange(len(uk)))
    return int(bad[0]) if len(bad) else len(uk)


def _stamp_period_ns(stamps: np.ndarray) -> int:
    """The step period of a bag alone: the greatest common divisor of the stamps."""
    s = np.unique(stamps[stamps > 0])
    if not len(s):
        raise InputError("stamps of /pusupu/joint_states", f"{len(stamps)} messages",
                         "at least one step after step 0, to tell the control period")
    return int(np.gcd.reduce(s))


def check_topics(columnar: bagmod.ColumnarBag, path) -> None:
    """Refuse a bag without a topic the summary needs, naming those it needs and those
    it has."""
    need = required_topics()
    missing = [t for t in need if t not in columnar.types]
    if missing:
        raise InputError(f"topics of bag {path}", "missing " + ", ".join(missing),
                         "a bag of a pusupu run: its summary needs " + ", ".join(need) + "; this bag has "
                         + (", ".join(sorted(columnar.types)) or "no topic"))


def read_run_bag(path: str | Path, ctx: RunContext | None = None, recover: bool = False, with_pose: bool = False,
                 fast: bool = True, require: bool = False) -> RunBag:
    """A graph run's bag (directory or .mcap) read once (:func:`bag.read_columns`).
    ``ctx`` gives the step period, the mode and the run token (else: from the stamps, a
    lockstep run, the token of the plant's ``configured`` status); ``recover`` reads a
    damaged bag as far as it is intact; ``require`` refuses a bag without the topics
    the summary needs (:func:`check_topics`); ``with_pose`` also reads the pose
    (``arrays``: ``pose_position_m``, ``pose_quaternion``; the record's ``pose`` as the
    engine's, x, y, z [m], alpha, beta, gamma [rad]; else NaN)."""
    ctx = ctx or RunContext()
    specs = []
    for topic, fields in SIGNAL_FIELDS.items():
        fields = dict(fields, **(POSE_FIELDS if with_pose and topic == contract.TOPIC_PLATFORM_POSE else {}))
        specs.append(bagmod.TopicColumns(topic, contract.TOPIC_TYPES[topic],
                                         {n: bagmod.FieldColumn(p, w) for n, (p, w) in fields.items()},
                                         _layout(topic) if fast else None))
    # every topic read must have the installed definition: the fast layouts and the
    # decoded fields are made from it
    types = {**{t: contract.TOPIC_TYPES[t] for t in (*SIGNAL_FIELDS, contract.TOPIC_DIAGNOSTICS)},
             contract.TOPIC_PARAMETER_EVENTS: contract.PARAMETER_EVENT_TYPE}
    columnar = bagmod.read_columns(path, specs, decoded=(contract.TOPIC_DIAGNOSTICS, contract.TOPIC_PARAMETER_EVENTS),
                                   recover=recover, fast=fast,
                                   definitions={t: (ty, _definition(ty)) for t, ty in types.items()})
    if require:
        check_topics(columnar, path)
    # /diagnostics: every status, then this run's (by the run token)
    raw = []
    for _, arr in columnar.messages.get(contract.TOPIC_DIAGNOSTICS, []):
        stamp = bagmod.stamp_ns(arr)
        for st in arr.status:
            values = {kv.key: kv.value for kv in st.values}
            # level is a ROS 2 ``byte``: the decoder gives one byte (bytes) or an int
            level = st.level[0] if isinstance(st.level, (bytes, bytearray)) else int(st.level)
            raw.append((values.pop(contract.RUN_TOKEN_KEY, None),
                        Status(stamp, st.hardware_id.lstrip("/"), level, st.name, st.message, values)))
    token = ctx.run_token
    if token is None:
        configured = [t for t, s in raw if s.node == "plant" and s.message == contract.STATUS_CONFIGURED]
        token = configured[-1] if configured else None
    statuses = [s for t, s in raw if token is None or t == token]
    final = {}
    for s in statuses:
        if any(k.startswith(contract.COUNT_PREFIX) for k in s.values):
            final[s.node] = s.values
    plant_configured = [s.values for s in statuses if s.node == "plant" and s.message == contract.STATUS_CONFIGURED]
    n_sub = status_number(plant_configured[-1].get(contract.KEY_SUBSTEPS)) if plant_configured else None

    cols = columnar.columns
    js = cols.get(contract.TOPIC_JOINT_STATES)
    dt_ns = ctx.dt_ns if ctx.dt_ns is not None else _stamp_period_ns(js["stamp_ns"] if js else np.zeros(0, int))
    realtime = bool(ctx.realtime)
    optional = (contract.TOPIC_PMAC_COMMAND, contract.TOPIC_DSP_COMMAND) if realtime else ()
    steps = {t: _steps(c, dt_ns) for t, c in cols.items()}
    n = min((_leading(steps[t][0]) if t in steps else 0) for t in SIGNAL_FIELDS if t not in optional)
    arrays = {}
    for topic, fields in SIGNAL_FIELDS.items():
        fields = dict(fields, **(POSE_FIELDS if with_pose and topic == contract.TOPIC_PLATFORM_POSE else {}))
        for name, (_, width) in fields.items():
            if topic not in cols:
                a = np.full((n, width), np.nan) if topic in optional else np.zeros((0, width))
            else:
                uk, rows = steps[topic]
                col = cols[topic][name]
                if topic in optional:                 # real time: NaN where a command missed its step
                    a = np.full((n, width), np.nan)
                    keep = uk < n
                    a[uk[keep]] = col[np.flatnonzero(keep) if rows is None else rows[keep]]
                else:                                 # steps 0 .. n-1 are rows[:n]
                    a = col[:n] if rows is None else col[rows[:n]]
            arrays[name] = a.reshape(-1) if name in SCALAR_SIGNALS else a
    nan6 = np.broadcast_to(np.nan, (n, 6))            # what the bag does not carry (read-only, no memory)
    pose = nan6
    if with_pose and len(arrays["pose_position_m"]) == n:
        # lazy: the kinematics load numba and scipy, 0.27 s (median of 3); only a read with_pose needs them
        from pusupu_dynamics.kinematics import pose_from_position_quaternion
        pose = pose_from_position_quaternion(arrays["pose_position_m"], arrays["pose_quaternion"])
    record = RunRecord(t_s=np.arange(n) * dt_ns * 1e-9, slider_reference_m=arrays["slider_reference_m"],
                       encoder_position_m=arrays["encoder_position_m"], slider_position_m=nan6,
                       branch_force_N=arrays["branch_force_N"],
                       branch_force_reference_N=arrays["branch_force_reference_N"],
                       load_cell_N=arrays["load_cell_N"], speed_command_rad_s=arrays["speed_command_rad_s"],
                       torque_command_Nm=arrays["torque_command_Nm"], pose=pose, motor_torque_Nm=nan6,
                       constraint_torque_Nm=np.broadcast_to(np.nan, (n,)), meta={"n_substeps": n_sub})
    last_js = None
    if js is not None and len(js["stamp_ns"]):
        last_js = int(js["stamp_ns"][int(np.argsort(js["log_time_ns"], kind="stable")[-1])])
    return RunBag(bag=columnar, record=record, arrays=arrays, n_steps=n, dt_ns=dt_ns, realtime=realtime,
                  statuses=statuses, diagnostics_from_model_nodes=sum(s.node in contract.MODEL_NODES for s in statuses),
                  n_substeps=n_sub, last_joint_state_ns=last_js, final=final)


# --------------------------------------------------------------------------- the summary

def published_totals(final_counts: dict) -> dict[str, int]:
    """Per topic, the messages the model nodes published: the sum over nodes of the
    ``published TOPIC`` counts of each one's last status with counts
    (``{node: {topic: n}}``)."""
    out: dict[str, int] = {}
    for node in contract.MODEL_NODES:
        for t, n in final_counts.get(node, {}).items():
            out[t] = out.get(t, 0) + n
    return out


def cpu_per_step_us(cpu_s: dict[str, float], steps: int) -> dict[str, float]:
    """CPU per step [us] of each process (``cpu_s``: CPU seconds during the run, per
    node and the orchestrator) over ``steps`` steps, and ``"nodes"``: the sum over the
    nodes (contract.NODES; the orchestrator apart), the real-time issue's "CPU per
    lockstep step"."""
    n = max(int(steps), 1)
    out = {name: round(c / n * 1e6, 1) for name, c in cpu_s.items()}
    out["nodes"] = round(sum(cpu_s[name] for name in contract.NODES if name in cpu_s) / n * 1e6, 1)
    return out


def _bag_counts(rb: RunBag) -> dict[str, dict]:
    return {node: {k[len(contract.COUNT_PREFIX):]: int(v) for k, v in values.items() if k.startswith(contract.COUNT_PREFIX)}
            for node, values in rb.final.items()}


def controllers(rb: RunBag, ctx: RunContext) -> tuple[str | None, str | None]:
    """The position and force controllers: the context's, else the pmac's and dsp's
    ``configured`` statuses in the bag."""
    out = []
    for node, known in (("pmac", ctx.position_controller), ("dsp", ctx.force_controller)):
        if known is None:
            v = rb.status_values(node, contract.STATUS_CONFIGURED)
            known = None if v is None else v.get("controller")
        out.append(known)
    return out[0], out[1]


def _scenario_of_bag(rb: RunBag) -> ScenarioFacts:
    """What a bag alone tells of its scenario (robot_summary's fields): no name, the
    distribution from the planner's ``planned`` status, the rate from the stamps."""
    planned = rb.status_values("planner", "planned") or {}
    method = planned.get("method")
    return ScenarioFacts(name=None, redundant=None if method is None else method != "non_redundant",
                         distribution=method, control_rate_hz=1e9 / rb.dt_ns)


def start_noise_std_N(rb: RunBag) -> float | None:
    """The load-cell noise [N] the plant started with, from its configured status (None
    when the bag lacks it: a bag of an older version)."""
    v = (rb.status_values("plant", contract.STATUS_CONFIGURED) or {}).get(contract.KEY_LOAD_CELL_NOISE)
    return None if v is None else float(v)


def link_report(ctx: RunContext, control_period_s: float) -> dict | None:
    """The PMAC -> DSP link's ``LinkParams.report`` of a run: from its scenario, else from
    the dsp node's parameters (a run folder's params.yaml); None when neither is known."""
    link = getattr(ctx.scenario, "link", None)           # a RobotScenario has it, ScenarioFacts not
    dsp = (ctx.node_params or {}).get("dsp") or {}
    if link is None and "link_delay_s" in dsp:
        from pusupu_force_ctrl.role import link_of  # lazy: the force controllers' package (scipy), 1.25 s (median of 3)
        hold = dsp.get("setpoint_hold_periods", run_params.schemas()["dsp"].default("setpoint_hold_periods"))
        link = link_of(dsp["link_delay_s"], hold, control_period_s, "params.yaml: dsp")
    return None if link is None else link.report(control_period_s)


def summary_from_run_bag(rb: RunBag, ctx: RunContext, bag_path: str = "bag", published: dict | None = None,
                         plant_status: dict | None = None, wall_time_s: float | None = None) -> dict:
    """The summary keys a run's bag gives (docs/reference/summary-keys.md): with ``published`` (topic ->
    count) and ``plant_status`` (the plant's last status values) from a live run, else
    both from the nodes' final statuses in the bag; ``wall_time_s`` adds
    ``wall_time_s`` and ``real_time_factor`` (a live run's), else they and ``fault`` are
    left out (the bag does not know them)."""
    out: dict = {"engine": "graph", "realtime_mode": rb.realtime}
    if ctx.scenario is not None:
        out["scenario"] = ctx.scenario.name
    out["bag"] = {"path": bag_path, "truncated": rb.bag.truncated, "error": rb.bag.error}
    if published is None:
        published = published_totals(_bag_counts(rb))
    recorded = dict(rb.bag.counts)
    recorded[contract.TOPIC_DIAGNOSTICS] = rb.diagnostics_from_model_nodes
    out["topics"] = {t: {"published": published.get(t), "recorded": recorded.get(t, 0)} for t in contract.TOPIC_TYPES}
    out["topics_counts_source"] = TOPICS_COUNTS_SOURCE
    f = rb.final.get("plant", {}) if plant_status is None else plant_status
    # the mode's own keys (lockstep has no deadlines or schedule: realtime.TickTiming)
    out["timing"] = {k: status_number(f.get(k)) for k in contract.timing_keys(rb.realtime)}
    out["timing"].update({"mode": "realtime" if rb.realtime else "lockstep",
                          "steps_with_pmac_command": recorded.get(contract.TOPIC_PMAC_COMMAND, 0),
                          "steps_with_dsp_command": recorded.get(contract.TOPIC_DSP_COMMAND, 0)})
    out["scheduling"] = {node: (rb.status_values(node, contract.STATUS_CONFIGURED) or {}).get(contract.KEY_SCHEDULING)
                         for node in contract.CHAIN_NODES}
    pos, force = controllers(rb, ctx)
    rec = rb.record
    rec.wall_time_s = 0.0 if wall_time_s is None else wall_time_s
    rec.meta["load_cell_clipped"] = status_number(f.get(contract.KEY_LOAD_CELL_CLIPPED))
    rec.meta["link"] = link_report(ctx, rb.dt_ns * 1e-9)
    try:
        s = robot_summary(rec, ctx.scenario if ctx.scenario is not None else _scenario_of_bag(rb), pos, force,
                          ctx.noise_std_N if ctx.noise_std_N is not None else start_noise_std_N(rb))
        if wall_time_s is None:
            for k in ("wall_time_s", "real_time_factor", "fault"):
                s.pop(k)
        if ctx.scenario is None:
            s.pop("scenario")
        s.update(out)
        out = s
    except (InputError, ValueError, IndexError) as exc:
        out["analysis_error"] = str(exc)
    planned = ctx.planned_steps
    if planned is None:
        v = rb.status_values("plant", contract.STATUS_CONFIGURED)
        planned = None if v is None else status_number(v.get("n_steps"))
    out["steps"] = {"planned": planned, "in_bag": int(rb.n_steps)}
    if ctx.node_params is not None:
        start = {n: run_params.schemas()[n].resolved(v) for n, v in ctx.node_params.items()}
        out["parameters_at_start"] = start
        # the last step run is the last one recorded when the bag has every step the plant
        # published; else when a change came is not comparable with it
        js = out["topics"].get(contract.TOPIC_JOINT_STATES, {})
        whole = js.get("published") is not None and js.get("published") == js.get("recorded")
        changes = run_params.parameter_changes(rb.parameter_events, start, rb.last_joint_state_ns if whole else None)
        out["parameter_changes"] = changes
        out.update(parameter_change_flags(changes))
        out["gains"] = run_params.gains_summary(pos, force, run_params.controller_params(ctx.node_params))
    return out


def parameter_change_flags(changes: list[dict]) -> dict:
    """The summary's flags of run-time parameter changes (``changes``: its
    ``parameter_changes``): ``parameters_changed_during_run`` (True when a node accepted
    any change while it ran: the results are then not those of the parameters it started
    with) and ``parameter_changes_without_effect`` (the changes that came after the run's
    last step, ``took_effect`` False: accepted, but no step used them)."""
    return {"parameters_changed_during_run": bool(changes),
            "parameter_changes_without_effect": [c for c in changes if c.get("took_effect") is False]}


def figure_label(rb: RunBag, ctx: RunContext) -> str:
    pos, force = controllers(rb, ctx)
    return f"{pos} + {force}, graph"


def write_figures(out_dir: str | Path, rb: RunBag, ctx: RunContext) -> list[str]:
    """The run's figures (those of ``pusupu simulate``) into ``out_dir``; their names."""
    return write_robot_figures(Path(out_dir), rb.record, figure_label(rb, ctx))


def compare_with_inprocess(rb: RunBag, ref) -> dict:
    """max |graph - in-process| per recorded signal and overall (``max``); ``steps`` of
    each (``rb`` read ``with_pose``)."""
    from pusupu_dynamics.kinematics import orientation_quaternion  # lazy: numba and scipy, 0.27 s (see above)
    a = rb.arrays
    n = rb.n_steps
    quat = np.array([orientation_quaternion(float(p[3]), float(p[4]), float(p[5])) for p in ref.pose])
    pairs = {
        "encoder_position_m": ref.encoder_position_m, "branch_force_N": ref.branch_force_N,
        "load_cell_N": ref.load_cell_N, "speed_command_rad_s": ref.speed_command_rad_s,
        "torque_command_Nm": ref.torque_command_Nm, "pose_position_m": ref.pose[:, :3], "pose_quaternion": quat,
        "slider_reference_m": ref.slider_reference_m, "branch_force_reference_N": ref.branch_force_reference_N,
    }
    out: dict = {"steps_graph": n, "steps_inprocess": int(len(ref.t_s))}
    worst = 0.0
    for k, r in pairs.items():
        if len(r) != n:
            out[k] = None
            worst = math.inf
            continue
        d = float(np.max(np.abs(a[k] - r))) if n else 0.0
        out[k] = d
        worst = max(worst, d)
    out["max"] = worst if math.isfinite(worst) else None
    return out
