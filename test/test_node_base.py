"""pusupu_ros.node_base with a real node process (the talker helper): lifecycle states
through the standard services, parameters through the rcl_interfaces services
(list/get/describe/set, as `ros2 param` uses them), refusals with reasons, params-file
loading and its errors, /diagnostics, clean exit on SIGTERM."""
from __future__ import annotations

import signal
import subprocess
import sys
import time

import pytest
from rcl_interfaces.msg import Parameter as ParamMsg
from rcl_interfaces.msg import ParameterType, ParameterValue
from rcl_interfaces.srv import DescribeParameters, GetParameters, ListParameters, SetParameters

from pusupu_bringup.supervisor import ChildSpec, Supervisor
from pusupu_ros.node_base import params_file_args, read_params_file, write_params_file
from pusupu_common.validation import InputError

TALKER = [sys.executable, "-m", "pusupu_testing.talker"]


def _call(lc, srv_type, name, request, timeout_s=5.0):
    client = lc.node.create_client(srv_type, name)
    assert client.wait_for_service(timeout_sec=timeout_s), name
    future = client.call_async(request)
    lc.executor.spin_until_future_complete(future, timeout_sec=timeout_s)
    assert future.done(), f"{name} did not answer"
    return future.result()


def _set(lc, name, value, ptype):
    field = {ParameterType.PARAMETER_DOUBLE: "double_value", ParameterType.PARAMETER_INTEGER: "integer_value",
             ParameterType.PARAMETER_STRING: "string_value"}[ptype]
    v = ParameterValue(type=ptype, **{field: value})
    return _call(lc, SetParameters, "/talker/set_parameters",
                 SetParameters.Request(parameters=[ParamMsg(name=name, value=v)])).results[0]


def test_params_file_roundtrip_and_shape(tmp_path):
    p = write_params_file(tmp_path / "p.yaml", {"/**": {"a": 1, "b": 2}, "talker": {"b": 3}})
    assert read_params_file(p, "talker") == {"a": 1, "b": 3}
    (tmp_path / "bad.yaml").write_text("talker:\n  parameters: {a: 1}\n")
    with pytest.raises(InputError, match="parameters"):
        read_params_file(tmp_path / "bad.yaml", "talker")


def _clock_subscriptions(node):
    return [s for s in node.subscriptions if s.topic_name == "/clock"]


def test_a_node_clocked_by_its_steps_has_no_time_source_subscription(rclpy_context):
    """A ``clock_from_steps`` node keeps its own /clock subscription only (the TimeSource's
    is dropped, also after use_sim_time turns off and on) and its clock reads the sim
    time it sets; a node without it keeps the TimeSource's."""
    from rclpy.parameter import Parameter
    from rosgraph_msgs.msg import Clock

    from pusupu_ros.node_base import ManagedNode

    class Stepped(ManagedNode):
        clock_from_steps = True

    plain = ManagedNode("plain", context=rclpy_context)
    stepped = Stepped("stepped", context=rclpy_context)
    try:
        assert len(_clock_subscriptions(plain)) == 1          # rclpy's TimeSource
        assert _clock_subscriptions(stepped) == []
        own = stepped.create_subscription(Clock, "/clock", lambda msg: None, 1)
        for value in (False, True):
            (res,) = stepped.set_parameters([Parameter("use_sim_time", Parameter.Type.BOOL, value)])
            assert res.successful
        assert _clock_subscriptions(stepped) == [own]
        stepped.set_sim_time_ns(1_234_567_891)
        clock = stepped.get_clock()
        assert clock.ros_time_is_active and clock.now().nanoseconds == 1_234_567_891
    finally:
        plain.destroy_node()
        stepped.destroy_node()


