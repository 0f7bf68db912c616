"""graph_monitor without processes: sequences of /diagnostics arrays (real messages,
handed to the monitor as its subscription would), a silent clock and a child's exit
turned into Fault records; the fault record itself; the progress figures."""
import os
import time
from types import SimpleNamespace

import pytest
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue

from pusupu_bringup.graph_monitor import (Fault, FaultStop, GraphMonitor, last_error_line, process_state,
                                          progress_figures, progress_postfix)
from pusupu_bringup.graph_startup import NODES
from pusupu_bringup.supervisor import ChildExit
from pusupu_ros import lockstep as ls
from pusupu_ros.node_base import RUN_TOKEN_KEY

TOKEN = "feedc0de"
DT_NS = 1_000_000
FAULT_KEYS = ["kind", "node", "message", "wall_s", "sim_time_s"]


def array(node, message, level=DiagnosticStatus.OK, stamp_ns=0, values=None, name=None, token=TOKEN):
    kv = {**(values or {}), **({RUN_TOKEN_KEY: token} if token is not None else {})}
    st = DiagnosticStatus(level=level, name=f"{node}: {name or node}", message=message, hardware_id=f"/{node}",
                          values=[KeyValue(key=str(k), value=str(v)) for k, v in kv.items()])
    arr = DiagnosticArray(status=[st])
    arr.header.stamp.sec, arr.header.stamp.nanosec = divmod(stamp_ns, 1_000_000_000)
    return arr


def recorder_counts(counts):
    return array("recorder", "recording", name=ls.STATUS_COUNTS_NAME,
                 values={ls.RECORDED_PREFIX + t: n for t, n in counts.items()})


def monitor(n_steps=1000, recorder_answer=None):
    """A monitor whose children run (this process) and whose executor, when spun,
    delivers the recorder's next counts status ``recorder_answer`` (None: nothing)."""
    mon = GraphMonitor(NODES, TOKEN, DT_NS, n_steps)
    me = SimpleNamespace(proc=SimpleNamespace(pid=os.getpid(), poll=lambda: None), log_path=None)

    def spin_once(timeout_sec):
        if recorder_answer is not None:
            mon.on_diagnostics(recorder_counts(recorder_answer))

    mon.attach({n: me for n in NODES}, lambda: None)
    subscribed = []
    node = SimpleNamespace(create_subscription=lambda *args: subscribed.append(args[1:3]))
    mon.subscribe(SimpleNamespace(node=node, executor=SimpleNamespace(spin_once=spin_once)))
    assert subscribed == [(ls.TOPIC_DIAGNOSTICS, mon.on_diagnostics)]
    return mon


def test_statuses_of_this_run_move_the_clock_and_end_the_run():
    mon = monitor(n_steps=200)
    mon.on_diagnostics(array("plant", "running", stamp_ns=50 * DT_NS, values={ls.KEY_STEP: 50}))
    assert mon.watch.clock_ns == 50 * DT_NS and mon.sim_s() == pytest.approx(0.05)
    # another run's plant (other token), a node not of ours, a status without token: ignored
    mon.on_diagnostics(array("plant", "running", values={ls.KEY_STEP: 150}, token="other"))
    mon.on_diagnostics(array("plant", "running", values={ls.KEY_STEP: 150}, token=None))
    mon.on_diagnostics(array("stranger", "oops", level=DiagnosticStatus.ERROR))
    assert mon.watch.clock_ns == 50 * DT_NS and mon.watch.errors == [] and len(mon.watch.seen) == 1
    mon.on_diagnostics(array("plant", ls.STATUS_RUN_COMPLETE, values={ls.KEY_STEP: 120}))
    assert mon.watch.done and mon.watch.clock_ns == 199 * DT_NS and mon.watch.plant_steps == [50, 120]
    mon.check_errors()                        # nothing to raise
    assert mon.fault is None


