"""Child-process management for the orchestrator.

* :func:`reserve_domain_id` picks a ROS_DOMAIN_ID nobody on this machine uses (or the
  user's ROS_DOMAIN_ID) and holds a lock file on it while the run lasts.
* :class:`Supervisor` starts the node processes (each in its own session, so a Ctrl-C at
  the terminal reaches only the orchestrator, which then stops them in order), with
  that domain and ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST; notices a child that died
  (which, exit code, when); stops all children (SIGINT, then SIGTERM, then SIGKILL
  after timeouts, in reverse start order so the recorder started first stops last)
  and reports exit codes.
* Graph and lifecycle: the parent runs one small rclpy node (``pusupu_orchestrator``)
  in its own rclpy Context on that domain (created lazily by :meth:`Supervisor.ros`),
  which waits for the node names to appear and drives lifecycle transitions through
  the standard ``/<node>/change_state`` and ``/<node>/get_state`` services, exactly as
  ``ros2 lifecycle set`` does.
"""

from __future__ import annotations

import contextlib
import errno
import fcntl
import os
import random
import signal
import socket
import subprocess
import sys
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable, Iterable, Sequence

import rclpy
from lifecycle_msgs.msg import Transition
from lifecycle_msgs.srv import ChangeState, GetState
from rclpy.context import Context
from rclpy.executors import SingleThreadedExecutor
from rclpy.signals import SignalHandlerOptions

from pusupu_common.stop_signals import STOP_SIGNALS
from pusupu_common.validation import InputError

# Fast DDS / RTPS well-known ports (RTPS 2.x spec, section 9.6.1.1): PB + DG * domain
# + d1 (+ PG * participant) for the first participant's unicast metatraffic port.
_PB, _DG, _D1 = 7400, 250, 10
MAX_DOMAIN_ID = 232            # the largest id whose ports fit in 16 bits on Linux
_LOCK_DIR = Path(os.environ.get("TMPDIR", "/tmp"))


@dataclass
class DomainLease:
    """A ROS domain id held for this process (lock files released on :meth:`release`;
    the kernel releases them too when the process dies, SIGKILL included)."""
    domain_id: int
    _fd: int | None = None
    _run_fd: int | None = None

    def release(self) -> None:
        for attr in ("_fd", "_run_fd"):
            fd = getattr(self, attr)
            if fd is not None:
                os.close(fd)
                setattr(self, attr, None)


def _try_lock(path: Path) -> int | None:
    """An fd holding an exclusive flock on ``path``, or None when another process holds it."""
    fd = os.open(path, os.O_CREAT | os.O_RDWR, 0o666)
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except OSError as exc:
        os.close(fd)
        if exc.errno in (errno.EWOULDBLOCK, errno.EACCES):
            return None
        raise
    return fd


def run_lock_path(domain_id: int) -> Path:
    """One pusupu run per domain: the lock a run holds while it lasts. (Apart from the
    reservation lock of :func:`reserve_domain_id`, which a test fixture may hold for the
    domain it hands to ``pusupu run`` in ROS_DOMAIN_ID.)"""
    return _LOCK_DIR / f"pusupu_run_{int(domain_id)}.lock"


def claim_run_domain(respect_env: bool = True) -> DomainLease:
    """The domain of one ``pusupu run`` (:func:`reserve_domain_id`) plus its run lock;
    ``InputError`` (exit 2) when another pusupu run holds that domain."""
    lease = reserve_domain_id(respect_env)
    fd = _try_lock(run_lock_path(lease.domain_id))
    if fd is None:
        lease.release()
        raise InputError("ROS_DOMAIN_ID", lease.domain_id,
                         "a domain no other pusupu run is using (another pusupu run holds "
                         f"{run_lock_path(lease.domain_id)}; unset ROS_DOMAIN_ID to get a free one)")
    lease._run_fd = fd
    return lease


def _port_free(port: int) -> bool:
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    try:
        s.bind(("127.0.0.1", port))
        return True
    except OSError:
        return False
    finally:
        s.close()


_PG = 2                        # RTPS participant gain: participant i adds PG * i


def participant_port(domain_id: int, index: int = 0) -> int:
    """The unicast metatraffic port of participant ``index`` on ``domain_id`` (RTPS
    well-known ports: PB + DG * domain + d1 + PG * index)."""
    return _PB + _DG * int(domain_id) + _D1 + _PG * index


