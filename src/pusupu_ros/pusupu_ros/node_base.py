"""Base for pusupu's managed nodes (rclpy's LifecycleNode with pusupu's conventions).

:class:`ManagedNode` is an ``rclpy.lifecycle.LifecycleNode`` that

* declares its parameters from a spec dict, each with a ``ParameterDescriptor``
  (description, ``FloatingPointRange``/``IntegerRange``, ``read_only``, allowed values
  for strings), so ``ros2 param describe`` shows them; values given by a YAML file in the
  standard form (``node_name: {ros__parameters: {...}}``, or ``/**``) passed with
  ``--ros-args --params-file FILE`` override the defaults; a key in that file that the
  node does not declare is an error, as everywhere in pusupu;
* uses sim time unless told otherwise (``use_sim_time`` defaults to True, docs/design.md §3.3);
  a lockstep node (``clock_from_steps = True``) sets that sim-time clock itself from
  the step it handles (:meth:`ManagedNode.set_sim_time_ns`) instead of through rclpy's
  TimeSource, whose own ``/clock`` subscription (one more Python callback and message
  conversion per step) it drops: ``use_sim_time`` still reads True and the node's clock
  still reads sim time;
* publishes ``diagnostic_msgs/DiagnosticArray`` on ``/diagnostics``
  (:meth:`ManagedNode.diagnose`);
* lets a subclass accept or refuse a run-time parameter change with a reason
  (:meth:`ManagedNode.check_parameter`) and apply accepted ones
  (:meth:`ManagedNode.on_parameters_changed`);
* has one exit hook (:meth:`ManagedNode.on_exit`) that :func:`main` always calls, after
  SIGINT/SIGTERM too, so files are closed.

:func:`main` runs a node class with rclpy's EventsExecutor (``executor="single"``: the
SingleThreadedExecutor; see :func:`make_executor`) and shuts down cleanly on
SIGINT/SIGTERM: the exit hook runs while the context is still up, so a node can still
publish (its last record block) on the way out.

Spec format (defaults come from the package's shipped YAML, not from code)::

    {"noise_std_N": {"default": 0.5, "description": "load-cell noise, 1 sigma [N]",
                     "range": (0.0, 50.0), "read_only": False},
     "mode": {"default": "speed", "description": "...", "choices": ["speed", "torque"]}}

``range`` is ``(lo, hi)`` or ``(lo, hi, step)``; a float default gives a
FloatingPointRange, an int default an IntegerRange.
"""

from __future__ import annotations

import cProfile
import ctypes
import functools
import math
import os
import signal
import sys
import time
import traceback
from pathlib import Path
from typing import Any, Callable, Mapping, Sequence

import rclpy
import yaml
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from lifecycle_msgs.srv import GetState
from rcl_interfaces.msg import (FloatingPointRange, IntegerRange, ParameterDescriptor,
                                SetParametersResult)
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.lifecycle import LifecycleNode, LifecycleState, TransitionCallbackReturn
from rclpy.clock import ClockType
from rclpy.parameter import Parameter
from rclpy.signals import SignalHandlerOptions
from rclpy.time import Time

try:                                           # experimental in rclpy 7: may be missing
    from rclpy.experimental.events_executor import EventsExecutor
except (ImportError, AttributeError):
    EventsExecutor = None

from pusupu_common.config import check_keys, read_yaml
from pusupu_common import contract
from pusupu_ros import rclpy_adapter
from pusupu_ros.qos import DIAGNOSTICS_QOS
from pusupu_common.validation import InputError, one_of

__all__ = ["ManagedNode", "main", "make_executor", "die_with_parent", "end_orphan", "PARENT_PID_ENV",
           "PARENT_DEATH_SIGNAL", "ORPHAN_EXIT_S",
           "RUN_TOKEN_ENV", "RUN_TOKEN_KEY", "LOCK_PARAMETERS_ENV", "LOCKED_REASON", "read_params_file", "write_params_file",
           "params_file_args", "SPEC_KEYS", "TransitionCallbackReturn", "LifecycleState"]

