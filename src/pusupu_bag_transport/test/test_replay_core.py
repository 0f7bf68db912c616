"""The replay core without DDS: bag checks, the selection, message order, QoS and pacing."""
from __future__ import annotations

import os
import shutil

import pytest
import yaml
from rclpy.serialization import serialize_message
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState

from pusupu import cli

from pusupu_bag_transport import player as replay
from pusupu_bag.writer import BagWriter, offered_qos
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
    from pusupu_bag_transport import player_node as replay_node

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
    q["deadline"] = {"sec": 9223372035, "nsec": 2**63 - 1}           # more than int64 nanoseconds hold
    assert "deadline_ns" not in replay.qos_from_offers([q])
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


# --------------------------------------------------------------------------- bad bags and options

def _edit_meta(bag_dir, edit):
    """Apply ``edit`` to the bag's rosbag2_bagfile_information (a dict) and write it back."""
    meta_path = bag_dir / "metadata.yaml"
    meta = yaml.safe_load(meta_path.read_text())
    edit(meta["rosbag2_bagfile_information"])
    meta_path.write_text(yaml.safe_dump(meta))


def _first_topic(info):
    return next(e for e in info["topics_with_message_count"] if e["topic_metadata"]["name"] == "/js")


def _set_qos(key, value):
    def edit(info):
        _first_topic(info)["topic_metadata"]["offered_qos_profiles"][0][key] = value
    return edit


def _set_type(value):
    def edit(info):
        _first_topic(info)["topic_metadata"]["type"] = value
    return edit


@pytest.mark.parametrize("edit, words", [
    (lambda i: i.update(message_count="abc"), "message_count = 'abc'"),
    (lambda i: i.update(topics_with_message_count=5), "topics_with_message_count = 5"),
    (lambda i: i.update(relative_file_paths=7), "relative_file_paths = 7"),
    (lambda i: i.update(relative_file_paths=["../elsewhere/bag_0.mcap"]), "'../elsewhere/bag_0.mcap'"),
    (lambda i: i.update(relative_file_paths=["/etc/passwd"]), "'/etc/passwd'"),
    (lambda i: _first_topic(i).update(message_count=10**12), "message_count of topic /js = 1000000000000"),
    (lambda i: _first_topic(i).update(message_count=-1), "message_count of topic /js = -1"),
    (lambda i: i.update(message_count=10**12), "message_count = 1000000000000"),
    (_set_qos("depth", 10**30), "depth of offered_qos_profiles of topic /js = 1000000000000000000000000000000"),
    (_set_qos("depth", "lots"), "depth of offered_qos_profiles of topic /js = 'lots'"),
    (_set_qos("reliability", "sometimes"), "reliability of offered_qos_profiles of topic /js = 'sometimes'"),
    (_set_qos("deadline", {"sec": -1, "nsec": 0}), "deadline.sec of offered_qos_profiles"),
    (_set_type("std_msgs/String"), "type of topic /js = 'std_msgs/String'"),
    (_set_type("/msg/X"), "type of topic /js = '/msg/X'"),
    (_set_type("garbage"), "type of topic /js = 'garbage'"),
    (_set_type("this/msg/Zen"), "type of topic /js = 'this/msg/Zen'"),
])
def test_bad_metadata_exits_2_naming_file_key_and_value(tmp_path, capsys, no_play, edit, words):
    _bag(tmp_path / "bag")
    _edit_meta(tmp_path / "bag", edit)
    assert cli.main(["replay", str(tmp_path / "bag")]) == 2
    err = capsys.readouterr().err
    assert "pusupu replay: error:" in err and words in err, err
    assert str(tmp_path / "bag" / "metadata.yaml") in err, err


@pytest.mark.parametrize("text, words", [
    (b"rosbag2_bagfile_information:\n  version: 9\n  x: \xff\xfe\n", "not UTF-8"),
    (b"a: " + b"[" * 50_000 + b"]" * 50_000 + b"\n", "nesting depth"),
    (b"- just\n- a list\n", "top level"),
    (b"rosbag2_bagfile_information: 5\n", "rosbag2_bagfile_information = 5"),
    (b"rosbag2_bagfile_information: [1, 2\n", "valid YAML"),
])
def test_metadata_that_is_no_rosbag2_yaml_exits_2(tmp_path, capsys, no_play, text, words):
    _bag(tmp_path / "bag")
    (tmp_path / "bag" / "metadata.yaml").write_bytes(text)
    assert cli.main(["replay", str(tmp_path / "bag")]) == 2
    err = capsys.readouterr().err
    assert words in err and "metadata.yaml" in err and "Traceback" not in err, err


@pytest.mark.parametrize("args, words", [
    (["--rate", "1e308"], "--rate = 1e+308"),
    (["--rate", "2e9"], "--rate = 2000000000.0"),
    (["--ack-timeout", "1e300"], "--ack-timeout [s] = 1e+300"),
    (["--ack-timeout", "-1"], "--ack-timeout [s] = -1.0"),
    (["--node-name", "bad name!"], "--node-name = 'bad name!'"),
    (["--node-name", "9lives"], "--node-name = '9lives'"),
])
def test_out_of_range_options_exit_2(tmp_path, capsys, no_play, args, words):
    _bag(tmp_path / "bag")
    assert cli.main(["replay", str(tmp_path / "bag"), *args]) == 2
    err = capsys.readouterr().err
    assert words in err, err