def participants_on_domain(domain_id: int, max_participants: int = 120) -> int:
    """How many DDS participants on this machine are on ``domain_id`` now: their unicast
    metatraffic ports (one per participant index, bound as long as it lives) taken.
    Exact and immediate, unlike discovery; says nothing of their node names."""
    ports = [participant_port(domain_id, i) for i in range(max_participants)]
    return sum(not _port_free(p) for p in ports if p <= 65535)     # domain 232 ends at the top


def ephemeral_port_range() -> tuple[int, int]:
    """The kernel's range for ephemeral (automatically bound) ports, Linux's default when
    it cannot be read."""
    try:
        low, high = (int(v) for v in Path("/proc/sys/net/ipv4/ip_local_port_range").read_text().split())
    except (OSError, ValueError):
        return 32768, 60999
    return low, high


def reserve_domain_id(respect_env: bool = True, candidates: Iterable[int] | None = None) -> DomainLease:
    """A free ROS domain id: the user's ``ROS_DOMAIN_ID`` when set (and ``respect_env``),
    else one in 1..MAX_DOMAIN_ID, tried in random order, whose first participant port
    nobody has bound and whose lock file (``/tmp/pusupu_domain_<id>.lock``) no other
    pusupu process holds."""
    if respect_env and os.environ.get("ROS_DOMAIN_ID", "").strip():
        value = os.environ["ROS_DOMAIN_ID"].strip()
        if not value.isdigit() or int(value) > MAX_DOMAIN_ID:
            raise InputError("ROS_DOMAIN_ID", value, f"an integer 0..{MAX_DOMAIN_ID}")
        return DomainLease(int(value))
    ids = list(candidates) if candidates is not None else list(range(1, MAX_DOMAIN_ID + 1))
    random.shuffle(ids)
    # ids whose ports lie in the kernel's ephemeral range last (a stable sort keeps the
    # shuffle within each group): any outgoing connection may take such a port at any time
    low, high = ephemeral_port_range()
    ids.sort(key=lambda d: low <= participant_port(d) <= high)
    for d in ids:
        fd = _try_lock(_LOCK_DIR / f"pusupu_domain_{d}.lock")
        if fd is None or not _try_free_run_lock(d):
            if fd is not None:
                os.close(fd)
            continue
        if _port_free(participant_port(d)) and _port_free(participant_port(d, 1)):
            return DomainLease(d, fd)
        os.close(fd)
    raise RuntimeError("no free ROS domain id found (all locked or in use)")


def _try_free_run_lock(domain_id: int) -> bool:
    """True when no pusupu run holds ``domain_id`` (its run lock is free right now)."""
    fd = _try_lock(run_lock_path(domain_id))
    if fd is None:
        return False
    os.close(fd)
    return True


# --------------------------------------------------------------------------- children

@dataclass
class ChildSpec:
    """One child process: the ROS node name it will create and its command line."""
    name: str
    argv: list[str]
    env: dict[str, str] = field(default_factory=dict)

    @classmethod
    def module(cls, name: str, module: str, *args: str, python: str | None = None,
               env: dict[str, str] | None = None) -> "ChildSpec":
        """``python -m module args...``"""
        return cls(name, [python or sys.executable, "-m", module, *args], dict(env or {}))


@dataclass
class Child:
    spec: ChildSpec
    proc: subprocess.Popen | None = None
    started_at: float = 0.0           # time.monotonic()
    exited_at: float | None = None    # time.monotonic() when first seen dead
    returncode: int | None = None
    log_path: Path | None = None

    @property
    def name(self) -> str:
        return self.spec.name


@dataclass
class ChildExit:
    """A child seen dead: which, its exit code (negative = killed by that signal), when
    (seconds since the supervisor started it)."""
    name: str
    returncode: int
    after_s: float


