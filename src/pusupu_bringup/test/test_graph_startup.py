"""graph_startup without processes: the lifecycle order against a fake supervisor and a
fake ROS graph, the connection waits and the children's specs (the nodes' parameters
and a run cut at duration_s: test_graph_params.py)."""
import sys
import time
from types import SimpleNamespace

import pytest

from pusupu_bringup import graph_startup as gs
from pusupu_common import lockstep as ls
from pusupu_common.node_base import RUN_TOKEN_ENV

CFG = dict(startup_timeout_s=7.0, connect_timeout_s=3.0, settle_s=0.4, transition_timeout_s=9.0, drain_timeout_s=2.0)


class FakeGraph:
    """count_publishers & co. over ``topics``: topic -> (publisher nodes, subscriber nodes)."""

    def __init__(self, topics):
        self.topics = topics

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
    topics[ls.TOPIC_DIAGNOSTICS] = (gs.MODEL_NODES + ("recorder",), ("recorder",))
    topics[ls.TOPIC_RECORD] = (ls.RECORD_PUBLISHERS, ("recorder",))
    return topics


class FakeSupervisor:
    def __init__(self, log, died_after=None):
        self.log, self.died_after, self.checks = log, died_after, 0

    def wait_for_nodes(self, timeout_s):
        self.log.append(("wait_for_nodes", timeout_s))

    def transition_all(self, transition, names, timeout_s):
        assert timeout_s == CFG["transition_timeout_s"]
        self.log.append((transition, tuple(names)))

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
        ("configure", gs.MODEL_NODES), ("check_errors",),
        ("activate", ("pmac", "dsp", "planner")), ("activate", ("plant",)),
        ("deactivate", ("plant",)), ("deactivate", ("pmac",)), ("deactivate", ("dsp",)),
        ("deactivate", ("planner",)), ("deactivate", ("recorder",)),
    ]
    # settle_s after the /diagnostics connections, before the model nodes configure,
    # and after the last record publisher, before the controllers activate
    i_conf, i_act = log.index(("configure", gs.MODEL_NODES)), log.index(("activate", ("pmac", "dsp", "planner")))
    assert log[i_conf - 1] == ("spin", CFG["settle_s"])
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
