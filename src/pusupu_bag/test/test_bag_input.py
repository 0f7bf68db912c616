"""What the bag readers refuse: a schema whose definition is not the installed type's
(the fast path would read its bytes by the installed layout anyway), a schema that is
no text or no definition, and a metadata.yaml count larger than the files can hold
(it presizes the columns). Each is exit 2 at the command line, naming what is wrong."""
from __future__ import annotations

import shutil
from pathlib import Path

import pytest
import yaml
from mcap.records import Channel, Message, Schema

import pusupu_bag as bag

from pusupu import cli

from pusupu_analysis import results
from pusupu_bag import BagWriter, message_definition
from pusupu_ros import lockstep as ls
from pusupu_common.validation import InputError

from pusupu_testing.inprocess_bag import tour_scenario, write_run_bag


@pytest.fixture(scope="module")
def run_bag(tmp_path_factory) -> Path:
    d = tmp_path_factory.mktemp("run")
    write_run_bag(tour_scenario(d, 0.3), d / "bag")
    return d / "bag"


def copy_bag(src: Path, dst: Path, definition=lambda topic, text: text) -> Path:
    """``src`` written again by the mcap library's writer, every message unchanged, with
    ``definition(topic, text)`` (bytes or str) as each topic's schema data, beside a copy
    of its metadata.yaml."""
    from mcap.writer import Writer
    dst.mkdir()
    with open(dst / "copy_0.mcap", "wb") as out:
        w = Writer(out)
        w.start(profile="ros2", library="test")
        for f in bag.mcap_files(src):
            schemas, channels = {}, {}
            for rec in bag.scan_mcap(f):
                if isinstance(rec, Schema):
                    schemas[rec.id] = rec
                elif isinstance(rec, Channel):
                    s = schemas[rec.schema_id]
                    data = definition(rec.topic, s.data.decode())
                    sid = w.register_schema(s.name, s.encoding, data.encode() if isinstance(data, str) else data)
                    channels[rec.id] = w.register_channel(rec.topic, rec.message_encoding, sid, rec.metadata)
                elif isinstance(rec, Message):
                    w.add_message(channels[rec.channel_id], rec.log_time, rec.data, rec.publish_time, rec.sequence)
        w.finish()
    meta = yaml.safe_load((src / "metadata.yaml").read_text())
    meta["rosbag2_bagfile_information"]["relative_file_paths"] = ["copy_0.mcap"]
    (dst / "metadata.yaml").write_text(yaml.safe_dump(meta))
    return dst


def analyze(path: Path, tmp_path: Path, capsys) -> tuple[int, str]:
    code = cli.main(["analyze", str(path), "--out", str(tmp_path / "out"), "--no-figures"])
    return code, capsys.readouterr().err


def test_a_copy_with_the_same_definitions_reads_alike(run_bag, tmp_path):
    """The reference for the tests below: the copy itself changes nothing."""
    same = copy_bag(run_bag, tmp_path / "same")
    a, b = results.read_run_bag(run_bag), results.read_run_bag(same)
    assert a.n_steps == b.n_steps > 0 and b.bag.fast[ls.TOPIC_JOINT_STATES] == b.n_steps
    assert all((a.arrays[k] == b.arrays[k]).all() for k in a.arrays)


def test_a_joint_state_schema_with_another_definition_is_refused(run_bag, tmp_path, capsys):
    def swapped(topic, text):          # velocity and position swapped: the same bytes mean other things
        if topic != ls.TOPIC_JOINT_STATES:
            return text
        return text.replace("float64[] position\nfloat64[] velocity", "float64[] velocity\nfloat64[] position")
    assert "float64[] position\nfloat64[] velocity" in message_definition("sensor_msgs/msg/JointState")
    odd = copy_bag(run_bag, tmp_path / "odd", swapped)
    for fast in (True, False):
        with pytest.raises(InputError, match="schema of topic /pusupu/joint_states") as info:
            results.read_run_bag(odd, fast=fast)
        assert "field 3 is 'float64[] velocity', the installed definition has 'float64[] position'" in str(info.value)
    code, err = analyze(odd, tmp_path, capsys)
    assert code == 2 and "schema of topic /pusupu/joint_states" in err and "Traceback" not in err
    assert not (tmp_path / "out").exists()


