"""Bag writer + reader: what rosbag2/MCAP writes, read back by the mcap library and its
ROS 2 decoder. Crashed and truncated bags: test_bag_damage.py. The recorder node
in a real graph (published == recorded) is tested in test/test_supervisor.py."""
from __future__ import annotations

import pytest
import yaml
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory
from rclpy.serialization import serialize_message
from sensor_msgs.msg import JointState

import pusupu_bag as bag
from pusupu_bag import BagWriter, message_definition
from pusupu_common.validation import InputError


def _js(k: int) -> JointState:
    m = JointState()
    m.header.stamp.sec, m.header.stamp.nanosec = divmod(k * 1_000_000 + 7, 1_000_000_000)
    m.name = ["axis_1", "axis_2"]
    m.position = [0.001 * k, -0.5 * k]
    m.velocity = [1.0, 2.0]
    m.effort = [float(k), 3.0]
    return m


@pytest.mark.parametrize("compression", ["zstd", "lz4", "none"])
def test_bag_layout_and_roundtrip(tmp_path, compression):
    d = tmp_path / "run1"
    n = 2500
    with BagWriter(d, compression=compression, chunk_size_bytes=16 * 1024) as w:
        w.add_topic("/joint_states", "sensor_msgs/msg/JointState")
        w.add_topic("/distribution", "pusupu_msgs/msg/ForceDistribution")
        for k in range(n):
            w.write("/joint_states", serialize_message(_js(k)), k * 1_000_000 + 7)
    assert sorted(p.name for p in d.iterdir()) == ["metadata.yaml", "run1_0.mcap"]

    meta = yaml.safe_load((d / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    assert meta["version"] == 9 and meta["storage_identifier"] == "mcap"
    assert meta["relative_file_paths"] == ["run1_0.mcap"] and meta["ros_distro"] == "jazzy"
    assert meta["message_count"] == n
    assert meta["starting_time"]["nanoseconds_since_epoch"] == 7
    assert meta["duration"]["nanoseconds"] == (n - 1) * 1_000_000
    topics = {t["topic_metadata"]["name"]: t for t in meta["topics_with_message_count"]}
    assert topics["/joint_states"]["message_count"] == n and topics["/distribution"]["message_count"] == 0
    tm = topics["/joint_states"]["topic_metadata"]
    assert tm["type"] == "sensor_msgs/msg/JointState" and tm["serialization_format"] == "cdr"
    assert tm["offered_qos_profiles"][0]["reliability"] == "reliable"
    assert tm["type_description_hash"].startswith("RIHS01_")

    # independent reader: mcap's seeking reader with the summary, mcap_ros2 decoder
    with open(d / "run1_0.mcap", "rb") as f:
        r = make_reader(f, decoder_factories=[DecoderFactory()])
        assert r.get_header().profile == "ros2"
        summ = r.get_summary()
        assert summ.statistics.message_count == n
        assert summ.statistics.chunk_count > 3          # 16 KiB chunks: many of them
        assert {c.compression for c in summ.chunk_indexes} == {"" if compression == "none" else compression}
        schemas = {s.name: s for s in summ.schemas.values()}
        assert set(schemas) == {"sensor_msgs/msg/JointState", "pusupu_msgs/msg/ForceDistribution"}
        assert all(s.encoding == "ros2msg" for s in schemas.values())
        text = schemas["sensor_msgs/msg/JointState"].data.decode()
        assert "\n" + "=" * 80 + "\nMSG: std_msgs/Header\n" in text
        assert "\nMSG: builtin_interfaces/Time\n" in text
        assert all(c.message_encoding == "cdr" for c in summ.channels.values())
        md = [m for m in r.iter_metadata() if m.name == "rosbag2"]
        assert md and md[0].metadata["ROS_DISTRO"] == "jazzy"
        decoded = list(r.iter_decoded_messages(topics=["/joint_states"]))
    assert len(decoded) == n
    for k, (_, _, msg, dec) in enumerate(decoded):
        assert msg.log_time == k * 1_000_000 + 7 == bag.stamp_ns(dec)
        assert list(dec.position) == [0.001 * k, -0.5 * k]   # bytes unchanged: exact

    arr = bag.joint_states_to_arrays(bag.read_bag(d)["/joint_states"])
    assert arr["position"].shape == (n, 2) and arr["names"] == ["axis_1", "axis_2"]
    assert arr["effort"][-1, 0] == n - 1


def test_definition_of_own_messages_has_dependencies():
    text = message_definition("pusupu_msgs/msg/ForceDistribution")
    assert text.count("MSG: ") == 2            # std_msgs/Header, builtin_interfaces/Time
    assert text.index("MSG: std_msgs/Header") < text.index("MSG: builtin_interfaces/Time")
    with pytest.raises(InputError):
        message_definition("no_such_pkg/msg/Nope")


def test_refuses_bad_input(tmp_path):
    with pytest.raises(InputError):
        BagWriter(tmp_path / "a", compression="bz2")
    w = BagWriter(tmp_path / "b")
    with pytest.raises(InputError):
        w.write("/unknown", b"", 0)
    w.close()
    with pytest.raises(InputError):           # existing, non-empty directory
        BagWriter(tmp_path / "b")


def test_metadata_yaml_is_what_the_pure_python_dumper_writes(tmp_path):
    # the writer dumps metadata.yaml with libyaml's emitter when PyYAML has it (faster);
    # for a real bag's metadata it must be the text of PyYAML's own SafeDumper
    from pusupu_bag.metadata import yaml_dump
    d = tmp_path / "meta"
    with BagWriter(d) as w:
        w.add_topic("/joint_states", "sensor_msgs/msg/JointState")
        for k in range(10):
            w.write("/joint_states", serialize_message(_js(k)), k * 1_000_000 + 7)
    text = (d / "metadata.yaml").read_text()
    data = yaml.safe_load(text)
    assert yaml_dump(data) == yaml.dump(data, Dumper=yaml.SafeDumper, sort_keys=False) == text


def test_finished_bag_is_what_mcap_writer_writes_and_complete_after_every_flush(tmp_path):
    """The recorder rewrites a summary + footer after each chunk it writes (crash safety);
    after each flush a copy of the file is a finished MCAP with the messages so far, and
    the closed file is byte for byte what mcap's own Writer writes for the same calls."""
    import io
    from mcap.reader import NonSeekingReader
    from mcap.writer import CompressionType, Writer
    from pusupu_bag.writer import LIBRARY
    d = tmp_path / "roll"
    flush_at = {0, 37, 38, 120, 299}
    w = BagWriter(d, chunk_size_bytes=2048, flush_period_s=1e9)
    w.add_topic("/joint_states", "sensor_msgs/msg/JointState")
    w.add_topic("/distribution", "pusupu_msgs/msg/ForceDistribution")
    sent = []
    for k in range(300):
        data = serialize_message(_js(k))
        w.write("/joint_states", data, k * 1_000_000)
        sent.append(data)
        if k in flush_at:
            w.flush()
            snapshot = (d / "roll_0.mcap").read_bytes()     # the writer is idle here
            r = make_reader(io.BytesIO(snapshot))
            assert r.get_summary().statistics.message_count == k + 1
            assert sum(1 for _ in NonSeekingReader(io.BytesIO(snapshot), validate_crcs=True).iter_messages()) == k + 1
    w.close()
    final = (d / "roll_0.mcap").read_bytes()

    r = make_reader(io.BytesIO(final))
    summ = r.get_summary()
    (meta,) = list(r.iter_metadata())
    out = io.BytesIO()
    ref = Writer(out, chunk_size=2048, compression=CompressionType.ZSTD)
    ref.start(profile="ros2", library=LIBRARY)
    registered = set()
    for ch in sorted(summ.channels.values(), key=lambda c: c.id):     # add_topic's order
        s = summ.schemas[ch.schema_id]
        if s.id not in registered:
            registered.add(ref.register_schema(s.name, s.encoding, s.data))
        ref.register_channel(ch.topic, ch.message_encoding, ch.schema_id, ch.metadata)
    for k, data in enumerate(sent):
        ref.add_message(1, k * 1_000_000, data, k * 1_000_000, k)
        if k in flush_at:
            ref.flush()
    ref.add_metadata(meta.name, meta.metadata)
    ref.finish()
    assert out.getvalue() == final


def test_metadata_yaml_follows_every_chunk_written(tmp_path):
    """A chunk closed because it is full goes to the file with its trailer, and
    metadata.yaml then has the file's counts (what a crash right after would leave)."""
    d = tmp_path / "full_chunks"
    w = BagWriter(d, chunk_size_bytes=1024, flush_period_s=1e9)
    w.add_topic("/joint_states", "sensor_msgs/msg/JointState")
    checked = 0
    for k in range(200):
        w.write("/joint_states", serialize_message(_js(k)), k * 1_000_000)
        with open(d / "full_chunks_0.mcap", "rb") as f:
            in_file = make_reader(f).get_summary().statistics.message_count
        if in_file == k + 1:                     # a chunk was just written
            assert bag.read_metadata(d)["message_count"] == in_file
            checked += 1
    w.close()
    assert checked > 5



def _mcap_writer_bytes(calls, chunk_size: int, compression: str) -> bytes:
    """What mcap's own Writer (the reference) writes for ``calls``, then ``finish``."""
    import io
    from mcap.writer import CompressionType, Writer
    out = io.BytesIO()
    ref = Writer(out, chunk_size=chunk_size, compression={
        "zstd": CompressionType.ZSTD, "lz4": CompressionType.LZ4, "none": CompressionType.NONE}[compression])
    for name, *args in calls:
        {"start": ref.start, "schema": ref.register_schema, "channel": ref.register_channel,
         "message": ref.add_message, "metadata": ref.add_metadata, "flush": ref.flush}[name](*args)
    ref.finish()
    return out.getvalue()


@pytest.mark.parametrize("compression", ["zstd", "lz4", "none"])
def test_writer_is_mcap_writer_byte_for_byte_after_every_write(tmp_path, compression):
    """The recorder's own MCAP writer (mcap's public record classes, no Writer internals):
    random channels, sizes (empty too), times out of order, schemas and channels added
    between messages, flushes, a metadata record. After every call that wrote to the file
    it is byte for byte what mcap's Writer writes when finished after the same calls (so
    the rolling summary, statistics, chunk and message indexes and summary offsets are
    mcap's), and the closed file is what it writes for all of them."""
    import random
    from pusupu_bag.fast_mcap_writer import McapWriter
    path = tmp_path / "w.mcap"
    chunk_size = 3000
    w = McapWriter(path, chunk_size=chunk_size, compression=compression, profile="ros2", library="test")
    calls: list[tuple] = [("start", "ros2", "test")]
    rnd = random.Random(5)
    schemas: list[int] = []
    channels: list[int] = []
    commits, compared = -1, 0

    def compare_if_written():
        nonlocal commits, compared
        if w.commits != commits:
            assert path.read_bytes() == _mcap_writer_bytes(calls, chunk_size, compression), (len(calls), calls[-1][0])
            commits, compared = w.commits, compared + 1

    compare_if_written()                            # the header alone: already a finished file
    for i in range(600):
        if not channels or rnd.random() < 0.02:     # a new topic, now and then of a new schema
            if not schemas or rnd.random() < 0.5:
                args = (f"p/msg/T{i}", "ros2msg", b"int32 x\n" * rnd.randrange(1, 60))
                schemas.append(w.add_schema(*args))
                calls.append(("schema", *args))
                assert schemas[-1] == len(schemas)
                compare_if_written()
            args = (f"/t{i}", "cdr", rnd.choice(schemas), {"k": "v" * rnd.randrange(0, 300)})
            channels.append(w.add_channel(*args))
            calls.append(("channel", *args))
            assert channels[-1] == len(channels)
            compare_if_written()
        t = rnd.randrange(0, 10**12)
        args = (rnd.choice(channels), t, bytes(rnd.randrange(256) for _ in range(rnd.choice([0, 7, 100, 600]))),
                t + rnd.randrange(0, 1000), rnd.randrange(0, 2**32))
        written = w.add_message(*args)
        calls.append(("message", *args))
        assert written == (w.commits != commits)
        compare_if_written()
        if rnd.random() < 0.02:
            w.flush()
            calls.append(("flush",))
            compare_if_written()
    w.add_metadata("rosbag2", {"a": "b", "c": "d" * 50})
    calls.append(("metadata", "rosbag2", {"a": "b", "c": "d" * 50}))
    w.close()
    assert path.read_bytes() == _mcap_writer_bytes(calls, chunk_size, compression)
    assert compared > 20                            # many chunks and flushes compared
    assert w.message_count == 600


@pytest.mark.parametrize("module", ["fast_mcap_writer", "fast_mcap_reader", "writer", "reader", "columns",
                                    "metadata", "definitions", "repair"])
def test_bag_modules_reach_into_no_library_internals(module):
    """The rule behind the fast paths: no private member of another library's objects
    (mcap's Writer or readers among them). Every underscore attribute a module of the bag
    package uses is one of its own (on ``self``)."""
    import ast
    import importlib
    import inspect
    tree = ast.parse(inspect.getsource(importlib.import_module(f"pusupu_bag.{module}")))

    def private(a) -> bool:
        dunder = a.attr.startswith("__") and a.attr.endswith("__")
        own = isinstance(a.value, ast.Name) and a.value.id == "self" and "__" not in a.attr   # no name mangling
        return a.attr.startswith("_") and not dunder and not own

    private = [(a.lineno, ast.unparse(a)) for a in ast.walk(tree) if isinstance(a, ast.Attribute) and private(a)]
    assert private == []


def test_failed_file_write_is_redone_by_the_next_flush(tmp_path, monkeypatch):
    """A write that fails (disk full) leaves the chunk pending: the next flush writes it
    with a fresh trailer, and the file is still exactly mcap Writer's."""
    import os
    from pusupu_bag.fast_mcap_writer import McapWriter
    path = tmp_path / "f.mcap"
    w = McapWriter(path, chunk_size=10**6, compression="zstd", profile="ros2", library="test")
    calls: list[tuple] = [("start", "ros2", "test"), ("schema", "p/msg/T", "ros2msg", b"int32 x"),
                          ("channel", "/t", "cdr", 1, {})]
    w.add_schema(*calls[1][1:])
    w.add_channel(*calls[2][1:])
    real_pwrite = os.pwrite

    def full(fd, data, at):
        real_pwrite(fd, bytes(data[:len(data) // 2]), at)       # part of it, then the disk is full
        raise OSError(28, "No space left on device")
    for k in range(40):
        args = (1, k * 1000, bytes([k]) * 50, k * 1000, k)
        w.add_message(*args)
        calls.append(("message", *args))
        if k == 20:
            monkeypatch.setattr(os, "pwrite", full)
            with pytest.raises(OSError):
                w.flush()
            monkeypatch.setattr(os, "pwrite", real_pwrite)
            assert w.flush()
            calls.append(("flush",))
            assert path.read_bytes() == _mcap_writer_bytes(calls, 10**6, "zstd")
    w.close()
    assert path.read_bytes() == _mcap_writer_bytes(calls, 10**6, "zstd")