def test_locked_parameters_refuse_every_change_naming_the_option(rclpy_context, monkeypatch):
    """pusupu run --lock-parameters (LOCK_PARAMETERS_ENV): every change is refused, with a
    reason naming the option, the declared values from the spec stay; without it the same
    change is taken."""
    from rclpy.parameter import Parameter

    from pusupu_ros.node_base import LOCK_PARAMETERS_ENV, LOCKED_REASON, ManagedNode
    spec = {"gain": {"default": 1.0, "description": "a gain", "range": (0.0, 10.0)}}
    monkeypatch.setenv(LOCK_PARAMETERS_ENV, "1")
    locked = ManagedNode("locked", spec, context=rclpy_context)
    monkeypatch.delenv(LOCK_PARAMETERS_ENV)
    free = ManagedNode("free", spec, context=rclpy_context)
    try:
        assert locked.parameters_locked and not free.parameters_locked
        for name, value in (("gain", 2.0), ("use_sim_time", False)):
            (res,) = locked.set_parameters([Parameter(name, value=value)])
            assert not res.successful and res.reason == LOCKED_REASON and "--lock-parameters" in res.reason
        assert locked.param("gain") == 1.0 and locked.get_parameter("use_sim_time").value is True
        (res,) = free.set_parameters([Parameter("gain", value=2.0)])
        assert res.successful and free.param("gain") == 2.0
    finally:
        locked.destroy_node()
        free.destroy_node()


@pytest.mark.slow
def test_a_locked_node_refuses_changes_through_its_parameter_service(ros_env, supervisors):
    """What ros2 param set sends (the set_parameters service) to a node of a run with
    --lock-parameters: refused with the reason, the value unchanged."""
    from pusupu_ros.node_base import LOCK_PARAMETERS_ENV, LOCKED_REASON
    sup = Supervisor([ChildSpec("talker", TALKER, env={LOCK_PARAMETERS_ENV: "1"})], domain_id=ros_env)
    supervisors.append(sup)
    sup.start()
    sup.wait_for_nodes(timeout_s=20)
    lc = sup.ros()
    r = _set(lc, "gain", 2.0, ParameterType.PARAMETER_DOUBLE)
    assert not r.successful and r.reason == LOCKED_REASON
    values = _call(lc, GetParameters, "/talker/get_parameters", GetParameters.Request(names=["gain"])).values
    assert values[0].double_value == 1.0


def test_refused_transition_and_raising_callback_are_logged(rclpy_context, capfd):
    """An invalid change_state request answers success=False (naming the state) instead of
    killing the node; an exception in a transition callback is logged with its traceback."""
    from lifecycle_msgs.msg import Transition
    from lifecycle_msgs.srv import ChangeState

    from pusupu_ros.node_base import ManagedNode, TransitionCallbackReturn

    class Failing(ManagedNode):
        def on_configure(self, state):
            raise RuntimeError("configure broke")

    node = Failing("failing", context=rclpy_context)
    try:
        (srv,) = [s for s in node.services if s.srv_type is ChangeState]
        req = ChangeState.Request(transition=Transition(id=Transition.TRANSITION_ACTIVATE))
        assert srv.callback(req, ChangeState.Response()).success is False
        assert node.trigger_configure() == TransitionCallbackReturn.ERROR
        err = capfd.readouterr().err
        assert "refused lifecycle transition id=3" in err and "in state unconfigured" in err
        assert "on_configure raised" in err and "RuntimeError: configure broke" in err
    finally:
        node.destroy_node()


@pytest.mark.slow
def test_unknown_or_out_of_range_parameter_in_file_refuses_to_start(tmp_path, ros_env):
    for params, expect in (({"no_such_param": 1.0}, "no_such_param"), ({"rate_hz": 1e6}, "rate_hz")):
        f = write_params_file(tmp_path / "p.yaml", {"talker": params})
        r = subprocess.run([*TALKER, *params_file_args(f)], capture_output=True, text=True, timeout=30)
        assert r.returncode != 0, r.stderr
        assert expect in r.stderr


