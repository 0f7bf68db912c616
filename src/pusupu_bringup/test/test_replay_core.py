"""The replay core without DDS: bag checks, the selection, message order, QoS and pacing."""
from __future__ import annotations

import os
import shutil

import pytest
import yaml
from rclpy.serialization import serialize_message
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState

from pusupu_bringup import cli, replay
from pusupu_bringup.recorder import BagWriter, offered_qos
from pusupu_common.validation import InputError

T0 = 1_000_000_000


def _bag(path, n=20, clock=True):
    """/js every 1 ms, /clock every 1 ms (if asked), from T0; returns [(t, topic, data)]."""
    out = []
    with BagWriter(path, chunk_size_bytes=512) as w:
        w.add_topic("/js", "sensor_msgs/msg/JointState", [offered_qos(history="keep_all", depth=1000)])
        if clock:
            w.add_topic("/clock", "rosgraph_msgs/msg/Clock")
        for k in range(n):
            t = T0 + k * 1_000_000
            if clock:
                c = Clock()
                c.clock.sec, c.clock.nanosec = divmod(t, 10**9)
                d = serialize_message(c)
                w.write("/clock", d, t)
                out.append((t, "/clock", d))
            m = JointState()
            m.header.stamp.sec, m.header.stamp.nanosec = divmod(t, 10**9)
            m.position = [float(k)]
            d = serialize_message(m)
            w.write("/js", d, t)
            out.append((t, "/js", d))
    return out


@pytest.fixture
def no_play(monkeypatch):
    """Fail if anything reaches the player (bad input must be refused before it)."""
    from pusupu_bringup import replay_node

    def play(*a, **k):
        raise AssertionError("played although the input was bad")
    monkeypatch.setattr(replay_node, "play", play)


def test_order_window_and_topics(tmp_path):
    msgs = _bag(tmp_path / "bag")
    info = replay.open_bag(tmp_path)                    # a run folder holding bag/
    assert info.path == tmp_path / "bag" and set(info.topics) == {"/js", "/clock"}
    assert (info.start_ns, info.end_ns, info.message_count) == (T0, T0 + 19_000_000, 40)
    everything = list(replay.iter_messages(info, replay.select(info)))
    assert everything == msgs                           # log time, ties in file order
    sel = replay.select(info, ["/js"], start_offset_s=0.005, duration_s=0.01)
    assert sel.clock == "bag" and sel.topics == ["/js", "/clock"]
    got = list(replay.iter_messages(info, sel))
    assert got == [m for m in msgs if T0 + 5_000_000 <= m[0] < T0 + 15_000_000]
    assert len(got) == 20
    sel = replay.select(info, ["/js"], clock="player")
    assert sel.topics == ["/js"]


def test_bag_without_clock_gets_the_players(tmp_path):
    _bag(tmp_path / "bag", clock=False)
    info = replay.open_bag(tmp_path / "bag")
    assert replay.select(info).clock == "player"
    with pytest.raises(InputError, match="no /clock"):
        replay.select(info, clock="bag")


def test_old_metadata_with_qos_as_a_string(tmp_path):
    _bag(tmp_path / "bag")
    meta_path = tmp_path / "bag" / "metadata.yaml"
    meta = yaml.safe_load(meta_path.read_text())
    for e in meta["rosbag2_bagfile_information"]["topics_with_message_count"]:
        tm = e["topic_metadata"]
        tm["offered_qos_profiles"] = yaml.safe_dump(tm["offered_qos_profiles"])   # versions <= 8
    meta_path.write_text(yaml.safe_dump(meta))
    info = replay.open_bag(tmp_path / "bag")
    assert replay.qos_from_offers(info.topics["/js"].offered_qos_profiles)["history"] == "keep_all"


@pytest.mark.parametrize("make, args, words", [
    (lambda p: None, [], "an existing path"),
    (lambda p: (p / "empty").mkdir(), ["empty"], "no metadata.yaml"),
    (lambda p: _bag(p / "bag"), ["bag", "--topics", "/nope"], "/nope"),
    (lambda p: _bag(p / "bag"), ["bag", "--rate", "-1"], "--rate"),
    (lambda p: _bag(p / "bag"), ["bag", "--rate", "nan"], "--rate"),
    (lambda p: _bag(p / "bag"), ["bag", "--start-offset", "-0.1"], "--start-offset"),
    (lambda p: _bag(p / "bag"), ["bag", "--start-offset", "1"], "duration"),
    (lambda p: _bag(p / "bag"), ["bag", "--duration", "0"], "--duration"),
    (lambda p: _bag(p / "bag", clock=False), ["bag", "--clock", "bag"], "no /clock"),
])
def test_bad_input_exits_2_before_playing(tmp_path, capsys, no_play, make, args, words):
    make(tmp_path)
    path = str(tmp_path / (args[0] if args else "missing"))
    assert cli.main(["replay", path, *args[1:]]) == 2
    err = capsys.readouterr().err
    assert "pusupu replay: error:" in err and words in err


