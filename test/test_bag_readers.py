"""Every bag opens in rosbags (an independent pure-Python reader) with the values the
project's reader (mcap + mcap_ros2) decodes: the lockstep topics' CDR templates, and the
bag of a real graph run, every topic, every message."""
from __future__ import annotations

import json
import os
import random
import subprocess
import sys

import numpy as np
import pytest
import yaml
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory

import pusupu_bag as bag
from pusupu_bag import message_definition
from pusupu_analysis import results
from pusupu_ros import lockstep as ls

from pusupu_testing.close import assert_close
from pusupu_testing.inprocess_bag import tour_scenario, write_run_bag
from pusupu_testing.message_fields import random_field_values
from pusupu_testing.rosbags_rewrite import rewrite_with_rosbags
from pusupu_testing.scenarios import TINY, TINY_STEPS
from pusupu_testing.two_readers import assert_bags_read_alike, assert_same, rosbags_messages


def _typestore_with(type_names):
    from rosbags.typesys import Stores, get_types_from_msg, get_typestore
    store = get_typestore(Stores.ROS2_JAZZY)
    for name in type_names:
        if name.startswith("pusupu_msgs/"):
            store.register(get_types_from_msg(message_definition(name).split("\n" + "=" * 80)[0], name))
    return store


def test_lockstep_templates_decode_in_rosbags():
    """What each lockstep publisher sends (CdrTemplate bytes) must be a CDR message of
    exactly its size: rosbags refuses more than 3 trailing bytes, and the slider reference
    (JointState with an empty effort) used to carry rmw_fastrtps's 4 bytes of estimate."""
    from mcap_ros2.decoder import DecoderFactory
    from mcap.records import Schema
    store = _typestore_with(ls.TOPIC_TYPES.values())
    factory = DecoderFactory()
    rnd = random.Random(11)
    numeric = {
        ls.TOPIC_JOINT_STATES: ["position", "velocity", "effort"],
        ls.TOPIC_SLIDER_REFERENCE: ["position", "velocity"],
        ls.TOPIC_LOAD_CELL: ["wrench.force.z"],
        ls.TOPIC_PLATFORM_POSE: ["pose.position.x", "pose.orientation.w"],
        ls.TOPIC_FORCE_SETPOINT: ["step", "method", "branch_force", "generalized_force"],
        ls.TOPIC_PMAC_COMMAND: ["step", "mode", "command"],
        ls.TOPIC_DSP_COMMAND: ["step", "mode", "command"],
        ls.TOPIC_PMAC_STATE: ["step", "reference", "measured", "error", "output", "saturated"],
        ls.TOPIC_DSP_STATE: ["step", "reference", "measured", "error", "output", "saturated"],
    }
    for sid, (topic, extra) in enumerate(numeric.items(), start=1):
        type_name = ls.TOPIC_TYPES[topic]
        template = ls.layout_of(topic, controller="fofpid")
        fields = [*ls.STAMP_FIELDS, *extra]
        tpl = ls.CdrTemplate(template, fields)
        schema = Schema(id=sid, name=type_name, encoding="ros2msg", data=message_definition(type_name).encode())
        decode = factory.decoder_for("cdr", schema)
        for _ in range(5):
            values = random_field_values(template, fields, rnd)
            data = tpl.encode(*values)
            assert len(data) % 4 == 0 or topic in (ls.TOPIC_PMAC_STATE, ls.TOPIC_DSP_STATE), (topic, len(data))
            theirs = store.deserialize_cdr(data, type_name)          # raises on a size mismatch
            assert_same(decode(data), theirs, topic)
            # the fast path reads back every number written (exactly: all float64, ints, bools);
            # None would be a layout it does not recognise
            back = tpl.decode(data)
            assert back is not None and [list(v) if isinstance(v, tuple) else v for v in back] == values, topic


def _field(msg, path: str):
    for p in path.split("."):
        msg = getattr(msg, p)
    return msg