SPEC_KEYS = frozenset({"default", "description", "range", "read_only", "choices", "type", "unit"})
# "type" is needed only for an empty-list default, whose element type cannot be inferred
_ARRAY_TYPES = {"string_array": Parameter.Type.STRING_ARRAY, "double_array": Parameter.Type.DOUBLE_ARRAY,
                "integer_array": Parameter.Type.INTEGER_ARRAY, "bool_array": Parameter.Type.BOOL_ARRAY}
_LEVELS = {"OK": DiagnosticStatus.OK, "WARN": DiagnosticStatus.WARN,
           "ERROR": DiagnosticStatus.ERROR, "STALE": DiagnosticStatus.STALE}
# parameters every rclpy node may receive from a params file without declaring them itself
_STANDARD_PARAMS = frozenset({"use_sim_time", "start_type_description_service"})
#: the orchestrator gives each run's nodes a token in this variable; every status they
#: send carries it under RUN_TOKEN_KEY, so the orchestrator listens to its own nodes only
RUN_TOKEN_ENV = "PUSUPU_RUN_TOKEN"
RUN_TOKEN_KEY = contract.RUN_TOKEN_KEY
#: "1" (set by the orchestrator for ``pusupu run --lock-parameters``): the node refuses
#: every parameter change while it runs, with :data:`LOCKED_REASON`
LOCK_PARAMETERS_ENV = "PUSUPU_LOCK_PARAMETERS"
LOCKED_REASON = ("parameters are locked for this run (pusupu run --lock-parameters, "
                 "graph.yaml lock_parameters: true)")


# --------------------------------------------------------------------------- params files

def read_params_file(path: str | Path, node_name: str) -> dict:
    """The ``ros__parameters`` for ``node_name`` in a standard ROS params file (entries
    under ``/**`` and under the node's name, the latter winning), checked for shape."""
    data = read_yaml(path)
    out: dict = {}
    for key in ("/**", node_name, "/" + node_name.lstrip("/")):
        if key in data:
            section = data[key]
            check_keys(section, {"ros__parameters"}, where=f"{path}: {key}")
            params = section["ros__parameters"]
            if not isinstance(params, Mapping):
                raise InputError(f"{key}.ros__parameters", params, "a mapping of parameter names to values", str(path))
            out.update(params)
    return out


def write_params_file(path: str | Path, params_by_node: Mapping[str, Mapping[str, Any]]) -> Path:
    """Write a standard ROS params file ``{node: {ros__parameters: {...}}}``."""
    path = Path(path)
    path.write_text(yaml.safe_dump({n: {"ros__parameters": dict(p)} for n, p in params_by_node.items()},
                                   sort_keys=False))
    return path


def params_file_args(path: str | Path) -> list[str]:
    """Command-line arguments that hand a params file to a node."""
    return ["--ros-args", "--params-file", str(path)]


# --------------------------------------------------------------------------- the node

_TRANSITION_CALLBACKS = ("on_configure", "on_cleanup", "on_shutdown", "on_activate", "on_deactivate", "on_error")


def _logged_transition(cb):
    """``cb`` that logs an exception it raises (once, where it was raised) and raises it on."""
    @functools.wraps(cb)
    def run(self, state):
        try:
            return cb(self, state)
        except Exception as exc:
            if not getattr(exc, "pusupu_logged", False):     # a subclass's super() call logged it
                exc.pusupu_logged = True
                self.get_logger().error(f"{cb.__name__} raised:\n{traceback.format_exc()}")
            raise
    return run