@pytest.mark.parametrize("text, words", [
    (b"\xff\xfe not text", "not UTF-8"),
    ("garbage !!! ~~~\n", "does not parse"),
    ("std_msgs/Header header\nint32 status\n", "field 2 is 'int32 status'"),
    ("", "field 1 is '(nothing)'"),
])
def test_a_garbage_diagnostics_schema_exits_2(run_bag, tmp_path, capsys, text, words):
    odd = copy_bag(run_bag, tmp_path / "odd", lambda topic, t: text if topic == ls.TOPIC_DIAGNOSTICS else t)
    code, err = analyze(odd, tmp_path, capsys)
    assert code == 2, err
    assert "schema of topic /diagnostics" in err and words in err and "Traceback" not in err, err


def test_a_schema_the_decoder_cannot_parse_is_an_input_error(tmp_path):
    """Without a definition to compare with (read_bag), a definition mcap_ros2 cannot
    parse, or bytes it does not describe, are InputErrors naming the type."""
    with BagWriter(tmp_path / "b") as w:
        w.add_topic("/x", "std_msgs/msg/Int32", definition="int32 data\nnot_a_type[ also\n")
        w.write("/x", bytes([0, 1, 0, 0]) + bytes(4), 1)
    with pytest.raises(InputError, match="std_msgs/msg/Int32"):
        bag.read_bag(tmp_path / "b")
    with BagWriter(tmp_path / "c") as w:
        w.add_topic("/x", "std_msgs/msg/String")
        w.write("/x", bytes([0, 1, 0, 0, 1]), 1)                 # a string's length cut short
    with pytest.raises(InputError, match="std_msgs/msg/String"):
        bag.read_bag(tmp_path / "c")


def test_another_writers_text_of_the_same_types_is_accepted():
    """Comments, spacing, constants, defaults, `pkg/msg/T` or `pkg/T` and the order of
    the dependency sections do not matter; fields and their order do."""
    installed = message_definition("geometry_msgs/msg/PoseStamped")
    sections = installed.split("=" * 80 + "\n")
    deps = ["\n".join(line for line in s.splitlines() if not line.startswith("#")) for s in sections[1:]]
    terse = "\n===\n".join(["std_msgs/msg/Header   header   # with a comment\nPose pose", *reversed(deps)])
    terse = terse.replace("float64 w 1", "float64 w").replace("MSG: geometry_msgs/Point", "MSG: geometry_msgs/msg/Point")
    assert bag.definition_difference("geometry_msgs/msg/PoseStamped", terse, installed) is None
    assert "field 2" in bag.definition_difference("geometry_msgs/msg/PoseStamped",
                                                  terse.replace("float64 y", "float32 y"), installed)
    assert "does not define geometry_msgs/Pose" in bag.definition_difference(
        "geometry_msgs/msg/PoseStamped", terse.replace("MSG: geometry_msgs/Pose\n", "MSG: geometry_msgs/Other\n"),
        installed)


def test_a_count_larger_than_the_files_can_hold_exits_2(run_bag, tmp_path, capsys):
    """`message_count: 10**12` presized the columns: 43.7 TiB asked for."""
    odd = tmp_path / "odd"
    shutil.copytree(run_bag, odd)
    meta_path = odd / "metadata.yaml"
    meta = yaml.safe_load(meta_path.read_text())
    for e in meta["rosbag2_bagfile_information"]["topics_with_message_count"]:
        if e["topic_metadata"]["name"] == ls.TOPIC_JOINT_STATES:
            e["message_count"] = 10**12
    meta_path.write_text(yaml.safe_dump(meta))
    held = bag.messages_held(bag.mcap_files(odd))
    assert held == bag.read_metadata(run_bag)["message_count"]           # the summary's statistics
    code, err = analyze(odd, tmp_path, capsys)
    assert code == 2 and f"message_count of topic {ls.TOPIC_JOINT_STATES} = 1000000000000" in err, err
    assert f"at most {held}" in err and str(meta_path) in err


def test_what_a_file_without_summary_can_hold_bounds_its_messages(run_bag, tmp_path):
    f = bag.mcap_files(run_bag)[0]
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(f.read_bytes()[:f.stat().st_size * 2 // 3])
    intact = sum(bag.read_bag_contents(cut, recover=True).counts().values())
    held = bag.messages_held([cut])
    assert 0 < intact <= held < 50 * intact        # declared chunk sizes over the smallest message record
