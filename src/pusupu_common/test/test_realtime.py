"""TickTiming: in real time, lateness against each tick's own deadline and the accumulated
lag are reported apart (a late start of one tick is lag, not lateness of every later
tick); in lockstep, each step's round trip and nothing of real time's."""

import numpy as np
import pytest

from pusupu_common import realtime
from pusupu_common.contract import TIMING_KEYS_LOCKSTEP, TIMING_KEYS_REALTIME
from pusupu_common.realtime import TickTiming


def test_lateness_is_per_tick_and_lag_is_separate():
    dt = 1e-3
    t = TickTiming(dt, 0.8, realtime=True)
    t.start(0.0)
    # tick 0 starts on time, answered 0.3 ms in: 0.5 ms early against its 0.8 ms deadline
    t.published(0, 0.0)
    t.answered(0, 0.3e-3)
    # tick 1 starts 2 ms late (lag), answered 0.3 ms after its own start: early again
    t.tick(1, 2e-3)
    t.published(1, 3e-3)
    t.answered(1, 3.3e-3)
    # tick 2 on its schedule again; its pmac command is late and arrives 0.1 ms after the deadline
    t.tick(2, 0.0)
    t.published(2, 2e-3)
    t.late_tick()
    t.late("pmac", 1)
    t.arrived_late("pmac", 2, 2.9e-3)
    s = t.summary()
    assert tuple(s) == TIMING_KEYS_REALTIME
    assert s["ticks"] == 3 and s["late_ticks"] == 1 and s["late_pmac"] == 1 and s["late_dsp"] == 0
    assert s["max_consecutive_late"] == 1
    assert float(s["lateness_median_us"]) == pytest.approx(-500.0)   # ticks 0 and 1 alike: the lag is not in it
    assert float(s["lateness_max_us"]) == pytest.approx(100.0)
    assert float(s["lag_s"]) == 0.0 and float(s["lag_max_s"]) == pytest.approx(2e-3)
    assert "arrived 100 us after its deadline" in t.late_text("pmac") and t.late_text("dsp") == ""


def test_lockstep_reports_each_steps_round_trip_and_nothing_of_real_time():
    """Lockstep has no deadline and no schedule (the plant waits for every step): its
    summary is the steps and the round trip from each measurement out to both commands
    in, never a lateness, late tick or lag (a 0.1-0.3 ms round trip read as "lateness
    -700 us" and a slow run as "lag -164 s")."""
    t = TickTiming(1e-3, 0.8)
    t.start(10.0)
    waits_s = [0.1e-3, 0.3e-3, 0.2e-3, 0.2e-3, 40e-3]          # the last one: a slow step
    for k, w in enumerate(waits_s):
        t.published(k, 10.0 + k * 0.5e-3)      # twice as fast as real time
        t.answered(k, 10.0 + k * 0.5e-3 + w)
    s = t.summary()
    assert tuple(s) == TIMING_KEYS_LOCKSTEP
    assert s["ticks"] == 5
    assert float(s["round_trip_median_us"]) == pytest.approx(200.0)
    assert float(s["round_trip_p99_us"]) == pytest.approx(np.quantile(np.array(waits_s) * 1e6, 0.99), abs=1e-6)
    assert float(s["round_trip_max_us"]) == pytest.approx(40_000.0)
    assert not {"late_ticks", "lateness_max_us", "lag_s", "lag_max_s"} & set(s)


def test_restart_rebases_the_first_deadline():
    t = TickTiming(1e-3, 0.8, realtime=True)
    t.start(0.0)
    t.published(0, 0.0)          # the start-up wait (first DDS messages) is not lateness
    t.restart(0, 5.0)
    t.answered(0, 5.0 + 0.8e-3)
    assert float(t.summary()["lateness_max_us"]) == pytest.approx(0.0, abs=1e-6)