def _descriptor(name: str, spec: Mapping[str, Any]) -> tuple[Any, ParameterDescriptor]:
    check_keys(spec, {"default", "description"}, SPEC_KEYS - {"default", "description"}, where=f"parameter {name}")
    default = spec["default"]
    d = ParameterDescriptor(name=name, description=str(spec["description"]),
                            read_only=bool(spec.get("read_only", False)))
    if "range" in spec:
        r = tuple(spec["range"])
        if len(r) not in (2, 3) or r[0] > r[1]:
            raise InputError(f"range of parameter {name}", r, "(lo, hi) or (lo, hi, step) with lo <= hi")
        if isinstance(default, bool) or not isinstance(default, (int, float)):
            raise InputError(f"range of parameter {name}", r, "only for int or float parameters")
        if isinstance(default, int):
            d.integer_range = [IntegerRange(from_value=int(r[0]), to_value=int(r[1]),
                                            step=int(r[2]) if len(r) == 3 else 0)]
        else:
            d.floating_point_range = [FloatingPointRange(from_value=float(r[0]), to_value=float(r[1]),
                                                         step=float(r[2]) if len(r) == 3 else 0.0)]
    if "choices" in spec:
        d.additional_constraints = "one of: " + ", ".join(map(str, spec["choices"]))
    elif "unit" in spec:          # a quantity (the schemas' unit; "-": dimensionless)
        d.additional_constraints = f"unit: {spec['unit']}"
    return default, d