def test_final_counts_and_recorder_counts_decide_drained():
    mon = monitor()
    for node in ("planner", "pmac", "dsp"):
        mon.on_diagnostics(array(node, "deactivated", values={ls.COUNT_PREFIX + "/a": 10, ls.COUNT_PREFIX + "/b": 1}))
    assert not mon.drained()                  # the plant's final status is missing
    mon.on_diagnostics(array("plant", "deactivated", values={ls.COUNT_PREFIX + "/a": 5}))
    assert mon.published_totals() == {"/a": 35, "/b": 3}
    mon.on_diagnostics(recorder_counts({"/a": 35, "/b": 2}))
    assert not mon.drained() and mon.watch.recorder_statuses == 1
    mon.on_diagnostics(recorder_counts({"/a": 35, "/b": 3}))
    assert mon.drained() and mon.watch.recorded_live == {"/a": 35, "/b": 3}


def test_error_status_is_the_fault_as_found():
    mon = monitor()
    mon.on_diagnostics(array("plant", "running", values={ls.KEY_STEP: 119}))
    mon.on_diagnostics(array("pmac", "following error 2.1 mm", level=DiagnosticStatus.ERROR, stamp_ns=120 * DT_NS))
    mon.on_diagnostics(array("dsp", "later error", level=DiagnosticStatus.ERROR, stamp_ns=121 * DT_NS))
    with pytest.raises(FaultStop) as info:
        mon.check_errors()
    f = info.value.fault
    assert f is mon.fault and (f.kind, f.node, f.stalled_node) == ("error", "pmac", None)
    assert f.message == "node pmac reported an ERROR at sim time 0.120 s: following error 2.1 mm"
    assert f.sim_time_s == pytest.approx(0.119) and 0 <= f.wall_s < 60
    assert list(f.as_dict()) == FAULT_KEYS and f.as_dict()["message"] == f.message


def test_plant_command_timeout_names_the_stalled_node_from_the_fault_key_not_the_text():
    k = 150
    # planner's setpoints and pmac's commands reached the recorder for step k, dsp's did not
    counts = {ls.TOPIC_SLIDER_REFERENCE: 201, ls.TOPIC_FORCE_SETPOINT: 201, ls.TOPIC_PMAC_COMMAND: k + 1,
              ls.TOPIC_DSP_COMMAND: k}
    text = f"command timeout: no dsp command for step {k} within 5.0 s"
    mon = monitor(recorder_answer=counts)
    mon.on_diagnostics(array("plant", text, level=DiagnosticStatus.ERROR, stamp_ns=k * DT_NS,
                             values={ls.KEY_STEP: k, ls.KEY_FAULT: ls.FAULT_COMMAND_TIMEOUT}))
    with pytest.raises(FaultStop):
        mon.check_errors()
    f = mon.fault
    assert (f.kind, f.node, f.stalled_node) == ("error", "plant", "dsp")
    assert f.message.startswith(f"node plant reported an ERROR at sim time 0.150 s: {text}; node dsp stalled: ")
    assert f.as_dict()["stalled_node"] == "dsp" and list(f.as_dict()) == FAULT_KEYS + ["stalled_node"]
    # the same words without the key: an ERROR like any other, nobody is searched for
    mon = monitor(recorder_answer=counts)
    mon.on_diagnostics(array("plant", text, level=DiagnosticStatus.ERROR, stamp_ns=k * DT_NS))
    with pytest.raises(FaultStop):
        mon.check_errors()
    assert mon.fault.stalled_node is None and mon.watch.recorder_statuses == 0


@pytest.mark.parametrize("expected, counts", [
    ("planner", {ls.TOPIC_SLIDER_REFERENCE: 120, ls.TOPIC_FORCE_SETPOINT: 200, ls.TOPIC_PMAC_COMMAND: 120,
                 ls.TOPIC_DSP_COMMAND: 120}),
    ("pmac", {ls.TOPIC_SLIDER_REFERENCE: 201, ls.TOPIC_FORCE_SETPOINT: 201, ls.TOPIC_PMAC_COMMAND: 150,
              ls.TOPIC_DSP_COMMAND: 151}),
    ("dsp", {ls.TOPIC_SLIDER_REFERENCE: 201, ls.TOPIC_FORCE_SETPOINT: 201, ls.TOPIC_PMAC_COMMAND: 151,
             ls.TOPIC_DSP_COMMAND: 150}),
    ("plant", {ls.TOPIC_SLIDER_REFERENCE: 201, ls.TOPIC_FORCE_SETPOINT: 201, ls.TOPIC_PMAC_COMMAND: 151,
               ls.TOPIC_DSP_COMMAND: 151}),
])
def test_who_stalled_follows_the_chain_of_topics(expected, counts):
    """The plant waits at step k = 150: the first node along planner -> pmac/dsp whose
    output for step k the recorder has not seen; with both commands recorded, the plant."""
    node, why = monitor(recorder_answer=counts).who_stalled(150 * DT_NS)
    assert node == expected and expected in why and "150" in why


