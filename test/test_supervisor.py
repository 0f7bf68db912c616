"""The supervisor with real processes and real DDS: a 1 kHz talker and the recorder node
as children; lifecycle through the standard services; published == recorded; a child
killed with SIGKILL is reported and leaves a readable bag; SIGTERM of an orchestrator
stops every child and leaves a closed, valid bag; SIGKILL of an orchestrator leaves no
child behind, not even a stopped one, and the bag closed."""
from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

import pusupu_bag as bag
from pusupu_bringup.supervisor import ChildDied, ChildSpec, Supervisor, ephemeral_port_range, reserve_domain_id
from pusupu_ros.node_base import params_file_args, write_params_file

TOPICS = ["/clock:rosgraph_msgs/msg/Clock", "/joint_states:sensor_msgs/msg/JointState"]
T0_NS = 1_000_000_000      # talker's first tick: t0_s = 1.0
DT_NS = 1_000_000          # 1 kHz


def _graph(tmp_path, count=1000, **recorder):
    bag_dir = tmp_path / "bag"
    out = tmp_path / "published.json"
    params = write_params_file(tmp_path / "params.yaml", {
        "recorder": {"bag_path": str(bag_dir), "topics": TOPICS, "flush_period_s": 0.2, **recorder},
        "talker": {"count": count, "out_path": str(out), "rate_hz": 1000.0, "t0_s": T0_NS / 1e9},
    })
    specs = [ChildSpec.module("recorder", "pusupu_bag_transport.recorder_node", *params_file_args(params)),
             ChildSpec.module("talker", "pusupu_testing.talker", *params_file_args(params))]
    return bag_dir, out, params, specs


def _wait_file(path: Path, sup: Supervisor, timeout_s: float) -> None:
    deadline = time.monotonic() + timeout_s
    while not path.exists():
        sup.raise_if_died()
        assert time.monotonic() < deadline, f"{path} not written within {timeout_s} s"
        time.sleep(0.05)


class RecorderCounts:
    """The recorder's periodic counts status on /diagnostics (messages it has written per
    topic), through an rclpy node of the test on the test's domain: what the tests wait
    for instead of sleeping."""

    def __init__(self, lc):
        from diagnostic_msgs.msg import DiagnosticArray
        from pusupu_ros.lockstep import DIAGNOSTICS_QOS
        self.lc, self.recorded = lc, {}
        lc.node.create_subscription(DiagnosticArray, "/diagnostics", self._on, DIAGNOSTICS_QOS)

    def _on(self, arr) -> None:
        for st in arr.status:
            if st.hardware_id.lstrip("/") == "recorder" and st.name.endswith(": counts"):
                self.recorded = {kv.key[len("recorded "):]: int(kv.value) for kv in st.values
                                 if kv.key.startswith("recorded ")}

    def wait(self, want: dict, timeout_s: float, check=None) -> None:
        """Until the recorder has written at least ``want[topic]`` messages of each topic."""
        deadline = time.monotonic() + timeout_s
        while not all(self.recorded.get(t, 0) >= n for t, n in want.items()):
            if check is not None:
                check()
            assert time.monotonic() < deadline, f"recorder counts {self.recorded}, want {want}"
            self.lc.executor.spin_once(timeout_sec=0.05)


def _wait_until(cond, timeout_s: float, what: str) -> None:
    deadline = time.monotonic() + timeout_s
    while not cond():
        assert time.monotonic() < deadline, f"timeout waiting for {what}"
        time.sleep(0.02)


def test_domain_reservation_is_exclusive():
    # ids 1-100: ports 7660-32410, below the ephemeral range, so no outgoing connection of
    # another process can hold them (ids 200 and 201 failed once: a port of 57410/57660 was taken)
    pool = list(range(1, 101))
    a = reserve_domain_id(respect_env=False, candidates=pool)
    b = reserve_domain_id(respect_env=False, candidates=pool)
    assert a.domain_id != b.domain_id
    with pytest.raises(RuntimeError):
        reserve_domain_id(respect_env=False, candidates=[a.domain_id])
    a.release()
    c = reserve_domain_id(respect_env=False, candidates=[a.domain_id])
    assert c.domain_id == a.domain_id
    b.release(), c.release()


def test_domains_whose_ports_are_ephemeral_come_last():
    low, high = ephemeral_port_range()
    outside = [d for d in range(1, 233) if not low <= 7400 + 250 * d + 10 <= high]
    leases = [reserve_domain_id(respect_env=False) for _ in range(5)]
    try:
        # while a domain outside the range is free, none inside it is handed out
        assert all(lease.domain_id in outside for lease in leases)
    finally:
        for lease in leases:
            lease.release()