class ManagedNode(LifecycleNode):
    """A pusupu lifecycle node: parameters from a spec, /diagnostics, sim time, hooks.

    Class attribute ``clock_from_steps``: True for a node whose sim time comes from the
    lockstep messages it handles; it calls :meth:`set_sim_time_ns` each step and has no
    TimeSource ``/clock`` subscription (measured: ~30 us of CPU per step and node).

    Args:
        node_name: the ROS node name.
        parameter_spec: ``{name: {"default", "description", ["range"], ["read_only"], ["choices"]}}``.
        use_sim_time: default for ``use_sim_time`` when neither the command line nor a
            params file sets it.
        **kwargs: passed to ``LifecycleNode`` (namespace, cli_args, parameter_overrides, ...).
    """

    def __init__(self, node_name: str, parameter_spec: Mapping[str, Mapping[str, Any]] | None = None,
                 *, use_sim_time: bool = True, **kwargs):
        super().__init__(node_name, **kwargs)
        self.exit_code = 0
        self._exited = False
        self._spec = dict(parameter_spec or {})
        self._choices = {n: list(s["choices"]) for n, s in self._spec.items() if "choices" in s}
        # the overrides (params files + parameter_overrides) of names not declared yet: no
        # public rclpy API (rclpy_adapter)
        overrides = rclpy_adapter.parameter_overrides(self)
        if "use_sim_time" not in overrides:
            self.set_parameters([Parameter("use_sim_time", Parameter.Type.BOOL, bool(use_sim_time))])
        unknown = sorted(set(overrides) - set(self._spec) - _STANDARD_PARAMS)
        if unknown:
            raise InputError(f"parameter {unknown[0]!r} of node {self.get_name()}",
                             overrides[unknown[0]].value,
                             "one of the declared parameters: " + ", ".join(sorted(self._spec)))
        for name, spec in self._spec.items():
            default, descriptor = _descriptor(name, spec)
            if "type" in spec:
                if spec["type"] not in _ARRAY_TYPES:
                    raise InputError(f"type of parameter {name}", spec["type"], "one of " + ", ".join(_ARRAY_TYPES))
                ptype = _ARRAY_TYPES[spec["type"]]
                if default:          # a non-empty list types itself (and may be read-only)
                    self.declare_parameter(name, list(default), descriptor)
                else:
                    self.declare_parameter(name, ptype, descriptor)
                    if name not in overrides:
                        self.set_parameters([Parameter(name, ptype, list(default))])
            else:
                self.declare_parameter(name, default, descriptor)
            self._check_choice(name, self.get_parameter(name).value, raise_=True)
        self._diagnostics = self.create_publisher(DiagnosticArray, contract.TOPIC_DIAGNOSTICS, DIAGNOSTICS_QOS)
        token = os.environ.get(RUN_TOKEN_ENV, "")
        self._token_kv = [KeyValue(key=RUN_TOKEN_KEY, value=token)] if token else []
        self._sim_ns = -1
        self._clock_subs_before: list = []
        self._drop_clock_subscription()
        self._guard_lifecycle()
        # from here on a change comes from outside (the declarations above are done)
        self._parameters_locked = os.environ.get(LOCK_PARAMETERS_ENV, "") == "1"
        self.add_on_set_parameters_callback(self._on_set_parameters)
        self.add_post_set_parameters_callback(self._post_set_parameters)

    # -- lifecycle guards
    def __init_subclass__(cls, **kwargs):
        """Every transition callback a subclass defines (``on_configure``...) logs an
        exception it raises before rclpy turns it into ERROR silently (rclpy 7.1.6 calls
        the callbacks bound at construction, so the wrapped methods are those called)."""
        super().__init_subclass__(**kwargs)
        for name in _TRANSITION_CALLBACKS:
            if name in cls.__dict__:
                setattr(cls, name, _logged_transition(cls.__dict__[name]))

    def _guard_lifecycle(self) -> None:
        """A fix over rclpy 7.1.6's LifecycleNode: a ``change_state`` request for a
        transition not valid in the current state raises inside the service callback
        and kills the executor (the node dies); here it answers ``success=False``
        (:func:`rclpy_adapter.guard_change_state`). An exception in a transition callback
        is logged (:meth:`__init_subclass__`)."""
        get_state = self._lifecycle_service(GetState)

        def refused(req, exc):
            # the state as the node's get_state service answers it
            state = get_state.callback(GetState.Request(), GetState.Response()).current_state.label
            self.get_logger().warning(f"refused lifecycle transition id={req.transition.id} "
                                      f"label={req.transition.label!r} in state {state}: {exc}")
        rclpy_adapter.guard_change_state(self, refused)

    def _lifecycle_service(self, srv_type):
        """The node's lifecycle service of type ``srv_type`` (None when rclpy made none:
        ``enable_communication_interface=False``)."""
        return next((s for s in self.services if s.srv_type is srv_type), None)

    # -- parameters
    def param(self, name: str) -> Any:
        """Current value of a declared parameter."""
        return self.get_parameter(name).value

    def check_parameter(self, name: str, value: Any) -> str | None:
        """Hook: return a reason to refuse a run-time change of ``name`` to ``value``, or
        None to accept. Ranges, types and read_only are already enforced by rclpy."""
        return None

    def on_parameters_changed(self, changed: dict[str, Any]) -> None:
        """Hook: apply accepted run-time changes (called after they are set)."""

    def _check_choice(self, name: str, value: Any, raise_: bool = False) -> str | None:
        """None if ``value`` is allowed for ``name``, else the reason (raised as InputError
        with ``raise_``)."""
        if name not in self._choices:
            return None
        try:
            one_of(name, value, self._choices[name], self.get_name())
        except InputError as exc:
            if raise_:
                raise
            return str(exc)
        return None

    @property
    def parameters_locked(self) -> bool:
        """True when the node refuses every parameter change (:data:`LOCK_PARAMETERS_ENV`)."""
        return self._parameters_locked

    def _on_set_parameters(self, parameters: list[Parameter]) -> SetParametersResult:
        if any(p.name == "use_sim_time" for p in parameters):
            self._clock_subs_before = self._clock_subscriptions()
        if self._parameters_locked:
            self.get_logger().warning(f"refused parameter change of {', '.join(p.name for p in parameters)}: "
                                      f"{LOCKED_REASON}")
            return SetParametersResult(successful=False, reason=LOCKED_REASON)
        for p in parameters:
            if p.name not in self._spec:
                continue
            reason = self._check_choice(p.name, p.value) or self.check_parameter(p.name, p.value)
            if reason:
                self.get_logger().warning(f"refused parameter change: {reason}")
                return SetParametersResult(successful=False, reason=reason)
        return SetParametersResult(successful=True)

    # -- spinning
    #: > 0 for a node off the lockstep's critical path (the recorder, the planner that
    #: streams ahead): after an event, :func:`main` sleeps this long [s] and then takes
    #: everything that arrived meanwhile in one go, instead of one wake-up per message
    #: (measured: a process woken for each message spends several times the CPU per
    #: message of one that takes them in bursts). Needs :meth:`progress`.
    spin_batch_s = 0.0

    def progress(self) -> int:
        """A counter of the node's message callbacks (for ``spin_batch_s``)."""
        return 0

    # -- a node's own loop
    def loop_pending(self) -> bool:
        """True when the node wants :func:`main` to call :meth:`run_loop` (the plant's
        real-time servo loop); checked between executor calls."""
        return False

    def run_loop(self, spin_once, running) -> None:
        """Hook: a loop of the node's own that serves the executor with ``spin_once(timeout)``
        while it waits and returns when ``running()`` turns False (a stop signal)."""

    # -- sim time
    clock_from_steps = False

    def _clock_subscriptions(self) -> list:
        return [sub for sub in self.subscriptions if sub.topic_name == contract.TOPIC_CLOCK]

    def _drop_clock_subscription(self, before: list | None = None) -> None:
        """Destroy the ``/clock`` subscription of the node's TimeSource: in ``__init__``
        every ``/clock`` subscription (the node's own come later), after a
        ``use_sim_time`` change the ones that change made (``before``: those that existed
        before it; :meth:`_on_set_parameters` runs before the TimeSource's callback,
        which subscribes again when ``use_sim_time`` turns on)."""
        if not self.clock_from_steps:
            return
        for sub in self._clock_subscriptions():
            if before is None or all(sub is not b for b in before):
                self.destroy_subscription(sub)

    def set_sim_time_ns(self, ns: int) -> None:
        """Set the node's sim-time clock to ``ns`` (what TimeSource does for a /clock
        message); a node with ``clock_from_steps`` calls it for each step it handles."""
        if ns != self._sim_ns:
            self._sim_ns = ns
            self.get_clock().set_ros_time_override(Time(nanoseconds=ns, clock_type=ClockType.ROS_TIME))

    def _post_set_parameters(self, parameters: list[Parameter]) -> None:
        if any(p.name == "use_sim_time" for p in parameters):
            self._drop_clock_subscription(self._clock_subs_before)    # TimeSource re-subscribes
        changed = {p.name: p.value for p in parameters if p.name in self._spec}
        if changed:
            self.on_parameters_changed(changed)

    # -- diagnostics
    def diagnose(self, level: str, message: str, values: Mapping[str, Any] | None = None,
                 name: str | None = None) -> DiagnosticStatus:
        """Publish one status (level ``OK``, ``WARN``, ``ERROR`` or ``STALE``) with
        key-values on ``/diagnostics``, stamped with the node's clock (sim time)."""
        if level not in _LEVELS:
            raise InputError("diagnostic level", level, "one of " + ", ".join(_LEVELS))
        status = DiagnosticStatus(level=_LEVELS[level], name=f"{self.get_name()}: {name or self.get_name()}",
                                  message=str(message), hardware_id=self.get_fully_qualified_name(),
                                  values=[KeyValue(key=str(k), value=str(v)) for k, v in (values or {}).items()]
                                  + self._token_kv)
        arr = DiagnosticArray(status=[status])
        arr.header.stamp = self.get_clock().now().to_msg()
        self._diagnostics.publish(arr)
        return status

    # -- exit
    def on_exit(self) -> None:
        """Hook: release resources (close files). Called once, by :func:`main` after the
        executor stops (signal, shutdown) and by the shutdown transition."""

    def drain(self, spin_once: Callable[[float], None]) -> None:
        """Hook: the node is told to stop (a signal, its parent gone) and may still take
        what is on its way with ``spin_once(timeout_s)`` before :meth:`on_exit`."""

    def exit(self) -> None:
        """Run :meth:`on_exit` once."""
        if not self._exited:
            self._exited = True
            self.on_exit()

    @_logged_transition
    def on_shutdown(self, state: LifecycleState) -> TransitionCallbackReturn:
        self.exit()
        return super().on_shutdown(state)