@pytest.mark.slow
def test_lifecycle_parameters_diagnostics_and_sigterm(tmp_path, ros_env, supervisors):
    from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus

    f = write_params_file(tmp_path / "p.yaml", {"talker": {"rate_hz": 500.0, "mode": "zero", "count": 10}})
    sup = Supervisor([ChildSpec("talker", [*TALKER, *params_file_args(f)])], domain_id=ros_env)
    supervisors.append(sup)
    sup.start()
    sup.wait_for_nodes(timeout_s=20)
    lc = sup.ros()
    assert "/talker" in lc.node_names()
    assert lc.get_state("talker") == "unconfigured"

    names = _call(lc, ListParameters, "/talker/list_parameters", ListParameters.Request()).result.names
    assert {"rate_hz", "count", "t0_s", "out_path", "mode", "gain", "use_sim_time"} <= set(names)
    values = _call(lc, GetParameters, "/talker/get_parameters",
                   GetParameters.Request(names=["rate_hz", "mode", "count", "use_sim_time"])).values
    assert (values[0].double_value, values[1].string_value, values[2].integer_value, values[3].bool_value) \
        == (500.0, "zero", 10, False)
    desc = _call(lc, DescribeParameters, "/talker/describe_parameters",
                 DescribeParameters.Request(names=["rate_hz", "count", "mode"])).descriptors
    assert desc[0].description == "tick rate [Hz]"
    assert (desc[0].floating_point_range[0].from_value, desc[0].floating_point_range[0].to_value) == (1.0, 5000.0)
    assert desc[1].read_only and desc[1].integer_range[0].to_value == 1_000_000
    assert "ramp" in desc[2].additional_constraints

    # run-time changes: accepted, or refused with a reason
    assert _set(lc, "gain", 2.0, ParameterType.PARAMETER_DOUBLE).successful
    r = _set(lc, "gain", 0.0, ParameterType.PARAMETER_DOUBLE)
    assert not r.successful and "refused" in r.reason            # the node's own hook
    assert not _set(lc, "rate_hz", 1e5, ParameterType.PARAMETER_DOUBLE).successful   # range
    assert not _set(lc, "count", 5, ParameterType.PARAMETER_INTEGER).successful        # read_only
    r = _set(lc, "mode", "square", ParameterType.PARAMETER_STRING)
    assert not r.successful and "ramp" in r.reason                # choices
    values = _call(lc, GetParameters, "/talker/get_parameters", GetParameters.Request(names=["gain", "rate_hz"])).values
    assert (values[0].double_value, values[1].double_value) == (2.0, 500.0)

    got = []
    lc.node.create_subscription(DiagnosticArray, "/diagnostics", got.append, 10)
    assert lc.change_state("talker", "configure") == "inactive"
    time.sleep(0.3)                                       # subscription matched before activate
    assert lc.change_state("talker", "activate") == "active"
    deadline = time.monotonic() + 5
    while not got and time.monotonic() < deadline:
        lc.executor.spin_once(timeout_sec=0.05)
    st = got[0].status[0]
    assert st.level == DiagnosticStatus.OK and st.hardware_id == "/talker"
    assert {kv.key: kv.value for kv in st.values} == {"count": "10"}
    assert lc.change_state("talker", "deactivate") == "inactive"
    with pytest.raises(RuntimeError, match="refused"):      # not valid from inactive
        lc.change_state("talker", "configure")
    assert lc.get_state("talker") == "inactive"            # and the node survived it

    proc = sup.children["talker"].proc
    proc.send_signal(signal.SIGTERM)
    assert proc.wait(timeout=10) == 0


@pytest.mark.slow
@pytest.mark.parametrize("executor", ["events", "single"])
def test_both_executors_serve_lifecycle_and_stop_on_sigint(ros_env, supervisors, executor):
    sup = Supervisor([ChildSpec("talker", TALKER, env={"PUSUPU_TEST_EXECUTOR": executor})], domain_id=ros_env)
    supervisors.append(sup)
    sup.start()
    sup.wait_for_nodes(timeout_s=20)
    assert sup.transition_all("configure") == {"talker": "inactive"}
    assert sup.transition_all("activate") == {"talker": "active"}
    t = time.monotonic()
    assert sup.stop(sigint_timeout_s=5.0) == {"talker": 0}     # SIGINT alone was enough
    assert time.monotonic() - t < 5.0