def test_stop_escalates_and_reports_exit_codes(tmp_path, ros_env, supervisors):
    # a child that ignores SIGINT and SIGTERM must still be stopped (SIGKILL)
    stubborn = "import signal,time; [signal.signal(s, signal.SIG_IGN) for s in (2, 15)]; print('ok', flush=True); time.sleep(60)"
    sup = Supervisor([ChildSpec("quick", [sys.executable, "-c", "import time; time.sleep(60)"]),
                      ChildSpec("stubborn", [sys.executable, "-c", stubborn]),
                      ChildSpec("fails", [sys.executable, "-c", "raise SystemExit(3)"])], domain_id=ros_env,
                     log_dir=tmp_path / "logs")
    supervisors.append(sup)
    sup.start()
    died = []
    _wait_until(lambda: died.extend(sup.poll()) or died, 60, "the failing child to exit")
    assert [(d.name, d.returncode) for d in died] == [("fails", 3)] and 0 < died[0].after_s < 60
    # stubborn ignores SIGINT/SIGTERM only once its handlers are set: it says so
    _wait_until(lambda: "ok" in (tmp_path / "logs" / "stubborn.log").read_text(), 60, "stubborn's handlers")
    # a child that obeys SIGINT ends by it, however long a loaded machine takes to run it
    # (a short SIGINT wait here would measure the scheduler, not the escalation)
    assert sup.stop(["quick"], sigint_timeout_s=60.0, sigterm_timeout_s=5.0)["quick"] == -signal.SIGINT
    t = time.monotonic()
    codes = sup.stop(["stubborn"], sigint_timeout_s=0.5, sigterm_timeout_s=0.5)
    assert codes == {"quick": -signal.SIGINT, "stubborn": -signal.SIGKILL, "fails": 3}
    assert time.monotonic() - t < 30      # escalates: 0.5 + 0.5 s, then SIGKILL (not 10 + 5 s)


def test_children_start_with_default_stop_signals_when_the_parent_ignores_them(tmp_path, ros_env, supervisors):
    # a parent started with SIGINT ignored (`(cmd &)` without job control) must not pass
    # that on: the child would sit out stop()'s SIGINT wait
    show = "import signal; print([signal.getsignal(s) == signal.SIG_IGN for s in (2, 15, 1)], flush=True)"
    before = {s: signal.getsignal(s) for s in (signal.SIGINT, signal.SIGTERM, signal.SIGHUP)}
    try:
        for s in before:
            signal.signal(s, signal.SIG_IGN)
        sup = Supervisor([ChildSpec("show", [sys.executable, "-c", show])], domain_id=ros_env,
                         log_dir=tmp_path / "logs")
        supervisors.append(sup)
        sup.start()
        assert all(signal.getsignal(s) == signal.SIG_IGN for s in before)   # the parent still ignores them
    finally:
        for s, h in before.items():
            signal.signal(s, h)
    _wait_until(lambda: sup.exit_codes()["show"] is not None, 60, "the child to exit")
    assert (tmp_path / "logs" / "show.log").read_text().split() == ["[False,", "False,", "False]"]


@pytest.mark.slow
def test_graph_records_every_message_in_sim_time(tmp_path, ros_env, supervisors):
    bag_dir, out, params, specs = _graph(tmp_path, count=1000)
    sup = Supervisor(specs, domain_id=ros_env)
    supervisors.append(sup)
    sup.start()
    sup.wait_for_nodes(timeout_s=60)
    assert sup.ros().get_state("recorder") == "unconfigured"
    assert sup.transition_all("configure") == {"recorder": "inactive", "talker": "inactive"}
    assert sup.transition_all("activate") == {"recorder": "active", "talker": "active"}
    _wait_file(out, sup, timeout_s=120)
    published = json.loads(out.read_text())["published"]      # written atomically by the talker
    RecorderCounts(sup.ros()).wait(published, timeout_s=60, check=sup.raise_if_died)   # all in
    assert sup.transition_all("deactivate", names=["talker", "recorder"]) == {"talker": "inactive", "recorder": "inactive"}
    counts = json.loads(Path(f"{bag_dir}.counts.json").read_text())
    codes = sup.stop()
    assert codes == {"recorder": 0, "talker": 0}

    assert counts["recorded"] == published == {"/clock": 1000, "/joint_states": 1000}
    assert counts["dropped_before_clock"] == {"/clock": 0, "/joint_states": 0}
    assert counts["first_clock_ns"] == T0_NS
    assert bag.has_summary(bag_dir / "bag_0.mcap")
    contents = bag.read_bag_contents(bag_dir)
    assert not contents.truncated and contents.counts() == published
    assert contents.types == {"/clock": "rosgraph_msgs/msg/Clock", "/joint_states": "sensor_msgs/msg/JointState"}
    js = contents.messages["/joint_states"]
    # log time = header stamp = sim time t_k, exactly (integers)
    assert [t for t, _ in js] == [T0_NS + k * DT_NS for k in range(1000)]
    assert all(t == bag.stamp_ns(m) for t, m in js)
    assert [m.position[0] for _, m in js] == [float(k) for k in range(1000)]
    clk = contents.messages["/clock"]
    assert [t for t, _ in clk] == [T0_NS + k * DT_NS for k in range(1000)]
    meta = bag.read_metadata(bag_dir)
    assert meta["message_count"] == 2000
    offered = {t["topic_metadata"]["name"]: t["topic_metadata"]["offered_qos_profiles"]
               for t in meta["topics_with_message_count"]}
    assert offered["/joint_states"][0]["reliability"] == "reliable"   # the talker's offer, seen at configure