def test_the_rate_range_is_the_node_parameters():
    """One range for --rate and the node's 'rate' parameter (its descriptor reads MAX_RATE)."""
    assert replay.check_rate(replay.MAX_RATE) == replay.MAX_RATE
    for bad in (replay.MAX_RATE * (1 + 1e-12), 1e308, float("inf"), -1e-9, True):
        with pytest.raises(InputError):
            replay.check_rate(bad)
    import inspect
    from pusupu_bag_transport import player_node as replay_node
    source = inspect.getsource(replay_node.Player.__init__)
    assert "to_value=MAX_RATE" in source and "1e9" not in source


def test_a_duration_past_the_end_plays_to_the_end(tmp_path):
    msgs = _bag(tmp_path / "bag")
    info = replay.open_bag(tmp_path / "bag")
    for d in (1e308, 0.0195, 1e6):
        sel = replay.select(info, duration_s=d)
        assert sel.end_ns is None, d
        assert list(replay.iter_messages(info, sel)) == msgs
    sel = replay.select(info, duration_s=0.0185)          # ends before the last step (19 ms)
    assert sel.end_ns == T0 + 18_500_000 and len(list(replay.iter_messages(info, sel))) == 38


def test_a_type_only_its_schema_names_is_never_imported(tmp_path, capsys, no_play):
    """A bag whose schema and metadata both name `this/msg/Zen`: refused because no such
    ROS interface is installed, before anything is imported (`this` prints the Zen)."""
    import sys
    share = tmp_path / "share"
    (share / "this" / "msg").mkdir(parents=True)
    (share / "this" / "msg" / "Zen.msg").write_text("int32 x\n")
    with BagWriter(tmp_path / "bag") as w:
        w.add_topic("/zen", "this/msg/Zen", definition_dirs=[share])
        w.write("/zen", bytes([0, 1, 0, 0]) + bytes(4), T0)
    had = "this" in sys.modules
    assert cli.main(["replay", str(tmp_path / "bag")]) == 2
    out = capsys.readouterr()
    assert "this/msg/Zen" in out.err and "installed" in out.err, out.err
    assert "Beautiful is better than ugly" not in out.out
    assert had or "this" not in sys.modules


def test_a_footer_pointing_past_the_file_exits_2(tmp_path, capsys, no_play):
    import struct
    _bag(tmp_path / "bag")
    f = next((tmp_path / "bag").glob("*.mcap"))
    data = bytearray(f.read_bytes())
    footer = len(data) - 8 - (1 + 8 + 20)        # opcode, length, summary start, its offset start, CRC
    assert data[footer] == 0x02
    struct.pack_into("<Q", data, footer + 9, 2**63)
    f.write_bytes(bytes(data))
    assert cli.main(["replay", str(tmp_path / "bag")]) == 2
    err = capsys.readouterr().err
    assert str(f) in err and "truncated or damaged" in err, err


def _chunk_indexes(f):
    from mcap.reader import make_reader
    with open(f, "rb") as stream:
        return sorted(make_reader(stream).get_summary().chunk_indexes, key=lambda c: c.chunk_start_offset)


def _flip_in_chunk(f, k):
    """Flip one byte inside the compressed data of the k-th chunk (summary intact)."""
    c = _chunk_indexes(f)[k]
    data = bytearray(f.read_bytes())
    data[c.chunk_start_offset + c.chunk_length - 3] ^= 0xFF
    f.write_bytes(bytes(data))
    return c


def test_a_damaged_chunk_is_refused_before_anything_is_published(tmp_path, capsys, no_play):
    msgs = _bag(tmp_path / "bag", n=200)
    f = next((tmp_path / "bag").glob("*.mcap"))
    chunks = _chunk_indexes(f)
    assert len(chunks) >= 4
    bad = _flip_in_chunk(f, len(chunks) // 2)
    assert cli.main(["replay", str(tmp_path / "bag")]) == 2
    err = capsys.readouterr().err
    assert f"{f}: damaged at byte {bad.chunk_start_offset}, chunk record" in err, err
    # a window that does not need that chunk is checked and plays
    info = replay.open_bag(tmp_path / "bag")
    offset_s = (bad.message_end_time + 1 - T0) * 1e-9
    sel = replay.select(info, start_offset_s=offset_s)
    assert replay.check_selection(info, sel) == len(chunks) - len(chunks) // 2 - 1
    assert list(replay.iter_messages(info, sel)) == [m for m in msgs if m[0] > bad.message_end_time]
    # unchecked, the reader fails half-way, and says where (the player then stops, saying what it played)
    with pytest.raises(replay.bagmod.BagDamagedError, match=str(f)):
        list(replay.iter_messages(info, replay.select(info)))


def test_play_next_names_log_times_in_seconds():
    assert replay.seconds(2_100_000_000) == "2.100000000"
    assert replay.seconds(1) == "0.000000001" and replay.seconds(0) == "0.000000000"
    assert replay.seconds(-1_500_000_000) == "-1.500000000"
    assert float(replay.seconds(123_456_789_012)) == 123.456789012