def test_who_stalled_without_a_recorder_status_names_nobody():
    t0 = time.monotonic()
    assert monitor().who_stalled(150 * DT_NS, timeout_s=0.05) == (None, "")
    assert time.monotonic() - t0 >= 0.05


def test_silent_clock_is_a_timeout_fault_naming_the_stalled_node():
    counts = {ls.TOPIC_SLIDER_REFERENCE: 90, ls.TOPIC_FORCE_SETPOINT: 90, ls.TOPIC_PMAC_COMMAND: 90,
              ls.TOPIC_DSP_COMMAND: 90}
    mon = monitor(recorder_answer=counts)
    mon.on_diagnostics(array("plant", "running", values={ls.KEY_STEP: 100}))
    wall = mon.watch.clock_wall
    mon.check_stall(wall + 5.5, 5.5)                    # not longer than the bound: nothing
    assert mon.fault is None
    with pytest.raises(FaultStop) as info:
        mon.check_stall(wall + 5.6, 5.5)
    f = info.value.fault
    assert (f.kind, f.node, f.stalled_node) == ("timeout", "planner", None)
    assert f.message.startswith("no progress of the plant for 5.5 s wall (stuck at sim time 0.100 s); node planner "
                                "stalled: ")
    # before the first step nobody is searched for
    mon = monitor(recorder_answer=counts)
    mon.watch.clock_wall = 0.0
    with pytest.raises(FaultStop):
        mon.check_stall(10.0, 5.5)
    assert mon.fault.node is None and mon.fault.message == "no progress of the plant for 5.5 s wall (stuck at sim time " \
                                                           "0.000 s)"


def test_child_exit_is_a_died_fault_with_the_reason_from_its_log(tmp_path):
    mon = GraphMonitor(NODES, TOKEN, DT_NS, 1000)       # not listening yet: no sim time to wait for
    mon.attach({}, lambda: None)
    log = tmp_path / "dsp.log"
    log.write_text("starting\nTraceback (most recent call last):\nOSError: [Errno 28] No space left on device\n")
    mon.children["dsp"] = SimpleNamespace(log_path=log)
    mon.on_diagnostics(array("plant", "running", values={ls.KEY_STEP: 250}))
    f = mon.child_died([ChildExit("dsp", 1, 2.5), ChildExit("pmac", -15, 2.6)], also="both named")
    assert (f.kind, f.node) == ("died", "dsp") and f is mon.fault
    assert f.message == ("node dsp died (exit code 1) 2.50 s after it started, at sim time 0.250 s "
                         "(OSError: [Errno 28] No space left on device); also: both named")
    # the first fault stays the run's fault
    assert mon.child_died([ChildExit("plant", -9, 3.0)]) is f


def listening_monitor(deliveries):
    """A monitor whose executor, at each spin, hands it the next of ``deliveries``: a
    DiagnosticArray, or an int = a /clock tick [ns] for the subscriptions made since."""
    from rosgraph_msgs.msg import Clock
    mon = GraphMonitor(NODES, TOKEN, DT_NS, 1000)
    me = SimpleNamespace(proc=SimpleNamespace(pid=os.getpid(), poll=lambda: None), log_path=None)
    mon.attach({n: me for n in NODES}, lambda: None)
    clock_callbacks = []
    todo = list(deliveries)

    def create_subscription(msg_type, topic, callback, qos):
        if topic == ls.TOPIC_CLOCK:
            clock_callbacks.append(callback)

    def spin_once(timeout_sec):
        if not todo:
            return
        item = todo.pop(0)
        if isinstance(item, int):
            msg = Clock()
            msg.clock.sec, msg.clock.nanosec = divmod(item, 1_000_000_000)
            for cb in clock_callbacks:
                cb(msg)
        else:
            mon.on_diagnostics(item)

    mon.subscribe(SimpleNamespace(node=SimpleNamespace(create_subscription=create_subscription),
                                  executor=SimpleNamespace(spin_once=spin_once)))
    return mon, todo