@pytest.mark.slow
def test_sigkilled_recorder_is_reported_and_bag_readable(tmp_path, ros_env, supervisors):
    bag_dir, out, params, specs = _graph(tmp_path, count=20_000)      # 20 s at most
    sup = Supervisor(specs, domain_id=ros_env)
    supervisors.append(sup)
    sup.start()
    sup.wait_for_nodes(timeout_s=60)
    sup.transition_all("configure")
    sup.transition_all("activate")
    # the status comes right after a flush check (chunks every 0.2 s of wall time at most
    # 1 kHz): of 1000 recorded, 800 or more are in closed chunks
    RecorderCounts(sup.ros()).wait({"/joint_states": 1000}, timeout_s=60, check=sup.raise_if_died)
    os.kill(sup.children["recorder"].proc.pid, signal.SIGKILL)
    deadline = time.monotonic() + 30
    died = []
    while not died and time.monotonic() < deadline:
        died = sup.poll()
        time.sleep(0.02)
    assert [(d.name, d.returncode) for d in died] == [("recorder", -signal.SIGKILL)]
    with pytest.raises(ChildDied, match="recorder"):
        sup.children["recorder"].returncode = None   # make it reportable again
        sup.raise_if_died()
    assert sup.stop()["talker"] == 0

    assert bag.has_summary(bag_dir / "bag_0.mcap")      # finished after every chunk (recorder.py)
    contents = bag.read_bag_contents(bag_dir)
    js = contents.messages["/joint_states"]
    # every message up to the last flushed chunk, contiguous from the first tick
    assert len(js) > 200, "expected several 0.2 s chunks before the kill"
    assert [t for t, _ in js] == [T0_NS + k * DT_NS for k in range(len(js))]
    assert len(js) < 20_000
    assert bag.read_metadata(bag_dir)["message_count"] <= contents.counts()["/joint_states"] + contents.counts()["/clock"]


@pytest.mark.slow
def test_sigterm_of_orchestrator_stops_children_and_closes_bag(tmp_path, ros_env, spawn):
    bag_dir, out, params, _ = _graph(tmp_path, count=100_000)    # would run 100 s
    report = tmp_path / "report.json"
    p = spawn([sys.executable, "-m", "pusupu_testing.mini_orchestrator", str(params), str(report)],
              stdout=subprocess.PIPE, text=True)
    assert p.stdout.readline().split()[0] == "running"
    from pusupu_bringup.supervisor import LifecycleClient
    lc = LifecycleClient(ros_env, node_name="sigterm_test")
    try:
        RecorderCounts(lc).wait({"/joint_states": 400}, timeout_s=60)
    finally:
        lc.close()
    p.send_signal(signal.SIGTERM)
    assert p.wait(timeout=60) == 0
    rep = json.loads(report.read_text())
    assert rep["reason"] == "stopped by signal SIGTERM" and rep["domain"] == ros_env
    assert rep["exit_codes"] == {"recorder": 0, "talker": 0}
    assert bag.has_summary(bag_dir / "bag_0.mcap")          # closed properly by SIGINT
    contents = bag.read_bag_contents(bag_dir)
    n = contents.counts()["/joint_states"]
    assert 300 < n < 100_000 and not contents.truncated
    assert bag.read_metadata(bag_dir)["message_count"] == n + contents.counts()["/clock"]


def _start_time(pid: int) -> str | None:
    """The process's start time (/proc stat field 22), None when it is gone or a zombie
    (what is left of a process that has ended, until its new parent reaps it)."""
    try:
        fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    except OSError:
        return None
    return None if fields[0] in ("Z", "X") else fields[19]