def test_apply_priority_reports_what_the_process_runs_under(monkeypatch):
    import os

    from pusupu_common import realtime
    assert realtime.apply_priority(0) == ("normal", None)       # nothing asked: nothing changed

    def refuse(tid, policy, param):
        raise PermissionError(1, "Operation not permitted")
    monkeypatch.setattr(os, "sched_setscheduler", refuse)
    scheduling, warning = realtime.apply_priority(50)
    assert scheduling == "normal (SCHED_FIFO 50 refused)"
    assert "SCHED_FIFO priority 50 refused" in warning and "normal priority" in warning
    asked = []
    monkeypatch.setattr(os, "sched_setscheduler", lambda tid, policy, param: asked.append((policy, param.sched_priority)))
    assert realtime.apply_priority(40) == ("SCHED_FIFO 40", None)
    assert asked and set(asked) == {(os.SCHED_FIFO, 40)}          # every thread of the process


def test_histogram_quantiles_are_numpys_on_the_microsecond():
    """Dense random lateness with far outliers (the start-up of new DDS writers, a
    stall): every quantile equals numpy's (linear) on the values rounded to the
    microsecond; the maximum is the exact one."""
    import numpy as np

    from pusupu_common.realtime import LatenessHistogram
    rng = np.random.default_rng(7)
    for n in (1, 2, 3, 10, 101, 5000):
        us = rng.normal(-300.0, 120.0, n)
        us[rng.random(n) < 0.03] = rng.uniform(20_001.0, 400_000.0)
        us[rng.random(n) < 0.01] = -1_500.4
        h = LatenessHistogram()
        for v in us:
            h.add(v * 1e-6)
        ref = np.round(us)
        qs = (0.0, 0.01, 0.5, 0.9, 0.99, 0.999, 1.0)
        for q, got in zip(qs, h.quantiles_us(*qs)):
            assert got == pytest.approx(np.quantile(ref, q), abs=1e-6), (n, q)
        assert h.count == n and h.max_us == pytest.approx(us.max())


def test_histogram_of_nothing_is_nan():
    import math

    from pusupu_common.realtime import LatenessHistogram
    assert all(math.isnan(v) for v in LatenessHistogram().quantiles_us(0.5, 0.99))
    for realtime, prefix in ((True, "lateness"), (False, "round_trip")):
        t = TickTiming(1e-3, 0.8, realtime=realtime)
        t.start(0.0)
        s = t.summary()
        assert s[f"{prefix}_median_us"] == s[f"{prefix}_p99_us"] == s[f"{prefix}_max_us"] == "nan"


def test_freeze_heap_moves_the_survivors_out_of_the_collections():
    import gc

    from pusupu_common.realtime import freeze_heap
    kept = [[i] for i in range(1000)]            # tracked objects that survive
    gc.unfreeze()
    try:
        assert gc.get_freeze_count() == 0
        frozen = freeze_heap()
        assert frozen == gc.get_freeze_count() >= len(kept)
    finally:
        gc.unfreeze()


def test_lockstep_gate_paces_pauses_and_steps():
    dt = 0.001
    free = realtime.LockstepGate(dt)                       # no --rate: never held
    assert free.release_at(0) == -float("inf") and not free.released()
    g = realtime.LockstepGate(dt, rate=0.5)                # half real time: a step per 2 ms
    g.start(0, 100.0)
    assert [g.release_at(k) for k in (0, 1, 9)] == pytest.approx([100.002, 100.004, 100.020])
    g.pause()
    assert g.release_at(3) is None                         # held, whatever the time
    assert g.grant(2, 3, 200.0)                            # two steps, paced from now
    assert g.release_at(3) == pytest.approx(200.002)
    assert not g.released()                                # step 3: one left
    assert g.release_at(4) == pytest.approx(200.004)
    assert g.released()                                    # step 4: the last one, held again
    assert g.release_at(5) is None
    g.resume(5, 300.0)                                     # the pace re-based: no rush after the pause
    assert g.release_at(5) == pytest.approx(300.002) and not g.released()
    assert not g.grant(10, 6, 301.0)                       # step only while paused
