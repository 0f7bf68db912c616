"""The graph contract is plain data (no ROS import) and consistent in itself."""
from __future__ import annotations

import json
import subprocess
import sys

import pytest

from pusupu_common import contract
from pusupu_common.cdr_layout import idl_type

ROS_MODULES = ("rclpy", "rosidl", "rpyutils", "builtin_interfaces", "std_msgs", "sensor_msgs", "pusupu_msgs",
               "pusupu_ros")


def _imported_after(code: str) -> list[str]:
    out = subprocess.run([sys.executable, "-c", code + "\nimport json, sys\nprint(json.dumps(sorted(sys.modules)))"],
                         capture_output=True, text=True, timeout=120, check=True)
    return json.loads(out.stdout.strip().splitlines()[-1])


def test_the_contract_imports_no_ros():
    mods = _imported_after("import pusupu_common.contract, pusupu_common.cdr_layout")
    assert "pusupu_common.contract" in mods
    assert [m for m in mods if m.split(".")[0] in ROS_MODULES] == []


def test_the_signals_analysis_reads_are_fast_fields_of_recorded_topics():
    for topic, columns in contract.SIGNAL_FIELDS.items():
        assert topic in contract.TOPIC_TYPES, topic
        for paths, width in columns.values():
            assert set(paths) <= set(contract.TOPIC[topic].fields), (topic, paths)
    for paths, _ in contract.POSE_FIELDS.values():
        assert set(paths) <= set(contract.TOPIC[contract.TOPIC_PLATFORM_POSE].fields)


def test_every_topic_read_in_place_has_a_layout():
    read_in_place = {t.name for t in contract.TOPICS if t.fields}
    assert read_in_place == set(contract.LAYOUTS)


def test_branch_numbering():
    assert contract.BRANCHES == 6 and contract.REDUNDANT_BRANCH == 5 and contract.POSITION_AXES == 5
    assert contract.FORCE_AXIS_NAME == "axis_6"
    assert contract.POSITION_AXIS_NAMES == tuple(f"axis_{i}" for i in range(1, 6))


def test_every_signal_has_an_si_unit():
    for columns in contract.SIGNAL_FIELDS.values():
        for name in columns:
            assert name in contract.UNITS, name
    assert len(contract.UNITS["pose"]) == len(contract.POSE_COMPONENTS)


def test_the_topic_table_renders_the_qos_as_data():
    md = contract.topics_markdown()
    rows = md.splitlines()
    assert len(rows) == 2 + len(contract.TOPICS)
    assert "| `/clock` | rosgraph_msgs/msg/Clock | plant | planner |" in md
    diag = next(r for r in rows if r.startswith("| `/diagnostics`"))
    assert "reliable, keep-last 100, transient-local" in diag
    rec = next(r for r in rows if r.startswith("| `/pusupu/record`"))
    assert f"reliable, keep-all (depth {contract.RECORD_QOS.depth}), volatile" in rec


def test_the_recorder_asks_diagnostics_for_what_was_sent_before_it_matched():
    assert contract.recorder_qos(contract.TOPIC_DIAGNOSTICS, 7) == contract.Qos(
        "reliable", contract.DIAGNOSTICS_QOS.durability, "keep_last", 7)
    assert contract.recorder_qos(contract.TOPIC_JOINT_STATES, 7).durability == "volatile"


@pytest.mark.parametrize("msg, idl", [("float64", "double"), ("float64[]", "sequence<double>"),
                                      ("float64[6]", "double[6]"), ("string[<=3]", "sequence<string, 3>"),
                                      ("bool", "boolean"), ("std_msgs/Header", "std_msgs/Header")])
def test_msg_types_in_idl(msg, idl):
    assert idl_type(msg) == idl