# --------------------------------------------------------------------------- main

def make_executor(kind: str = "events", context=None):
    """``events``: rclpy's EventsExecutor (lower latency: bench/bench_rtt.py measured a
    median/p99 round trip of 0.21/0.44 ms against 0.36/0.73 ms for the
    SingleThreadedExecutor); ``single``: the SingleThreadedExecutor, also used when the
    EventsExecutor is not available.

    Drive either with ``spin_once`` in a loop, as :func:`main` does: with rclpy 7.1.6's
    EventsExecutor, ``spin()`` dispatched nothing (lifecycle services unanswered) and
    ignored SIGINT here."""
    if kind not in ("events", "single"):
        raise InputError("executor", kind, "events or single")
    if kind == "events" and EventsExecutor is not None:
        try:
            return EventsExecutor(context=context)
        except (ImportError, AttributeError):
            pass
    return SingleThreadedExecutor(context=context)


def _start_profile():
    """cProfile of the spin loop when ``PUSUPU_PROFILE_DIR`` is set (a developer tool:
    ``<dir>/<node>.prof`` is written at exit; read it with ``python -m pstats``)."""
    if not os.environ.get("PUSUPU_PROFILE_DIR"):
        return None
    prof = cProfile.Profile(time.thread_time)   # CPU of the spinning thread, not wall
    prof.enable()
    return prof