def test_columns_are_what_the_mcap_library_decodes(tmp_path):
    """The analysis' columnar read (its fast path: numpy gathers at the lockstep
    templates' offsets, from the scanner's chunk batches) against the mcap library's own
    seeking reader and mcap_ros2's decoder, on an in-process run's bag: every signal
    topic, every message, the same stamps, log times and numbers, exactly."""
    bag_dir = tmp_path / "bag"
    write_run_bag(tour_scenario(tmp_path, 0.9), bag_dir)
    run = results.read_run_bag(bag_dir, with_pose=True)
    decoded: dict[str, list] = {t: [] for t in results.SIGNAL_FIELDS}
    with open(bag.mcap_files(bag_dir)[0], "rb") as f:
        for _, channel, message, msg in make_reader(f, decoder_factories=[DecoderFactory()]).iter_decoded_messages(
                topics=list(results.SIGNAL_FIELDS), log_time_order=False):
            decoded[channel.topic].append((message.log_time, msg))
    fields = {t: dict(f, **(results.POSE_FIELDS if t == ls.TOPIC_PLATFORM_POSE else {}))
              for t, f in results.SIGNAL_FIELDS.items()}
    for topic, columns in fields.items():
        got, msgs = run.bag.columns[topic], decoded[topic]
        assert run.bag.fast[topic] == len(msgs) > 800, topic          # every message by the fast path
        assert got["stamp_ns"].tolist() == [bag.stamp_ns(m) for _, m in msgs], topic
        assert got["log_time_ns"].tolist() == [t for t, _ in msgs], topic
        for name, (paths, width) in columns.items():
            want = np.array([np.concatenate([np.asarray(_field(m, p), dtype=float).reshape(-1) for p in paths])
                             for _, m in msgs]).reshape(len(msgs), width)
            np.testing.assert_array_equal(got[name], want, err_msg=f"{topic} {name}")


@pytest.mark.slow
def test_graph_run_bag_reads_alike_in_mcap_and_rosbags(tmp_path, ros_env):
    """A real (short) graph run; its bag read by mcap + mcap_ros2 (the project's reader,
    strict), mcap's seeking reader and rosbags: the same messages with the same values,
    on every topic."""
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory
    path = tmp_path / "tiny.yaml"
    path.write_text(yaml.safe_dump(TINY))
    out = tmp_path / "run"
    r = subprocess.run([sys.executable, "-m", "pusupu.cli", "run", "--no-progress", "--scenario", str(path),
                        "--out", str(out)],
                       capture_output=True, text=True, timeout=240, env=os.environ.copy())
    assert r.returncode == 0, r.stderr[-3000:]
    ours = bag.read_bag(out / "bag")
    assert set(ours) == set(ls.TOPIC_TYPES)                     # every topic has messages
    theirs = rosbags_messages(out / "bag")
    n = assert_bags_read_alike(ours, theirs)
    with open(out / "bag" / "bag_0.mcap", "rb") as f:
        seeking = list(make_reader(f, decoder_factories=[DecoderFactory()]).iter_decoded_messages())
    assert n == len(seeking) == bag.read_metadata(out / "bag")["message_count"]
    steps = len(ours[ls.TOPIC_JOINT_STATES])
    assert steps == TINY_STEPS and len(ours[ls.TOPIC_SLIDER_REFERENCE]) == steps

    # the same bag as another tool writes it (rosbags' writer, every message deserialized and
    # serialized again by rosbags, its own message definitions): pusupu analyze of that bag
    # alone gives the run's own numbers
    other = tmp_path / "rosbags_bag"
    rewrite_with_rosbags(out / "bag", other)
    an = tmp_path / "analyzed"
    r = subprocess.run([sys.executable, "-m", "pusupu.cli", "analyze", str(other), "--out", str(an),
                        "--no-figures"], capture_output=True, text=True, timeout=240, env=os.environ.copy())
    assert r.returncode == 0, r.stderr[-3000:]
    a, s = (json.loads((d / "summary.json").read_text()) for d in (an, out))
    for key in ("position_error_mm", "branch_force_error_N", "peak_branch_force_N", "peak_branch_force_reference_N",
                "max_peak_branch_force_N", "duration_s", "control_rate_hz", "plant_substeps", "load_cell_noise_std_N",
                "position_controller",
                "force_controller", "redundant", "distribution", "topics", "timing", "steps"):
        assert_close(a[key], s[key], key)
