"""The pytest fixtures every pusupu test directory shares (a pytest plugin: setup.py's
``pytest11`` entry point loads it in every pytest session of the venv).

``ros_env``: this test gets its own ROS_DOMAIN_ID (a free one, reserved with a lock
file for the test's duration) and ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST, set in
os.environ so rclpy in the test process and every child inherit them.

``spawn``: start a child process (own session) and have it killed, by pid, after the
test: SIGINT, then SIGKILL after 5 s. ``supervisors``: register a Supervisor so its
children are stopped after the test even when the test fails. ``rclpy_context``: an
initialised rclpy Context on the test's domain for nodes built in the test process,
shut down after the test. ``graph``: a ``graph_runs.Graph`` (the test's own node) on the
test's domain. ``procs``: the ``pusupu run`` processes a test started
(``graph_runs.start_run``), stopped after it. ``runs_root``: the folder PUSUPU_RUNS names
for this test (``tmp_path/runs``, not created), where a job without ``--out`` writes.
"""
from __future__ import annotations

import os
import signal
import subprocess

import pytest

from pusupu_bringup.supervisor import reserve_domain_id


@pytest.fixture
def ros_env(monkeypatch):
    lease = reserve_domain_id(respect_env=False)
    monkeypatch.setenv("ROS_DOMAIN_ID", str(lease.domain_id))
    monkeypatch.setenv("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    try:
        yield lease.domain_id
    finally:
        lease.release()


def kill_all(procs: list[subprocess.Popen]) -> None:
    """SIGINT to each process still running, then SIGKILL to each not gone after 5 s."""
    for p in procs:
        if p.poll() is None:
            try:
                os.kill(p.pid, signal.SIGINT)
            except ProcessLookupError:
                pass
    for p in procs:
        try:
            p.wait(timeout=5)
        except subprocess.TimeoutExpired:
            os.kill(p.pid, signal.SIGKILL)
            p.wait(timeout=5)


@pytest.fixture
def spawn(ros_env):
    procs: list[subprocess.Popen] = []

    def start(argv: list[str], **kw) -> subprocess.Popen:
        kw.setdefault("env", os.environ.copy())
        p = subprocess.Popen(argv, start_new_session=True, **kw)
        procs.append(p)
        return p

    start.procs = procs
    try:
        yield start
    finally:
        kill_all(procs)


@pytest.fixture
def supervisors(ros_env):
    sups = []
    try:
        yield sups
    finally:
        for s in sups:
            try:
                s.stop(sigint_timeout_s=5.0, sigterm_timeout_s=3.0)
            finally:
                for child in s.children.values():   # belt and braces: by pid
                    if child.proc is not None and child.proc.poll() is None:
                        os.kill(child.proc.pid, signal.SIGKILL)
                        child.proc.wait(timeout=5)
                s.close()


@pytest.fixture
def rclpy_context(ros_env):
    # lazy: this plugin loads in every test session, the ROS-free packages' included (rclpy ~0.5 s)
    import rclpy
    ctx = rclpy.Context()
    rclpy.init(args=[], context=ctx)
    try:
        yield ctx
    finally:
        rclpy.shutdown(context=ctx)


@pytest.fixture
def graph(ros_env):
    from pusupu_testing.graph_runs import Graph   # lazy: rclpy, as rclpy_context
    g = Graph(ros_env)
    try:
        yield g
    finally:
        g.close()


@pytest.fixture
def procs():
    from pusupu_testing.graph_runs import stop_runs   # lazy: rclpy, as rclpy_context
    started: list[subprocess.Popen] = []
    try:
        yield started
    finally:
        stop_runs(started)


@pytest.fixture
def runs_root(tmp_path, monkeypatch):
    root = tmp_path / "runs"
    monkeypatch.setenv("PUSUPU_RUNS", str(root))
    return root
