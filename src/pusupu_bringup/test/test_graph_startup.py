"""graph_startup without processes: the lifecycle order against a fake supervisor and a
fake ROS graph, the connection waits and the children's specs (the nodes' parameters
and a run cut at duration_s: test_graph_params.py)."""
import os
import sys
import time
from types import SimpleNamespace

import pytest

from pusupu_bringup import graph_startup as gs
from pusupu_ros import lockstep as ls
from pusupu_ros.node_base import RUN_TOKEN_ENV

ORCHESTRATOR = "pusupu_orchestrator"
CFG = dict(startup_timeout_s=7.0, connect_timeout_s=3.0, settle_s=0.4, transition_timeout_s=9.0, drain_timeout_s=2.0)


class FakeGraph:
    """count_publishers & co. over ``topics``: topic -> (publisher nodes, subscriber nodes)."""

    def __init__(self, topics):
        self.topics = topics

    def get_name(self):
        return ORCHESTRATOR

    def _info(self, names):
        return [SimpleNamespace(node_name=n) for n in names]

    def get_publishers_info_by_topic(self, topic):
        return self._info(self.topics.get(topic, ((), ()))[0])

    def get_subscriptions_info_by_topic(self, topic):
        return self._info(self.topics.get(topic, ((), ()))[1])

    def count_publishers(self, topic):
        return len(self.topics.get(topic, ((), ()))[0])

    def count_subscribers(self, topic):
        return len(self.topics.get(topic, ((), ()))[1])


def whole_graph():
    """Every pair the orchestrator waits for, as a running graph has them."""
    topics = {t: ((pub,), tuple(subs)) for t, (pub, subs) in ls.GRAPH.items()}
    topics[ls.TOPIC_DIAGNOSTICS] = (gs.MODEL_NODES + ("recorder",), ("recorder", ORCHESTRATOR))
    topics[ls.TOPIC_RECORD] = (ls.RECORD_PUBLISHERS, ("recorder",))
    return topics


class FakeSupervisor:
    def __init__(self, log, died_after=None):
        self.log, self.died_after, self.checks = log, died_after, 0

    def wait_for_nodes(self, timeout_s):
        self.log.append(("wait_for_nodes", timeout_s))

    def transition_all(self, transition, names, timeout_s, at_once=False):
        assert timeout_s == CFG["transition_timeout_s"]
        self.log.append((transition, tuple(names)) + (("at once",) if at_once else ()))

    def raise_if_died(self):
        self.checks += 1
        if self.died_after is not None and self.checks > self.died_after:
            raise RuntimeError("a child died")


def sequence(log, graph=None, cfg=CFG, sup=None):
    spins = []

    def spin(seconds):
        spins.append(seconds)
        log.append(("spin", seconds))

    seq = gs.LifecycleSequence(sup or FakeSupervisor(log), FakeGraph(graph or whole_graph()), spin, dict(cfg))
    return seq, spins


def test_lifecycle_order_recorder_first_plant_last_then_down_in_reverse():
    log = []
    seq, _ = sequence(log)
    drained = iter([False, False, True])
    seq.wait_for_nodes()
    seq.bring_up(lambda: log.append(("check_errors",)))
    seq.activate_plant()
    seq.deactivate_all(lambda: next(drained))
    steps = [e for e in log if e[0] != "spin"]
    assert steps == [
        ("wait_for_nodes", CFG["startup_timeout_s"]),
        ("configure", ("recorder",)), ("activate", ("recorder",)),
        ("configure", gs.MODEL_NODES, "at once"), ("check_errors",),
        ("activate", ("pmac", "dsp", "planner")), ("activate", ("plant",)),
        ("deactivate", ("plant",)), ("deactivate", ("pmac",)), ("deactivate", ("dsp",)),
        ("deactivate", ("planner",)), ("deactivate", ("recorder",)),
    ]
    # no settle before the model nodes configure (/diagnostics is transient-local for the
    # recorder and the orchestrator); settle_s after the last record publisher, before
    # the controllers activate (the lockstep topics are volatile)
    i_conf, i_act = log.index(("configure", gs.MODEL_NODES, "at once")), log.index(("activate", ("pmac", "dsp", "planner")))
    assert ("spin", CFG["settle_s"]) not in log[:i_conf]
    assert log[i_act - 1] == ("spin", CFG["settle_s"])
    # the recorder is stopped only after drained() said so: two waits of 0.1 s first
    i_rec = log.index(("deactivate", ("recorder",)))
    assert log[i_rec - 2:i_rec] == [("spin", 0.1), ("spin", 0.1)]


def test_recorder_stopped_after_the_drain_timeout_when_counts_never_arrive():
    log = []
    seq, spins = sequence(log, cfg=dict(CFG, drain_timeout_s=0.05))
    t0 = time.monotonic()
    seq.deactivate_all(lambda: False)
    assert time.monotonic() - t0 >= 0.05
    assert log[-1] == ("deactivate", ("recorder",)) and spins and set(spins) == {0.1}


def test_missing_connections_name_what_is_not_there():
    graph = whole_graph()
    graph[ls.TOPIC_JOINT_STATES] = ((), ("pmac",))          # no publisher, one reader of several
    want = ls.GRAPH[ls.TOPIC_JOINT_STATES]
    missing = gs.missing_connections(FakeGraph(graph), {ls.TOPIC_JOINT_STATES: want})
    assert f"{ls.TOPIC_JOINT_STATES} publisher {want[0]}" in missing
    for s in want[1]:
        assert (f"{ls.TOPIC_JOINT_STATES} subscriber {s}" in missing) == (s != "pmac")
    assert gs.missing_connections(FakeGraph(whole_graph()), ls.GRAPH) == []


