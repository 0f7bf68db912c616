"""pusupu_ros.rclpy_adapter against the pinned rclpy: the two accesses past rclpy's public
API still find what they need, and the reason for each still holds. A new rclpy fails
here (then re-check the adapter: drop what its public API now offers)."""
from __future__ import annotations

import importlib.metadata
import re
from pathlib import Path

import pytest
from lifecycle_msgs.msg import Transition
from lifecycle_msgs.srv import ChangeState
from rclpy.lifecycle import LifecycleNode, TransitionCallbackReturn
from rclpy.node import Node
from rclpy.parameter import Parameter

from pusupu_ros import rclpy_adapter
from pusupu_ros.node_base import write_params_file

REPO = Path(__file__).resolve().parents[1]


def test_the_adapter_was_written_for_the_pinned_and_installed_rclpy():
    pinned = re.search(r"^ros-jazzy-rclpy==(\S+)$", (REPO / "requirements.txt").read_text(), re.M).group(1)
    assert pinned == rclpy_adapter.RCLPY_VERSION
    assert importlib.metadata.version("ros-jazzy-rclpy") == pinned


def test_parameter_overrides_has_the_undeclared_values_of_file_and_constructor(rclpy_context, tmp_path):
    f = write_params_file(tmp_path / "p.yaml", {"probe": {"from_file": 2.5}})
    node = Node("probe", context=rclpy_context, parameter_overrides=[Parameter("given", value=7)],
                cli_args=["--ros-args", "--params-file", str(f)])
    try:
        assert not node.has_parameter("from_file") and not node.has_parameter("given")    # not declared
        overrides = rclpy_adapter.parameter_overrides(node)
        assert overrides["from_file"].value == 2.5 and overrides["given"].value == 7
        assert all(isinstance(p, Parameter) for p in overrides.values())
    finally:
        node.destroy_node()


def _activate_unconfigured(node):
    req = ChangeState.Request(transition=Transition(id=Transition.TRANSITION_ACTIVATE))
    return rclpy_adapter.change_state_service(node).callback(req, ChangeState.Response())


def test_rclpy_raises_for_an_invalid_transition_and_the_guard_answers_false(rclpy_context):
    node = LifecycleNode("lc_probe", context=rclpy_context)
    try:
        with pytest.raises(Exception):          # why the guard exists: rclpy's RCLError
            _activate_unconfigured(node)
        refused = []
        assert rclpy_adapter.guard_change_state(node, lambda req, exc: refused.append((req.transition.id, exc)))
        assert _activate_unconfigured(node).success is False
        assert [i for i, _ in refused] == [Transition.TRANSITION_ACTIVATE]
        assert node.trigger_configure() == TransitionCallbackReturn.SUCCESS      # valid ones still work
    finally:
        node.destroy_node()


def test_no_change_state_service_nothing_to_guard(rclpy_context):
    node = LifecycleNode("lc_quiet", context=rclpy_context, enable_communication_interface=False)
    try:
        assert rclpy_adapter.change_state_service(node) is None
        assert rclpy_adapter.guard_change_state(node, lambda req, exc: None) is False
    finally:
        node.destroy_node()


# rclpy's private members pusupu has needed, and the ways of reaching past its API
_PRIVATE = {"_parameter_overrides", "_callbacks", "_time_source", "_state_machine", "__self__"}


def test_only_the_adapter_reaches_past_rclpys_public_api():
    import ast
    adapter = REPO / "src/pusupu_ros/pusupu_ros/rclpy_adapter.py"
    found = []
    for p in sorted((REPO / "src").rglob("*.py")):
        if p == adapter or ".venv" in p.parts:
            continue
        for node in ast.walk(ast.parse(p.read_text(encoding="utf-8"))):
            if isinstance(node, ast.Attribute) and node.attr in _PRIVATE:
                found.append(f"{p.relative_to(REPO)}:{node.lineno}: .{node.attr}")
            if isinstance(node, ast.Assign) and any(isinstance(t, ast.Attribute) and t.attr == "callback"
                                                     for t in node.targets):
                found.append(f"{p.relative_to(REPO)}:{node.lineno}: a replaced service or subscription callback")
    assert not found, "\n".join(found)