def _stop_profile(prof, name: str) -> None:
    if prof is None:
        return
    prof.disable()
    out = Path(os.environ["PUSUPU_PROFILE_DIR"])
    out.mkdir(parents=True, exist_ok=True)
    prof.dump_stats(str(out / f"{name}.prof"))
    tick = os.sysconf("SC_CLK_TCK")
    lines = []
    for task in sorted(Path("/proc/self/task").iterdir()):
        try:
            comm = (task / "comm").read_text().strip()
            f = (task / "stat").read_text().rsplit(")", 1)[1].split()
            lines.append(f"{task.name} {comm} {(int(f[11]) + int(f[12])) / tick:.2f}")
        except OSError:
            pass
    (out / f"{name}.threads").write_text("\n".join(lines) + "\n")


#: set by the orchestrator's Supervisor in each child's environment: the pid the child
#: must end with (see :func:`die_with_parent`)
PARENT_PID_ENV = "PUSUPU_PARENT_PID"
_PR_SET_PDEATHSIG = 1     # linux/prctl.h
#: signal the kernel sends a node when its parent dies (:func:`die_with_parent`): SIGCONT,
#: the one signal that also resumes a stopped process
PARENT_DEATH_SIGNAL = signal.SIGCONT
#: wall time an orphaned node has to close its files before the kernel ends it [s]: as
#: long as the supervisor's SIGINT + SIGTERM waits (supervisor.Supervisor.stop)
ORPHAN_EXIT_S = 15


def die_with_parent(signum: int = PARENT_DEATH_SIGNAL) -> int | None:
    """Ask the kernel to send ``signum`` when the process that started this one dies,
    however it dies (SIGKILL included), if ``$PUSUPU_PARENT_PID`` names that parent.
    Returns that pid, or None when not started by a supervisor. Exits at once (code 1)
    when the parent is already gone (it died between the fork and this call).

    The signal is SIGCONT, not SIGTERM: a node stopped with SIGSTOP (or Ctrl-Z) keeps a
    SIGTERM pending and never acts on it, so it outlived its run; SIGCONT resumes it, and
    :func:`main`'s handler then ends it as a SIGTERM would (files closed, bag finished),
    with the kernel's SIGALRM (:func:`end_orphan`) as the second stage. SIGKILL would end
    a stopped node too, but the recorder could not close its bag."""
    value = os.environ.get(PARENT_PID_ENV, "")
    if not value.isdigit():
        return None
    parent = int(value)
    try:
        ctypes.CDLL(None, use_errno=True).prctl(_PR_SET_PDEATHSIG, int(signum), 0, 0, 0)
    except (OSError, AttributeError):
        pass              # not Linux: the parent-pid watch in main() still ends the node
    if os.getppid() != parent:
        print(f"parent process {parent} is gone; not starting", file=sys.stderr)
        raise SystemExit(1)
    return parent


def end_orphan(after_s: float = ORPHAN_EXIT_S) -> None:
    """The second stage for a node whose parent is gone: the kernel ends this process with
    SIGALRM (its default action: terminate) in ``after_s`` unless it has exited by then,
    whatever its Python code is doing. Cannot be undone (SIGALRM's disposition is reset
    to the default)."""
    signal.signal(signal.SIGALRM, signal.SIG_DFL)
    signal.alarm(max(1, int(math.ceil(after_s))))