def test_after_a_death_the_sim_time_is_the_plants_next_tick():
    mon, todo = listening_monitor([array("plant", "running", values={ls.KEY_STEP: 300}), 345 * DT_NS])
    mon.on_diagnostics(array("plant", "running", values={ls.KEY_STEP: 250}))
    f = mon.child_died([ChildExit("pmac", -9, 1.0)])
    assert not todo and mon.watch.clock_ns == 345 * DT_NS
    assert f.sim_time_s == pytest.approx(0.345) and "at sim time 0.345 s" in f.message


def test_after_a_death_a_plant_standing_still_ends_the_wait_at_its_step():
    still = [array("plant", "running", values={ls.KEY_STEP: 300})] * 2
    mon, todo = listening_monitor(still + [999 * DT_NS])
    t0 = time.monotonic()
    mon.await_fresh_sim_time(timeout_s=30.0)
    assert time.monotonic() - t0 < 30.0 and todo == [999 * DT_NS]      # the tick after it never taken
    assert mon.watch.clock_ns == 300 * DT_NS


def test_last_error_line_only_for_an_exception(tmp_path):
    log = tmp_path / "x.log"
    log.write_text("line\nKeyboardInterrupt\n")
    assert last_error_line(log) == "KeyboardInterrupt"
    log.write_text("ValueError: bad\nall is well\n")
    assert last_error_line(log) == ""
    assert last_error_line(tmp_path / "missing.log") == "" and last_error_line(None) == ""
    assert process_state(os.getpid()) in ("R", "S") and process_state(2 ** 22 + 12345) == ""


def test_fault_record_later_time_and_followups_are_built_not_edited():
    died = Fault("died", "dsp", "node dsp died (exit code -9) 1.00 s after it started, ", wall_s=1.2,
                 sim_time_s=0.25, names_sim_time=True, why=" (Killed)")
    assert died.message == "node dsp died (exit code -9) 1.00 s after it started, at sim time 0.250 s (Killed)"
    later = died.measured_until(0.2614)
    assert later.sim_time_s == 0.2614 and later.message.endswith("at sim time 0.261 s (Killed)")
    assert died.measured_until(0.2) is died and died.sim_time_s == 0.25          # the record unchanged
    err = Fault("error", "pmac", "node pmac reported an ERROR at sim time 0.120 s: x", wall_s=1.0, sim_time_s=0.1)
    assert err.measured_until(0.3).message == err.message                      # its time is the status's own
    both = later.followed_by("; then the disk is full").followed_by(" (summary.json not written either: e)")
    assert both.message == later.message + "; then the disk is full (summary.json not written either: e)"
    assert both.as_dict() == {"kind": "died", "node": "dsp", "message": both.message, "wall_s": 1.2,
                              "sim_time_s": 0.2614}


def test_set_fault_keeps_the_first():
    mon = monitor()
    first = mon.fault_now("signal", None, "stopped by SIGINT ", names_sim_time=True)
    assert mon.set_fault(first) is first
    assert mon.set_fault(mon.fault_now("counts", None, "x")) is first and mon.fault is first
    assert first.message == "stopped by SIGINT at sim time 0.000 s"


def test_progress_figures():
    assert progress_figures(0.5, 2.0) == (0.5, 2.0, 0.25)
    assert progress_figures(0.5, 0.0) == (0.5, 0.0, 0.0)
    assert progress_postfix(1.234, 4.0) == "wall 4.0 s, RTF 0.31"
