"""``pusupu replay`` with real processes on real DDS: a subscriber in another process
gets exactly the bag's messages, the services steer the player, and the project's
recorder records a replay into a bag with the same messages."""
from __future__ import annotations

import json
import os
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

import pusupu_bag as bagmod
from pusupu_testing.replay_bag import T0_NS, TYPES, listener_args, make_bag, play_order
from pusupu_testing.scenarios import MOVE, write_scenario

pytestmark = pytest.mark.slow


def replay_cmd(*args) -> list[str]:
    return [sys.executable, "-m", "pusupu.cli", "replay", "--no-progress", *map(str, args)]


def start_listener(spawn, tmp_path, topics=None):
    out = tmp_path / "received.json"
    p = spawn([sys.executable, "-m", "pusupu_testing.replay_listener", str(out), *listener_args(topics)],
              stdout=subprocess.PIPE, text=True)
    assert p.stdout.readline().strip() == "listening"
    return p, out


def stop_listener(p, out) -> dict[str, list[bytes]]:
    os.kill(p.pid, signal.SIGINT)
    assert p.wait(timeout=60) == 0
    return {t: [bytes.fromhex(h) for h in v] for t, v in json.loads(out.read_text())["messages"].items()}


def run_replay(spawn, *args, timeout=180):
    p = spawn(replay_cmd(*args), stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    out, err = p.communicate(timeout=timeout)
    return p.returncode, out, err


def clock_ns(data: bytes) -> int:
    from pusupu_bag.definitions import cdr_stamp_ns
    return cdr_stamp_ns(data)


def test_subscriber_gets_every_message_byte_for_byte(tmp_path, spawn):
    expected = make_bag(tmp_path / "bag")
    listener, out = start_listener(spawn, tmp_path)
    code, stdout, err = run_replay(spawn, tmp_path / "bag", "--rate", 0, "--wait-for-subscribers", 1)
    assert code == 0, err
    total = sum(map(len, expected.values()))
    assert f"{total} messages played" in stdout
    got = stop_listener(listener, out)
    for topic, msgs in expected.items():
        assert got[topic] == [d for _, d in msgs], topic
    # /clock: the bag's time, monotonic, equal to the log times of the messages
    clocks = [clock_ns(d) for d in got["/clock"]]
    assert clocks == sorted(clocks) and clocks == [t for t, _ in expected["/clock"]]


def test_paced_replay_of_a_window_of_chosen_topics(tmp_path, spawn):
    expected = make_bag(tmp_path / "bag")
    listener, out = start_listener(spawn, tmp_path)
    code, out_text, err = run_replay(spawn, tmp_path / "bag", "--topics", "/pusupu/load_cell", "/note",
                                     "--start-offset", 0.1, "--duration", 0.2, "--rate", 1,
                                     "--wait-for-subscribers", 1)
    assert code == 0, err
    play_s = float(re.search(r"messages played from .* in ([0-9.]+) s", out_text).group(1))
    got = stop_listener(listener, out)
    lo, hi = T0_NS + 100_000_000, T0_NS + 300_000_000
    for topic in TYPES:
        want = [d for ts, d in expected[topic] if lo <= ts < hi] if topic in ("/pusupu/load_cell", "/note", "/clock") \
            else []
        assert got[topic] == want, topic
    assert len(got["/pusupu/load_cell"]) == 100 and len(got["/note"]) == 4
    # paced at rate 1: the first message (2.100 s) to the last (/clock at 2.299 s) took at
    # least their sim span in wall time (a lower bound only: a busy machine is slower)
    assert play_s >= 0.199


def test_player_clock_made_from_log_times(tmp_path, spawn):
    expected = make_bag(tmp_path / "bag", n_steps=50)
    listener, out = start_listener(spawn, tmp_path)
    code, _, err = run_replay(spawn, tmp_path / "bag", "--clock", "player", "--topics", "/pusupu/load_cell",
                              "--rate", 0, "--wait-for-subscribers", 1)
    assert code == 0, err
    got = stop_listener(listener, out)
    assert got["/pusupu/load_cell"] == [d for _, d in expected["/pusupu/load_cell"]]
    assert [clock_ns(d) for d in got["/clock"]] == [t for t, _ in expected["/pusupu/load_cell"]]


class Client:
    """The test's own node: Trigger services and the rate parameter of the player."""

    def __init__(self, node_name="pusupu_replay"):
        import rclpy
        from rcl_interfaces.srv import SetParameters
        from std_srvs.srv import Trigger
        self.ctx = rclpy.Context()
        rclpy.init(context=self.ctx)
        self.node = rclpy.create_node("replay_test_client", context=self.ctx)
        from rclpy.executors import SingleThreadedExecutor
        self.ex = SingleThreadedExecutor(context=self.ctx)
        self.ex.add_node(self.node)
        self.trig = {n: self.node.create_client(Trigger, f"/{node_name}/{n}")
                     for n in ("pause", "resume", "toggle_paused", "is_paused", "play_next")}
        self.params = self.node.create_client(SetParameters, f"/{node_name}/set_parameters")
        for c in [*self.trig.values(), self.params]:
            assert c.wait_for_service(timeout_sec=60)

    def _call(self, client, req):
        fut = client.call_async(req)
        self.ex.spin_until_future_complete(fut, timeout_sec=60)
        assert fut.done()
        return fut.result()

    def __call__(self, name):
        from std_srvs.srv import Trigger
        r = self._call(self.trig[name], Trigger.Request())
        return r.success, r.message

    def set_rate(self, rate):
        from rcl_interfaces.msg import Parameter, ParameterType, ParameterValue
        from rcl_interfaces.srv import SetParameters
        req = SetParameters.Request(parameters=[Parameter(name="rate", value=ParameterValue(
            type=ParameterType.PARAMETER_DOUBLE, double_value=float(rate)))])
        r = self._call(self.params, req).results[0]
        return r.successful, r.reason

    def close(self):
        self.ex.shutdown()
        self.node.destroy_node()
        self.ctx.try_shutdown()


def test_services_pause_play_next_resume_set_rate(tmp_path, spawn):
    # a long bag (sparse: 10 ms steps over 40 s) so that pausing lands mid-way
    expected = make_bag(tmp_path / "bag", n_steps=4000, dt_ns=10_000_000)
    # what play_next names: the topic and the log time in seconds, as the docs give bag times
    flat = [f"{topic} {t // 10**9}.{t % 10**9:09d} s" for t, topic, _ in play_order(expected)]
    listener, out = start_listener(spawn, tmp_path)
    player = spawn(replay_cmd(tmp_path / "bag", "--start-paused", "--wait-for-subscribers", 1),
                   stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    c = Client()
    try:
        assert c("is_paused") == (True, "paused")
        firsts = [c("play_next") for _ in range(3)]
        assert firsts == [(True, m) for m in flat[:3]]
        ok, reason = c.set_rate(-1.0)
        assert not ok and reason
        from pusupu_bag_transport.player import MAX_RATE
        ok, reason = c.set_rate(MAX_RATE * 2)           # the range `--rate` is checked against
        assert not ok and reason
        assert c.set_rate(MAX_RATE)[0]
        assert c.set_rate(1.0)[0]
        assert c("resume") == (True, "playing")
        assert c("play_next")[0] is False              # only while paused
        assert c("pause") == (True, "paused")
        a, b = c("play_next"), c("play_next")
        assert a[0] and b[0] and flat.index(b[1]) == flat.index(a[1]) + 1   # paused: nothing in between
        assert c("toggle_paused") == (True, "playing")
        assert c("toggle_paused") == (True, "paused")
        assert c.set_rate(0.0)[0]                      # the rest as fast as possible
        assert c("resume") == (True, "playing")
    finally:
        c.close()
    stdout, err = player.communicate(timeout=180)
    assert player.returncode == 0, err
    got = stop_listener(listener, out)
    for topic, msgs in expected.items():
        assert got[topic] == [d for _, d in msgs], topic


def test_ctrl_c_stops_cleanly(tmp_path, spawn):
    make_bag(tmp_path / "bag", n_steps=4000, dt_ns=10_000_000)      # 40 s at rate 1
    p = spawn(replay_cmd(tmp_path / "bag"), stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    c = Client()            # the player is up once its services are
    c.close()
    os.kill(p.pid, signal.SIGINT)
    stdout, err = p.communicate(timeout=60)
    assert p.returncode == 128 + signal.SIGINT, err
    assert "stopped by signal" in err and "Traceback" not in err and "terminate" not in err


def _recorder_statuses(data: bytes) -> bool:
    from diagnostic_msgs.msg import DiagnosticArray
    from rclpy.serialization import deserialize_message
    return {s.hardware_id.lstrip("/") for s in deserialize_message(data, DiagnosticArray).status} == {"recorder"}


def _messages(bag_dir: Path, log_time_order: bool = False) -> dict[str, list[tuple[int, bytes]]]:
    """Per topic, (log time, bytes) in file order, or in log-time order (ties in file order,
    the order the player publishes)."""
    from mcap.reader import make_reader
    got: dict[str, list[tuple[int, bytes]]] = {}
    with open(next(bag_dir.glob("*.mcap")), "rb") as f:
        for _, ch, m in make_reader(f).iter_messages(log_time_order=log_time_order):
            got.setdefault(ch.topic, []).append((m.log_time, m.data))
    # the recorders' own statuses are not replayed data (the new one adds its own)
    if "/diagnostics" in got:
        got["/diagnostics"] = [(t, d) for t, d in got["/diagnostics"] if not _recorder_statuses(d)]
    return got


def _graph_bag(tmp_path: Path) -> Path:
    # TINY's move over 0.3 s rather than 0.25 s: a 0.35 s run
    sc = write_scenario(tmp_path, description="replay test: 0.35 s", trajectory=dict(MOVE, times_s=[0.0, 0.3]))
    p = subprocess.run([sys.executable, "-m", "pusupu.cli", "run", "--no-progress", "--scenario", str(sc),
                        "--out", str(tmp_path / "run")], capture_output=True, text=True, timeout=300,
                       env=os.environ.copy())
    assert p.returncode == 0, p.stderr[-3000:]
    return tmp_path / "run" / "bag"


@pytest.mark.parametrize("source", ["written", "late_status", "graph_run"])
def test_replay_recorded_by_the_project_recorder(tmp_path, spawn, supervisors, ros_env, source):
    """Replayed into the project's recorder, a bag comes back with the same messages in
    the player's order: log time, ties in file order. A graph bag's file is not always in
    log-time order: a transient-local status that reaches the recorder late (its reader
    matched that node's writer after later statuses came) is written after them under
    its own, earlier stamp; ``late_status`` plants one."""
    from pusupu_bag_transport.player import open_bag
    from pusupu_bringup.supervisor import ChildSpec, Supervisor
    from pusupu_ros.node_base import params_file_args, write_params_file

    if source != "graph_run":
        make_bag(tmp_path / "bag", late_status=source == "late_status")
        old_bag = tmp_path / "bag"
    else:                                   # a bag of `pusupu run`, every topic of the graph
        old_bag = _graph_bag(tmp_path)
    topics = {t: i.type for t, i in open_bag(old_bag).topics.items()}
    new_bag = tmp_path / "rerecorded"
    params = write_params_file(tmp_path / "params.yaml", {"recorder": {
        "bag_path": str(new_bag), "topics": [f"{t}:{ty}" for t, ty in topics.items()], "flush_period_s": 0.2}})
    sup = Supervisor([ChildSpec.module("recorder", "pusupu_bag_transport.recorder_node", *params_file_args(params))],
                     domain_id=ros_env, log_dir=tmp_path / "logs")
    supervisors.append(sup)
    sup.start()
    sup.wait_for_nodes(timeout_s=60)
    sup.transition_all("configure", ["recorder"], 30)
    sup.transition_all("activate", ["recorder"], 30)
    code, _, err = run_replay(spawn, old_bag, "--rate", 0, "--wait-for-subscribers", 1)
    assert code == 0, err             # every message acknowledged by the recorder's readers
    sup.transition_all("deactivate", ["recorder"], 30)
    assert sup.stop() == {"recorder": 0}
    assert bagmod.has_summary(next(new_bag.glob("*.mcap")))
    want, got = _messages(old_bag, log_time_order=True), _messages(new_bag)
    assert sum(map(len, want.values())) > 1000
    if source == "late_status":        # the planted status: last in the file, not in play order
        assert _messages(old_bag)["/diagnostics"][-1] != want["/diagnostics"][-1]
    for topic, msgs in want.items():
        assert [d for _, d in got.get(topic, [])] == [d for _, d in msgs], topic
        if _stamped(topics[topic]):     # stamped messages keep their log time (= stamp)
            assert [t for t, _ in got[topic]] == [t for t, _ in msgs], topic


def _stamped(type_name: str) -> bool:
    from pusupu_bag.definitions import starts_with_header
    return starts_with_header(type_name)


def test_loop_wraps_around_the_window(tmp_path, spawn):
    expected = make_bag(tmp_path / "bag", n_steps=10)
    window = [f"{topic} {t // 10**9}.{t % 10**9:09d} s" for t, topic, _ in play_order(expected)
              if t < T0_NS + 2_000_000]                                                       # steps 0, 1
    player = spawn(replay_cmd(tmp_path / "bag", "--loop", "--start-paused", "--duration", 0.002),
                   stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    c = Client()
    try:
        got = [c("play_next") for _ in range(2 * len(window) + 2)]
    finally:
        c.close()
    assert got == [(True, m) for m in (window * 3)[:len(got)]]
    os.kill(player.pid, signal.SIGINT)
    player.communicate(timeout=60)
    assert player.returncode == 128 + signal.SIGINT


def test_a_node_with_use_sim_time_follows_the_bag(tmp_path, spawn):
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.parameter import Parameter
    expected = make_bag(tmp_path / "bag")
    last_ns = expected["/clock"][-1][0]
    ctx = rclpy.Context()
    rclpy.init(context=ctx)
    node = rclpy.create_node("sim_time_user", context=ctx,
                             parameter_overrides=[Parameter("use_sim_time", Parameter.Type.BOOL, True)])
    ex = SingleThreadedExecutor(context=ctx)
    ex.add_node(node)
    try:
        assert node.get_clock().now().nanoseconds == 0               # no /clock yet
        # its TimeSource's /clock subscription is the subscriber the player waits for
        player = spawn(replay_cmd(tmp_path / "bag", "--topics", "/clock", "--rate", 0.25,
                                  "--wait-for-subscribers", 1),
                       stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        seen = []
        deadline = time.monotonic() + 120         # a guard against a hang, not a wait
        while player.poll() is None:
            assert time.monotonic() < deadline
            ex.spin_once(timeout_sec=0.1)
            now = node.get_clock().now().nanoseconds
            if now and (not seen or now != seen[-1]):
                seen.append(now)
        assert player.returncode == 0
        assert len(seen) >= 2
        # best-effort subscription (rclpy's TimeSource): not every value, but the node's
        # time moved forward inside the bag's span and only forward
        assert seen == sorted(seen) and T0_NS <= seen[0] < seen[-1] <= last_ns
    finally:
        ex.shutdown()
        node.destroy_node()
        ctx.try_shutdown()