def test_truncated_or_incomplete_bag_is_refused(tmp_path, capsys, no_play):
    _bag(tmp_path / "bag", n=200)
    mcap = next((tmp_path / "bag").glob("*.mcap"))
    cut = tmp_path / "cut"
    shutil.copytree(tmp_path / "bag", cut)
    f = cut / mcap.name
    os.truncate(f, f.stat().st_size * 2 // 3)
    assert cli.main(["replay", str(cut)]) == 2
    err = capsys.readouterr().err
    assert "truncated" in err and str(f) in err
    (tmp_path / "bag" / mcap.name).unlink()           # metadata.yaml names a missing file
    assert cli.main(["replay", str(tmp_path / "bag")]) == 2
    assert "relative_file_paths" in capsys.readouterr().err


def test_a_type_not_installed_is_refused_before_playing(tmp_path, capsys, no_play):
    share = tmp_path / "share"
    (share / "nowhere_msgs" / "msg").mkdir(parents=True)
    (share / "nowhere_msgs" / "msg" / "Missing.msg").write_text("float64 x\n")
    with BagWriter(tmp_path / "bag") as w:
        w.add_topic("/m", "nowhere_msgs/msg/Missing", definition_dirs=[share])
        w.write("/m", bytes([0, 1, 0, 0]) + bytes(8), T0)
    assert cli.main(["replay", str(tmp_path / "bag")]) == 2
    assert "nowhere_msgs/msg/Missing" in capsys.readouterr().err
    meta_path = tmp_path / "bag" / "metadata.yaml"             # metadata and file disagree
    meta_path.write_text(meta_path.read_text().replace("nowhere_msgs/msg/Missing", "std_msgs/msg/String"))
    with pytest.raises(InputError, match="schema"):
        replay.open_bag(tmp_path / "bag")


def test_qos_from_recorded_offers():
    one = replay.qos_from_offers([offered_qos(durability="transient_local", depth=100)])
    assert one == {"reliability": "reliable", "durability": "transient_local", "history": "keep_last", "depth": 100}
    mixed = replay.qos_from_offers([offered_qos(), offered_qos(reliability="best_effort", depth=50,
                                                               durability="transient_local")])
    assert mixed == {"reliability": "best_effort", "durability": "volatile", "history": "keep_last", "depth": 50}
    q = offered_qos()
    q["deadline"] = {"sec": 0, "nsec": 5_000_000}
    assert replay.qos_from_offers([q])["deadline_ns"] == 5_000_000
    assert replay.qos_from_offers([])["reliability"] == "reliable"
    # the player's: reliable volatile topics keep every message until acknowledged
    assert replay.qos_from_offers([offered_qos(depth=5)], lossless=True)["history"] == "keep_all"
    # transient local: keep-last, deep enough for every message of the topic in the bag
    latched = replay.qos_from_offers([offered_qos(durability="transient_local", depth=5)], lossless=True,
                                     message_count=40)
    assert latched["history"] == "keep_last" and latched["depth"] == 40
    # as a graph reports a remote publisher (history unknown, depth 0): the count, not 10
    unknown = offered_qos(durability="transient_local")
    unknown.update(history="unknown", depth=0)
    assert replay.qos_from_offers([unknown], lossless=True, message_count=22)["depth"] == 22
    assert replay.qos_from_offers([unknown], lossless=True)["history"] == "keep_all"      # count unknown
    assert replay.qos_from_offers([offered_qos(durability="transient_local", depth=100)], lossless=True,
                                  message_count=22)["depth"] == 100
    assert replay.qos_from_offers([offered_qos(reliability="best_effort")], lossless=True)["history"] == "keep_last"


def test_playback_clock_paces_and_reanchors():
    now = [100.0]
    c = replay.PlaybackClock(2.0, now=lambda: now[0])
    c.start(T0)
    assert c.wall_at(T0 + 1_000_000_000) == pytest.approx(100.5)      # 1 s sim at rate 2
    now[0] = 100.25
    assert c.sim_now_ns() == T0 + 500_000_000
    c.set_rate(0.5, c.sim_now_ns())                                    # from here on, slower
    assert c.wall_at(T0 + 1_000_000_000) == pytest.approx(101.25)
    c.set_rate(0.0, T0)
    assert c.wall_at(T0 + 10**12) is None                              # as fast as possible
    with pytest.raises(InputError):
        c.set_rate(-1.0, T0)
