"""The controller shell (pusupu_ros.controller_node) on real topics, in this process:
the setpoints come in the planner's blocks and are filed by step, a measurement whose
setpoint is not in yet waits for the block that brings it, and a setpoint whose stamp is
not its block's log time stops the role with a named fault."""
from __future__ import annotations

import time

import pytest

from pusupu_ros import lockstep as ls

DT_NS = 1_000_000          # 1 kHz


def _setpoint_block(steps, stamp_offset_ns: int = 0) -> bytes:
    """The planner's block of ``steps``: slider references and force setpoints, as it sends them."""
    ref, force = ls.template_of(ls.TOPIC_SLIDER_REFERENCE), ls.template_of(ls.TOPIC_FORCE_SETPOINT)
    topics = [ls.TOPIC_SLIDER_REFERENCE, ls.TOPIC_FORCE_SETPOINT]
    index, times, sizes, data = [], [], [], b""
    for k in steps:
        ns = k * DT_NS
        sec, nsec = divmod(ns + stamp_offset_ns, 1_000_000_000)
        for i, payload in enumerate((ref.encode(sec, nsec, [0.0] * 6, [0.0] * 6),
                                     force.encode(sec, nsec, k, 1, [100.0 + k] * 6, 0.0, [0.0] * 6, 1.0, 0.0))):
            payload += bytes(-len(payload) % 4)
            index.append(i)
            times.append(ns)
            sizes.append(len(payload))
            data += payload
    return ls.encode_record_block("planner", topics, index, times, sizes, data)


def _load_cell(k: int, force_N: float = 95.0) -> bytes:
    sec, nsec = divmod(k * DT_NS, 1_000_000_000)
    return ls.template_of(ls.TOPIC_LOAD_CELL).encode(sec, nsec, force_N)


@pytest.fixture
def dsp(request, rclpy_context):
    """An active dsp node (its parameters: the test's ``indirect`` parameter, default none)
    and a test node with the planner's and the plant's publishers."""
    import gc

    import rclpy
    from diagnostic_msgs.msg import DiagnosticArray
    from geometry_msgs.msg import WrenchStamped
    from pusupu_msgs.msg import AxisCommand, ControllerState, RecordBlock
    from rclpy.parameter import Parameter

    from pusupu_force_ctrl.dsp_node import DspNode
    params = getattr(request, "param", {})
    node = DspNode(context=rclpy_context, parameter_overrides=[Parameter(k, value=v) for k, v in params.items()])
    peer = rclpy.create_node("shell_test", context=rclpy_context)
    ex = rclpy.executors.SingleThreadedExecutor(context=rclpy_context)
    ex.add_node(node)
    ex.add_node(peer)
    got = {"commands": [], "errors": [], "frozen": 0, "states": []}
    gc.unfreeze()
    try:
        node.trigger_configure()
        # the plant's and the recorder's readers first, as in a graph: activation waits for them
        tpl = ls.template_of(ls.TOPIC_DSP_COMMAND)
        peer.create_subscription(AxisCommand, ls.TOPIC_DSP_COMMAND, lambda d: got["commands"].append(tpl.decode(d)[2]),
                                 ls.DATA_QOS, raw=True)
        peer.create_subscription(RecordBlock, ls.TOPIC_RECORD, lambda d: None, ls.RECORD_QOS, raw=True)
        t0 = time.monotonic()
        node.trigger_activate()
        got["activate_s"] = time.monotonic() - t0
        got["frozen"] = gc.get_freeze_count()
        pubs = {"block": peer.create_publisher(RecordBlock, ls.TOPIC_SETPOINTS, ls.RECORD_QOS),
                "cell": peer.create_publisher(WrenchStamped, ls.TOPIC_LOAD_CELL, ls.DATA_QOS)}
        peer.create_subscription(ControllerState, ls.TOPIC_DSP_STATE, got["states"].append, ls.DATA_QOS)
        peer.create_subscription(DiagnosticArray, ls.TOPIC_DIAGNOSTICS,
                                 lambda a: got["errors"].extend(s.message for s in a.status
                                                                if s.level in (2, b"\x02")), ls.DIAGNOSTICS_QOS)

        def spin_until(cond, what, timeout_s=30.0):
            end = time.monotonic() + timeout_s
            while not cond():
                assert time.monotonic() < end, f"timeout waiting for {what}"
                ex.spin_once(timeout_sec=0.02)

        spin_until(lambda: all(p.get_subscription_count() >= 1 for p in pubs.values())
                   and node.pub_cmd.get_subscription_count() >= 1 and node.pub_state.get_subscription_count() >= 1,
                   "the topics to match")
        yield pubs, got, spin_until, ex
    finally:
        gc.unfreeze()
        ex.shutdown()
        node.destroy_node()
        peer.destroy_node()


def test_activation_freezes_the_heap(dsp):
    """realtime.freeze_heap: what the node loaded is out of the full collections' walk. And
    activation found the command's and the record blocks' readers (pusupu_ros.matching):
    it did not wait out the match timeout."""
    from pusupu_ros.matching import MATCH_TIMEOUT_S
    _, got, _, _ = dsp
    assert got["frozen"] > 10_000
    assert got["activate_s"] < MATCH_TIMEOUT_S


def test_a_measurement_waits_for_the_block_that_brings_its_setpoint(dsp):
    pubs, got, spin_until, ex = dsp
    pubs["cell"].publish(_load_cell(0))                 # before any setpoint: it waits
    end = time.monotonic() + 1.0
    while time.monotonic() < end:
        ex.spin_once(timeout_sec=0.02)
    assert got["commands"] == []
    pubs["block"].publish(_setpoint_block(range(0, 50)))
    spin_until(lambda: got["commands"] == [0], "the command of step 0")
    for k in (1, 2, 3):                                  # filed: each measurement is answered at once
        pubs["cell"].publish(_load_cell(k))
        spin_until(lambda: len(got["commands"]) == k + 1, f"the command of step {k}")
    assert got["commands"] == [0, 1, 2, 3] and got["errors"] == []


def test_a_setpoint_stamped_off_its_block_time_is_a_named_fault(dsp):
    pubs, got, spin_until, ex = dsp
    pubs["block"].publish(_setpoint_block(range(0, 50), stamp_offset_ns=DT_NS))
    pubs["cell"].publish(_load_cell(0))
    spin_until(lambda: got["errors"], "the fault")
    assert "input refused" in got["errors"][0] and "its setpoint block's log time 0" in got["errors"][0]
    assert got["commands"] == []


@pytest.mark.parametrize("dsp", [{"link_delay_s": 0.002, "state_every_n_steps": 1}], indirect=True)
def test_state_reference_is_the_setpoint_the_link_delivered(dsp):
    """/pusupu/dsp/state's reference (and so its error) is what the controller acted on:
    with a 2 ms link at 1 kHz, step k's is the setpoint sent for step k - 2 (the first
    one before anything has arrived), not step k's own (100 + k N in the block)."""
    pubs, got, spin_until, ex = dsp
    pubs["block"].publish(_setpoint_block(range(0, 50)))
    for k in range(6):
        pubs["cell"].publish(_load_cell(k, 95.0))
        spin_until(lambda: len(got["states"]) == k + 1, f"the state of step {k}")
    assert [m.step for m in got["states"]] == list(range(6)) and got["errors"] == []
    used = [100.0 + max(k - 2, 0) for k in range(6)]
    assert [list(m.reference) for m in got["states"]] == [[u] for u in used]
    assert [list(m.error) for m in got["states"]] == [[u - 95.0] for u in used]
    assert [list(m.measured) for m in got["states"]] == [[95.0]] * 6
