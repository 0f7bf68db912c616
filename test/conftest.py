"""Fixtures for tests that start ROS processes.

``ros_env``: this test gets its own ROS_DOMAIN_ID (a free one, reserved with a lock
file for the test's duration) and ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST, set in
os.environ so rclpy in the test process and every child inherit them.

``spawn``: start a child process (own session) and have it killed, by pid, after the
test: SIGINT, then SIGKILL after 5 s. ``supervisors``: register a Supervisor so its
children are stopped after the test even when the test fails. ``rclpy_context``: an
initialised rclpy Context on the test's domain for nodes built in the test process,
shut down after the test.
"""
from __future__ import annotations

import os
import signal
import subprocess
import sys
from pathlib import Path

import pytest

from pusupu_bringup.supervisor import reserve_domain_id

HELPERS = Path(__file__).resolve().parent / "helpers"


@pytest.fixture
def ros_env(monkeypatch):
    lease = reserve_domain_id(respect_env=False)
    monkeypatch.setenv("ROS_DOMAIN_ID", str(lease.domain_id))
    monkeypatch.setenv("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    try:
        yield lease.domain_id
    finally:
        lease.release()


def _kill(pids: list[int], procs: list[subprocess.Popen]) -> None:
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
        _kill([p.pid for p in procs], procs)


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
    import rclpy
    ctx = rclpy.Context()
    rclpy.init(args=[], context=ctx)
    try:
        yield ctx
    finally:
        rclpy.shutdown(context=ctx)


@pytest.fixture
def python() -> str:
    return sys.executable
