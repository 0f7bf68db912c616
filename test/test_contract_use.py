"""Everything derives from the graph contract (pusupu_common.contract): the ROS-free
analysis reads a bag without importing ROS, with the layouts the ROS publishers use; no
product module restates a topic name or builds a QoS by hand; the branch numbering is
one constant."""
from __future__ import annotations

import ast
import json
import subprocess
import sys
from pathlib import Path

import pytest

from pusupu_common import contract
from pusupu_common.cdr_layout import definition_layout

REPO = Path(__file__).resolve().parents[1]
ROS_MODULES = ("rclpy", "rosidl", "rpyutils", "builtin_interfaces", "std_msgs", "sensor_msgs", "geometry_msgs",
               "diagnostic_msgs", "pusupu_msgs", "pusupu_ros")
# the one module that names topics, and the one that makes rclpy QoS profiles
CONTRACT = REPO / "src/pusupu_common/pusupu_common/contract.py"
QOS_ADAPTER = REPO / "src/pusupu_ros/pusupu_ros/qos.py"


def _modules_after(code: str) -> list[str]:
    out = subprocess.run([sys.executable, "-c", code + "\nimport json, sys\nprint(json.dumps(sorted(sys.modules)))"],
                         capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, out.stderr[-3000:]
    return json.loads(out.stdout.strip().splitlines()[-1])


def test_analysis_imports_no_ros_and_no_launch_code():
    mods = _modules_after("import pusupu_analysis.results, pusupu_analysis.run_signals, pusupu_analysis.run_record, "
                          "pusupu_analysis.analyze, pusupu_bag.reader, pusupu_bag.writer")
    assert [m for m in mods if m.split(".")[0] in ROS_MODULES + ("pusupu_bringup",)] == []


@pytest.fixture(scope="module")
def bag(tmp_path_factory):
    from pusupu_testing.inprocess_bag import tour_scenario, write_run_bag
    d = tmp_path_factory.mktemp("contract")
    write_run_bag(tour_scenario(d, 0.2), d / "bag", "imc", "fofpid")
    return d / "bag"


def test_analysis_reads_a_bag_on_the_fast_path_without_ros(bag):
    code = (f"from pusupu_analysis import results\nrb = results.read_run_bag({str(bag)!r})\n"
            "assert rb.n_steps > 0, rb.n_steps\n"
            "assert all(rb.bag.fast[t] == rb.bag.counts[t] > 0 for t in results.SIGNAL_FIELDS "
            "if t in rb.bag.counts), rb.bag.fast")
    mods = _modules_after(code)
    assert [m for m in mods if m.split(".")[0] in ROS_MODULES] == []


def test_the_analysis_follows_the_contract():
    """A topic renamed in the contract is the one the analysis asks a bag for."""
    code = ("from pusupu_common import contract\n"
            "contract.SIGNAL_FIELDS['/renamed/load_cell'] = contract.SIGNAL_FIELDS.pop(contract.TOPIC_LOAD_CELL)\n"
            "from pusupu_analysis import results\n"
            "print('TOPICS', results.required_topics())")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, out.stderr[-3000:]
    line = next(x for x in out.stdout.splitlines() if x.startswith("TOPICS"))
    assert "/renamed/load_cell" in line and contract.TOPIC_LOAD_CELL not in line


@pytest.mark.parametrize("topic", sorted(contract.LAYOUTS))
def test_the_ros_free_layout_is_the_publishers_cdr_template(topic):
    """The fast layout the ROS-free readers make from a type's definition and the
    contract is byte for byte the one rclpy serializes (CdrTemplate checks its own
    against serialize_message)."""
    from pusupu_bag import definition_fields
    from pusupu_bag.writer import message_definition
    from pusupu_ros.cdr import template_of
    kw = {"controller": "pi"} if topic.endswith("/state") else {}
    tpl = template_of(topic, **kw)
    type_name = contract.TOPIC[topic].type
    size, numbers, fixed = definition_layout(type_name, definition_fields(type_name, message_definition(type_name)),
                                             {**contract.LAYOUTS[topic], **kw})
    assert size + 4 == tpl.length
    assert tuple(fixed) == tpl.fixed_bytes
    assert numbers == tpl.field_offsets


def _product_files() -> list[Path]:
    out = []
    for p in sorted((REPO / "src").rglob("*.py")):
        parts = p.relative_to(REPO).parts
        if "test" in parts or ".venv" in parts or parts[1] == "pusupu_testing" or p.name == "setup.py":
            continue
        out.append(p)
    return out


def _docstrings(tree) -> set[int]:
    ids = set()
    for node in ast.walk(tree):
        body = getattr(node, "body", None)
        if isinstance(body, list) and body and isinstance(body[0], ast.Expr) \
                and isinstance(body[0].value, ast.Constant):
            ids.add(id(body[0].value))
    return ids


def test_no_product_module_names_a_topic_or_builds_a_qos_but_the_contract():
    names = {t.name for t in contract.TOPICS} | {contract.TOPIC_PARAMETER_EVENTS, contract.TOPIC_RUN_CONTROL}
    found = []
    for p in _product_files():
        tree = ast.parse(p.read_text(encoding="utf-8"))
        docs = _docstrings(tree)
        for node in ast.walk(tree):
            if p != CONTRACT and isinstance(node, ast.Constant) and isinstance(node.value, str) \
                    and id(node) not in docs and (node.value in names or node.value.startswith(contract.NAMESPACE + "/")):
                found.append(f"{p.relative_to(REPO)}:{node.lineno}: {node.value!r}")
            if p != QOS_ADAPTER and isinstance(node, ast.Call) and isinstance(node.func, (ast.Name, ast.Attribute)) \
                    and (node.func.id if isinstance(node.func, ast.Name) else node.func.attr) == "QoSProfile":
                found.append(f"{p.relative_to(REPO)}:{node.lineno}: QoSProfile(...)")
    assert not found, "topics or QoS outside the contract:\n" + "\n".join(found)


def test_the_models_number_the_branches_as_the_contract():
    from pusupu_dynamics import checks
    from pusupu_plant_sim import kernels
    assert checks.REDUNDANT_BRANCH is contract.REDUNDANT_BRANCH and kernels.CELL_BRANCH == contract.REDUNDANT_BRANCH
    assert contract.REDUNDANT_BRANCH not in checks.NON_REDUNDANT_COLUMNS
    assert len(checks.NON_REDUNDANT_COLUMNS) == contract.BRANCHES