def _orphaned(parent: int | None) -> bool:
    return parent is not None and os.getppid() != parent


def main(node_factory: Callable[..., ManagedNode], args: Sequence[str] | None = None,
         executor: str = "events", **node_kwargs) -> int:
    """Run one node until SIGINT/SIGTERM/SIGHUP (a flag its loop checks), then call its
    exit hook, destroy it and shut rclpy down.
    Returns the node's ``exit_code`` (0 unless the node set it).

    Started by the orchestrator (``$PUSUPU_PARENT_PID``), the node also ends when that
    process dies, stopped (SIGSTOP) or not: SIGCONT from the kernel (:func:`die_with_parent`)
    and, as a fallback, a check of the parent pid in the spin loop (at least every 0.1 s
    when idle, every 64 events when busy), then :func:`end_orphan` as the second stage."""
    # SIGINT/SIGTERM/SIGHUP set a flag that the loop checks (at least every 0.1 s),
    # instead of rclpy's handlers, which shut the context down at once: the node must
    # still publish on exit (its last record block for the bag) before the context goes.
    # SIGCONT sets it when the parent is gone (the kernel's parent-death signal); a plain
    # resume (the supervisor's SIGCONT after its SIGINT, kill -CONT) changes nothing.
    stop = []
    watched: list[int] = []         # the parent, once the kernel watches it

    def on_signal(signum, frame):
        stop.append(signum)

    def on_continue(signum, frame):
        if watched and _orphaned(watched[0]):
            stop.append(signum)
    for sig in (signal.SIGINT, signal.SIGTERM, signal.SIGHUP):
        signal.signal(sig, on_signal)
    signal.signal(PARENT_DEATH_SIGNAL, on_continue)
    parent = die_with_parent()
    if parent is not None:
        watched.append(parent)
    rclpy.init(args=list(sys.argv if args is None else args), signal_handler_options=SignalHandlerOptions.NO)
    node = None
    try:
        node = node_factory(**node_kwargs)
        ex = make_executor(executor)
        ex.add_node(node)
        profile = _start_profile()
        try:
            # spin_once in a loop, not spin(): with rclpy 7.1.6's EventsExecutor, spin()
            # dispatched nothing and ignored SIGINT (measured here); spin_once works for
            # both executors and returns at least every 0.1 s to check the context.
            ctx_ok, spin_once = rclpy.get_default_context().ok, ex.spin_once   # one event per call

            def ok():
                return not stop and ctx_ok()
            batch_s = float(node.spin_batch_s)
            if batch_s > 0:
                progress, sleep = node.progress, time.sleep
                while ok() and not _orphaned(parent):
                    spin_once(0.1)
                    sleep(batch_s)
                    while True:          # what arrived meanwhile, until a call takes no message
                        n = progress()   # (no ok() per message: a shut-down context takes none)
                        spin_once(0.0)
                        if progress() == n:
                            break
            # one event per iteration; the context is checked every 64 events only (it
            # goes down only through us or a shutdown transition): rclpy's ok() takes a
            # lock and costs ~5 us, two or three times per step
            pending, n = node.loop_pending, 0
            while not stop:
                if pending():
                    node.run_loop(spin_once, ok)
                else:
                    spin_once(0.1)
                    if _orphaned(parent):
                        break
                n += 1
                if not n & 63 and (not ctx_ok() or _orphaned(parent)):
                    break
            if _orphaned(parent):
                end_orphan()
                node.get_logger().error(f"parent process {parent} is gone: ending (at the latest in "
                                        f"{ORPHAN_EXIT_S} s)")
            if ctx_ok():
                node.drain(spin_once)
        except (KeyboardInterrupt, ExternalShutdownException):
            pass
        finally:
            _stop_profile(profile, node.get_name())
            node.exit()
    except InputError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    finally:
        if node is not None:
            try:
                node.destroy_node()
            except Exception:  # noqa: BLE001 - context may already be gone
                pass
        rclpy.try_shutdown()
    return int(node.exit_code) if node is not None else 1