@pytest.mark.slow
@pytest.mark.parametrize("stopped", ["talker", "recorder"])
def test_sigkill_of_orchestrator_leaves_no_child_even_a_stopped_one(tmp_path, ros_env, spawn, stopped):
    """A stopped (SIGSTOP) child cannot act on a parent-death SIGTERM: it stayed an orphan.
    The kernel's parent-death SIGCONT resumes it and it ends; the recorder, stopped or
    not, still closes its bag."""
    from pusupu_bringup.graph_monitor import process_state
    from pusupu_bringup.supervisor import LifecycleClient
    bag_dir, out, params, _ = _graph(tmp_path, count=100_000)    # would run 100 s
    p = spawn([sys.executable, "-m", "pusupu_testing.mini_orchestrator", str(params), str(tmp_path / "report.json")],
              stdout=subprocess.PIPE, text=True)
    word, pids = p.stdout.readline().split(maxsplit=1)
    assert word == "running"
    pids = json.loads(pids)
    started = {n: _start_time(pid) for n, pid in pids.items()}
    try:
        assert set(pids) == {"recorder", "talker"} and None not in started.values()
        lc = LifecycleClient(ros_env, node_name="sigkill_test")
        try:
            RecorderCounts(lc).wait({"/joint_states": 400}, timeout_s=60)
        finally:
            lc.close()
        os.kill(pids[stopped], signal.SIGSTOP)
        _wait_until(lambda: process_state(pids[stopped]) == "T", 30, f"{stopped} to stop")
        p.kill()
        assert p.wait(timeout=30) == -signal.SIGKILL
        # bounded well above the children's own exit (ORPHAN_EXIT_S); only guards a hang
        _wait_until(lambda: all(_start_time(pid) != started[n] for n, pid in pids.items()), 120,
                    f"every child to end (stopped: {stopped}; states "
                    f"{ {n: process_state(pid) for n, pid in pids.items()} })")
    finally:
        for n, pid in pids.items():           # by pid, only the processes this test started
            if _start_time(pid) == started[n]:
                os.kill(pid, signal.SIGKILL)
    assert not (tmp_path / "report.json").exists()          # the orchestrator had no say in it
    assert bag.has_summary(bag_dir / "bag_0.mcap")          # closed by the recorder on its way out
    contents = bag.read_bag_contents(bag_dir)
    n = contents.counts()["/joint_states"]
    assert n >= 400 and not contents.truncated
    assert bag.read_metadata(bag_dir)["message_count"] == n + contents.counts()["/clock"]


@pytest.mark.slow
def test_an_orphan_that_does_not_end_is_ended_by_the_kernel(tmp_path):
    """end_orphan, the second stage: SIGALRM at its default action ends the process
    whatever its Python code does (here: it ignores SIGTERM and sleeps)."""
    code = ("import signal, time; from pusupu_ros.node_base import end_orphan; "
            "signal.signal(signal.SIGTERM, signal.SIG_IGN); end_orphan(1); time.sleep(120)")
    r = subprocess.run([sys.executable, "-c", code], timeout=100)
    assert r.returncode == -signal.SIGALRM


def test_participants_on_domain_counts_bound_ports():
    """A participant of a domain holds its metatraffic port: counted at once (no
    discovery); the largest domain's ports end at 65535."""
    import socket
    from pusupu_bringup import supervisor
    # MAX_DOMAIN_ID is the largest domain whose first port fits in 16 bits, and its count
    # takes the ports up to 65535 (binding a port past it raises OverflowError, not OSError)
    top = supervisor.MAX_DOMAIN_ID
    assert supervisor.participant_port(top) <= 65535 < supervisor.participant_port(top + 1)
    last = max(i for i in range(120) if supervisor.participant_port(top, i) <= 65535)
    s_top = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    try:
        try:
            s_top.bind(("127.0.0.1", supervisor.participant_port(top, last)))
        except OSError:
            pass                                    # someone holds it already: counted all the same
        assert 1 <= supervisor.participants_on_domain(top) <= last + 1     # the top port counted
    finally:
        s_top.close()
    lease = reserve_domain_id(respect_env=False)          # a domain nobody uses, held by this test
    d = lease.domain_id
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    try:
        n0 = supervisor.participants_on_domain(d)
        # RTPS 2.x section 9.6.1.1: PB + DG * domain + d1 + PG * participant, with the
        # spec's defaults PB = 7400, DG = 250, d1 = 10, PG = 2 (participant index 3 here)
        s.bind(("127.0.0.1", 7400 + 250 * d + 10 + 2 * 3))
        assert supervisor.participants_on_domain(d) == n0 + 1       # as participant index 3 would
    finally:
        s.close()
        lease.release()