def test_wait_connected_times_out_naming_the_missing_pair_and_checks_the_children():
    graph = whole_graph()
    del graph[ls.TOPIC_RECORD]
    log = []
    sup = FakeSupervisor(log)
    seq, spins = sequence(log, graph, cfg=dict(CFG, connect_timeout_s=0.05), sup=sup)
    with pytest.raises(TimeoutError, match=f"graph not connected after 0.05 s: {ls.TOPIC_RECORD} publisher plant"):
        seq.connect_graph()
    sup.checks, spins[:] = 0, []
    with pytest.raises(TimeoutError):
        seq.wait_connected({ls.TOPIC_RECORD: ("plant", ("recorder",))})
    assert sup.checks == len(spins) + 1 and set(spins) == {0.05}       # the children checked at every look
    # a child that died while waiting ends the wait at once
    sup = FakeSupervisor([], died_after=0)
    seq, _ = sequence([], graph, sup=sup)
    with pytest.raises(RuntimeError, match="a child died"):
        seq.connect_graph()


def test_child_specs_in_start_order(tmp_path):
    specs = gs.child_specs(tmp_path / "params.yaml", "abc123")
    assert [s.name for s in specs] == list(gs.NODES)
    for s in specs:
        assert s.argv[:3] == [sys.executable, "-m", gs.MODULES[s.name]]
        assert str(tmp_path / "params.yaml") in s.argv and s.env == {RUN_TOKEN_ENV: "abc123"}
    # pusupu run --lock-parameters: every node is told to refuse run-time changes
    from pusupu_ros.node_base import LOCK_PARAMETERS_ENV
    locked = gs.child_specs(tmp_path / "params.yaml", "abc123", lock_parameters=True)
    assert [s.env for s in locked] == [{RUN_TOKEN_ENV: "abc123", LOCK_PARAMETERS_ENV: "1"}] * len(gs.NODES)
    assert gs.graph_defaults()["lock_parameters"] is False


def test_model_nodes_configure_once_the_orchestrator_reads_their_statuses_too():
    """No settle time before the configure: instead, the orchestrator's own transient-local
    /diagnostics reader must be there beside the recorder's."""
    graph = whole_graph()
    graph[ls.TOPIC_DIAGNOSTICS] = (gs.MODEL_NODES + ("recorder",), ("recorder",))
    log = []
    seq, _ = sequence(log, graph, cfg=dict(CFG, connect_timeout_s=0.05))
    with pytest.raises(TimeoutError, match=f"{ls.TOPIC_DIAGNOSTICS} subscriber {ORCHESTRATOR}"):
        seq.configure_model_nodes(lambda: None)
    assert not [e for e in log if e[0] == "configure"]


class FakeClock:
    def __init__(self, t):
        self.t = t

    def __call__(self):
        return self.t


def test_startup_phases_are_printed_as_they_end_and_kept_for_the_summary():
    import io
    clock, out = FakeClock(10.0), io.StringIO()
    phases = gs.StartupPhases(out=out, t0=8.0, clock=clock)
    clock.t = 10.25
    assert phases.done("checked", "scenario x checked") == pytest.approx(2.25)
    assert out.getvalue() == "pusupu run: scenario x checked (2.2 s)\n"    # printed at once
    log = []
    seq, _ = sequence(log)
    seq.phases = phases
    seq.wait_for_nodes()
    clock.t = 11.0
    seq.bring_up(lambda: None)
    clock.t = 12.5
    seq.activate_plant()
    d = phases.as_dict()
    assert list(d) == ["checked", "nodes_ready", "recorder_active", "configured", "connected", "activated", "total_s"]
    assert d["checked"] == {"took_s": 2.25, "end_s": 2.25} and d["recorder_active"] == {"took_s": 0.75, "end_s": 3.0}
    assert d["activated"] == {"took_s": 1.5, "end_s": 4.5} and d["total_s"] == 4.5
    lines = out.getvalue().splitlines()
    assert lines[1:] == ["pusupu run: 5 nodes in the graph, their lifecycle services ready (0.0 s)",
                         "pusupu run: recorder active (0.8 s)", "pusupu run: configured planner, pmac, dsp, plant (0.0 s)",
                         "pusupu run: graph connected (0.0 s)",
                         "pusupu run: activated pmac, dsp, planner and the plant: running (1.5 s)"]
    with pytest.raises(ValueError, match="unknown start-up phase"):
        phases.done("warp", "x")
    quiet = gs.StartupPhases(out=None, t0=0.0, clock=FakeClock(1.0))
    quiet.done("checked", "x")
    assert quiet.as_dict()["checked"]["took_s"] == 1.0


@pytest.mark.slow
def test_process_start_is_when_the_process_started():
    """process_start_monotonic in a child: after the parent started it, and at least the
    child's own 1 s sleep before the time the child printed (monotonic is one clock for
    every process; /proc's start time has the kernel's tick, 10 ms at most, allowed)."""
    import subprocess
    code = ("import time; time.sleep(1.0); from pusupu_bringup.graph_startup import process_start_monotonic; "
            "print(process_start_monotonic(), time.monotonic())")
    before = time.monotonic()
    start, now = map(float, subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                                           check=True, timeout=120).stdout.split())
    tick = 1.0 / os.sysconf("SC_CLK_TCK")
    assert before - tick <= start <= now - 1.0