class Supervisor:
    """Starts, watches and stops the node processes of one run.

    Args:
        specs: the children, in start order.
        domain_id: ROS domain for all of them; ``None`` reserves one
            (:func:`reserve_domain_id`, honouring a user-set ROS_DOMAIN_ID).
        lease: a domain already held (:func:`claim_run_domain`); released by :meth:`close`.
        log_dir: when given, each child's stdout+stderr go to ``<log_dir>/<name>.log``;
            else they are inherited.
    """

    def __init__(self, specs: Sequence[ChildSpec], domain_id: int | None = None,
                 log_dir: str | Path | None = None, lease: DomainLease | None = None):
        names = [s.name for s in specs]
        if len(set(names)) != len(names):
            raise InputError("node names", names, "distinct names, one per child")
        if lease is not None:
            self._lease = lease
        else:
            self._lease = reserve_domain_id() if domain_id is None else DomainLease(int(domain_id))
        self.domain_id = self._lease.domain_id
        self.children: dict[str, Child] = {s.name: Child(s) for s in specs}
        self.log_dir = Path(log_dir) if log_dir is not None else None
        self._ros: LifecycleClient | None = None
        self._t0 = time.monotonic()

    def env(self) -> dict[str, str]:
        env = os.environ.copy()
        env["ROS_DOMAIN_ID"] = str(self.domain_id)
        env["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
        env["PYTHONUNBUFFERED"] = "1"
        # the children end with this process, however it ends (node_base.die_with_parent)
        env["PUSUPU_PARENT_PID"] = str(os.getpid())
        return env

    # -- start / watch
    def start(self) -> None:
        """Start every child (own session: terminal signals reach only the parent)."""
        base = self.env()
        if self.log_dir is not None:
            self.log_dir.mkdir(parents=True, exist_ok=True)
        for child in self.children.values():
            env = dict(base, **child.spec.env)
            out = None
            if self.log_dir is not None:
                child.log_path = self.log_dir / f"{child.name}.log"
                out = open(child.log_path, "wb")
            try:
                with stop_signals_not_ignored():
                    child.proc = subprocess.Popen(child.spec.argv, env=env, start_new_session=True,
                                                  stdout=out, stderr=subprocess.STDOUT if out else None)
            finally:
                if out is not None:
                    out.close()
            child.started_at = time.monotonic()

    def poll(self) -> list[ChildExit]:
        """Children that have exited since the last call (each reported once)."""
        died = []
        for child in self.children.values():
            if child.proc is None or child.returncode is not None:
                continue
            rc = child.proc.poll()
            if rc is not None:
                child.returncode, child.exited_at = rc, time.monotonic()
                died.append(ChildExit(child.name, rc, child.exited_at - child.started_at))
        return died

    def exit_codes(self) -> dict[str, int | None]:
        self.poll()
        return {c.name: c.returncode for c in self.children.values()}

    # -- stop
    def stop(self, names: Iterable[str] | None = None, sigint_timeout_s: float = 10.0,
             sigterm_timeout_s: float = 5.0) -> dict[str, int | None]:
        """Stop children (all by default) one by one in reverse start order: SIGINT, wait
        ``sigint_timeout_s``; then SIGTERM, wait ``sigterm_timeout_s``; then SIGKILL.
        Returns every child's exit code."""
        order = list(self.children) if names is None else list(names)
        for name in reversed(order):
            child = self.children[name]
            if child.proc is None:
                continue
            for sig, timeout in ((signal.SIGINT, sigint_timeout_s), (signal.SIGTERM, sigterm_timeout_s),
                                 (signal.SIGKILL, 5.0)):
                if child.proc.poll() is not None:
                    break
                try:
                    os.kill(child.proc.pid, sig)
                    if sig != signal.SIGKILL:
                        os.kill(child.proc.pid, signal.SIGCONT)   # a stopped (T) child acts on it
                except ProcessLookupError:
                    break
                try:
                    child.proc.wait(timeout=timeout)
                except subprocess.TimeoutExpired:
                    continue
        self.poll()
        return self.exit_codes()

    def close(self) -> None:
        """Tear down the parent's ROS client and release the domain."""
        if self._ros is not None:
            self._ros.close()
            self._ros = None
        self._lease.release()

    def __enter__(self) -> "Supervisor":
        return self

    def __exit__(self, *exc) -> None:
        try:
            self.stop()
        finally:
            self.close()

    # -- graph and lifecycle
    def ros(self) -> "LifecycleClient":
        """The parent's graph/lifecycle client on this run's domain (created on first use)."""
        if self._ros is None:
            self._ros = LifecycleClient(self.domain_id)
        return self._ros

    def wait_for_nodes(self, timeout_s: float = 20.0, names: Iterable[str] | None = None,
                       lifecycle: bool = True) -> None:
        """Wait until every child's node is in the graph (and its lifecycle services are
        reachable); raise :class:`ChildDied` at once if a child dies meanwhile, or
        ``TimeoutError`` naming the missing nodes."""
        names = list(self.children) if names is None else list(names)
        self.ros().wait_for_nodes(names, timeout_s, lifecycle=lifecycle, check=self.raise_if_died)

    def transition_all(self, transition: str, names: Iterable[str] | None = None,
                       timeout_s: float = 10.0, at_once: bool = False) -> dict[str, str]:
        """Apply one lifecycle transition (``configure``, ``activate``, ``deactivate``,
        ``cleanup``, ``shutdown``) to the nodes (all children, in start order) and return
        their new states. ``at_once``: every request sent before any answer is awaited
        (:meth:`LifecycleClient.change_states`), so the processes work on it side by side,
        the children checked while it lasts; else one node after the other."""
        names = list(self.children) if names is None else list(names)
        if at_once:
            self.raise_if_died()
            return self.ros().change_states(names, transition, timeout_s, check=self.raise_if_died)
        out = {}
        for name in names:
            self.raise_if_died()
            out[name] = self.ros().change_state(name, transition, timeout_s)
        return out

    def raise_if_died(self) -> None:
        """:class:`ChildDied` naming every child that has exited, if one has."""
        died = self.poll()
        if died:
            raise ChildDied(died)


@contextlib.contextmanager
def stop_signals_not_ignored():
    """While spawning: the stop signals this process ignores are caught by a handler that
    does nothing instead, so the children start with their default dispositions.

    exec keeps an ignored disposition and resets a caught one; a parent started with
    SIGINT ignored (``(cmd &)`` in a script without job control, some CI runners) would
    otherwise give every child an ignored SIGINT, and :meth:`Supervisor.stop`'s SIGINT
    would wait its whole timeout for nothing. The parent keeps ignoring them in effect.
    Outside the main thread (where Python cannot set handlers) nothing changes."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    ignored = [s for s in STOP_SIGNALS if signal.getsignal(s) == signal.SIG_IGN]
    for s in ignored:
        signal.signal(s, _ignore_in_python)
    try:
        yield
    finally:
        for s in ignored:
            signal.signal(s, signal.SIG_IGN)


def _ignore_in_python(signum, frame) -> None:
    """A stop signal the process had ignored, arriving while children are spawned."""


class ChildDied(RuntimeError):
    """One or more children exited while the orchestrator was waiting on them."""

    def __init__(self, exits: list[ChildExit]):
        self.exits = exits
        super().__init__("; ".join(f"node {e.name} exited with code {e.returncode} "
                                   f"{e.after_s:.2f} s after start" for e in exits))


# --------------------------------------------------------------------------- rclpy side

_SHUTDOWN_BY_STATE = {"unconfigured": 5, "inactive": 6, "active": 7}  # lifecycle_msgs/Transition ids


class LifecycleClient:
    """A small rclpy node in its own Context on ``domain_id`` that inspects the graph and
    drives lifecycle nodes through ``/<node>/change_state`` and ``/<node>/get_state``."""

    def __init__(self, domain_id: int, node_name: str = "pusupu_orchestrator"):
        os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
        self._rclpy = rclpy
        self.context = Context()
        rclpy.init(context=self.context, domain_id=int(domain_id),
                   signal_handler_options=SignalHandlerOptions.NO)
        self.node = rclpy.create_node(node_name, context=self.context)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self._clients: dict[tuple[str, str], object] = {}

    def close(self) -> None:
        try:
            self.executor.shutdown()
            self.node.destroy_node()
        finally:
            if self.context.ok():
                self._rclpy.shutdown(context=self.context)

    def node_names(self) -> list[str]:
        """Fully qualified names of the nodes in the graph (``/ns/name``)."""
        return sorted((ns.rstrip("/") + "/" + n) for n, ns in self.node.get_node_names_and_namespaces())

    def _client(self, node: str, kind: str):
        key = (node, kind)
        if key not in self._clients:
            srv = {"change_state": ChangeState, "get_state": GetState}[kind]
            self._clients[key] = self.node.create_client(srv, f"/{node.lstrip('/')}/{kind}")
        return self._clients[key]

    def wait_for_nodes(self, names: Iterable[str], timeout_s: float, lifecycle: bool = True,
                       check: Callable[[], None] | None = None) -> None:
        want = {"/" + n.lstrip("/") for n in names}
        deadline = time.monotonic() + timeout_s
        while True:
            if check is not None:
                check()
            missing = want - set(self.node_names())
            if not missing and lifecycle:
                missing = {n for n in want
                           if not self._client(n, "change_state").service_is_ready()
                           or not self._client(n, "get_state").service_is_ready()}
            if not missing:
                return
            if time.monotonic() > deadline:
                raise TimeoutError(f"nodes not in the graph after {timeout_s:.1f} s: {sorted(missing)}")
            self.executor.spin_once(timeout_sec=0.05)

    def _call(self, node: str, kind: str, request, timeout_s: float):
        client = self._client(node, kind)
        if not client.wait_for_service(timeout_sec=timeout_s):
            raise TimeoutError(f"service /{node}/{kind} not available after {timeout_s:.1f} s")
        future = client.call_async(request)
        self.executor.spin_until_future_complete(future, timeout_sec=timeout_s)
        if not future.done():
            client.remove_pending_request(future)
            raise TimeoutError(f"/{node}/{kind} did not answer within {timeout_s:.1f} s")
        return future.result()

    def get_state(self, node: str, timeout_s: float = 5.0) -> str:
        """Current lifecycle state label of ``node`` (e.g. ``inactive``)."""
        return self._call(node, "get_state", GetState.Request(), timeout_s).current_state.label

    def _transition_id(self, node: str, transition: str, timeout_s: float) -> int:
        ids = {"configure": Transition.TRANSITION_CONFIGURE, "cleanup": Transition.TRANSITION_CLEANUP,
               "activate": Transition.TRANSITION_ACTIVATE, "deactivate": Transition.TRANSITION_DEACTIVATE}
        if transition == "shutdown":
            state = self.get_state(node, timeout_s)
            if state not in _SHUTDOWN_BY_STATE:
                raise RuntimeError(f"node {node} cannot shut down from state {state}")
            return _SHUTDOWN_BY_STATE[state]
        if transition in ids:
            return ids[transition]
        raise InputError("lifecycle transition", transition,
                         "one of configure, activate, deactivate, cleanup, shutdown")

    def change_state(self, node: str, transition: str, timeout_s: float = 10.0) -> str:
        """Trigger ``transition`` (configure, cleanup, activate, deactivate, shutdown) on
        ``node``; return the state it reached; raise ``RuntimeError`` when it refuses."""
        return self.change_states([node], transition, timeout_s)[node]

    def change_states(self, nodes: Iterable[str], transition: str, timeout_s: float = 10.0,
                      check: Callable[[], None] | None = None) -> dict[str, str]:
        """:meth:`change_state` on every node of ``nodes`` at once: the requests all sent,
        then their answers awaited together (``timeout_s`` for all of them; ``check()``
        between looks, e.g. a supervisor's ``raise_if_died``). Returns each node's new
        state; ``RuntimeError`` naming every node that refused, ``TimeoutError`` naming
        those that did not answer."""
        nodes = list(nodes)
        pending = {}
        try:
            for node in nodes:
                client = self._client(node, "change_state")
                if not client.wait_for_service(timeout_sec=timeout_s):
                    raise TimeoutError(f"service /{node}/change_state not available after {timeout_s:.1f} s")
                req = ChangeState.Request()
                req.transition.id = self._transition_id(node, transition, timeout_s)
                pending[node] = (client, client.call_async(req))
            deadline = time.monotonic() + timeout_s
            while not all(f.done() for _, f in pending.values()):
                if check is not None:
                    check()
                if time.monotonic() > deadline:
                    late = [n for n, (_, f) in pending.items() if not f.done()]
                    raise TimeoutError(", ".join(f"/{n}/change_state" for n in late)
                                       + f" did not answer within {timeout_s:.1f} s")
                self.executor.spin_once(timeout_sec=0.05)
        finally:
            for client, future in pending.values():
                if not future.done():
                    client.remove_pending_request(future)
        refused = [n for n, (_, f) in pending.items() if not f.result().success]
        if refused:
            raise RuntimeError("; ".join(f"node {n} refused transition {transition} "
                                         f"(state now {self.get_state(n, timeout_s)})" for n in refused))
        return {n: self.get_state(n, timeout_s) for n in nodes}
