"""Tick timing of the plant's servo loop, and the chain's scheduling and heap (no ROS imports).

:class:`TickTiming` keeps, per step k, the deadline of its commands (D_k = the wall
time measurement k went out + ``deadline_fraction`` periods) and when they were in, and
reports two things that must not be mixed (docs/design.md §3.6):

* lateness: per tick, the arrival of the later of its two commands minus that tick's
  own deadline [us] (negative: early; median, p99, max), and the late ticks (a command
  not in by its deadline: the plant held the previous one), per role;
* lag: how far the tick starts are behind their absolute schedule T_k = T_0 + k dt
  (a loop that cannot keep up accumulates it).

Those are real time's keys (``lockstep.TIMING_KEYS_REALTIME``). In lockstep nothing is
ever late (the plant waits for every step's commands) and there is no schedule, so
deadlines, lateness and lag mean nothing there; its keys
(``lockstep.TIMING_KEYS_LOCKSTEP``) are the steps and the round trip of each: from
measurement k going out to both commands of step k in (median, p99, max), what the
chain costs per step and so what bounds the lockstep speed (docs/design.md §3.6).

A status is sent every 0.25 s for the whole run, so a summary must not cost more
as the run grows: the lateness is kept as counts per whole microsecond
(:class:`LatenessHistogram`); its median and p99 are those of the lateness rounded to
the microsecond, its maximum is exact.
"""

from __future__ import annotations

import gc
import os

import numpy as np


class LatenessHistogram:
    """Lateness values [s] counted per whole microsecond (a dict: microsecond -> count).
    Adding is O(1); a quantile sorts the distinct microseconds seen, a few hundred in a
    healthy run, however many ticks there were (a sorted array of every value cost the
    plant a growing share of its CPU on long runs, and each status a longer pause: 4.3
    ms at 60 000 ticks, bench/bench_tick_timing.py). The maximum is exact."""

    def __init__(self):
        self._count_at: dict[int, int] = {}
        self.count = 0
        self.max_us = -float("inf")

    def add(self, lateness_s: float) -> None:
        us = lateness_s * 1e6
        self.count += 1
        if us > self.max_us:
            self.max_us = us
        i = round(us)
        self._count_at[i] = self._count_at.get(i, 0) + 1

    def quantiles_us(self, *qs: float) -> list[float]:
        """The quantiles ``qs`` (0-1) of the values rounded to the microsecond, with numpy's
        default (linear) interpolation between the values of rank around ``q (count - 1)``;
        one sort for all of them."""
        if not self.count:
            return [float("nan")] * len(qs)
        keys = sorted(self._count_at)
        us = np.array(keys, dtype=float)
        cum = np.cumsum([self._count_at[k] for k in keys])
        out = []
        for q in qs:
            h = q * (self.count - 1)
            lo = int(np.floor(h))
            a, b = us[np.searchsorted(cum, [lo, min(lo + 1, self.count - 1)], side="right")]
            out.append(float(a + (h - lo) * (b - a)))
        return out


class TickTiming:
    """The plant's tick timing; ``realtime``: the servo loop's keys, else lockstep's (the
    module docstring)."""

    def __init__(self, dt_s: float, deadline_fraction: float, realtime: bool = False):
        # lockstep: a step's "deadline" is the moment its measurement went out, so what is
        # recorded per step is the round trip to its commands
        self.dt_s, self.frac = float(dt_s), float(deadline_fraction) if realtime else 0.0
        self.t0 = None
        self._deadline: list[float] = []         # per step
        self._lateness = LatenessHistogram()      # per answered or late-arrived tick
        self.late_ticks = 0
        self.late_by_role = {"pmac": 0, "dsp": 0}
        self.max_consecutive = 0
        self._last_late_s = {"pmac": None, "dsp": None}
        self._lag_s = 0.0
        self._lag_max_s = 0.0
        self._realtime = bool(realtime)

    def start(self, t0: float) -> None:
        self.t0 = t0

    def restart(self, step: int, start: float) -> None:
        """Real time: the schedule starts with tick ``step`` at ``start`` (its deadline is
        re-based; the start-up wait before it is not a tick's lateness)."""
        self.t0 = start
        del self._deadline[step:]
        self._deadline.append(start + self.frac * self.dt_s)

    def published(self, step: int, start: float) -> None:
        """Measurement ``step`` went out; its tick started at ``start`` (monotonic [s])."""
        if step == len(self._deadline):
            self._deadline.append(start + self.frac * self.dt_s)

    def answered(self, step: int, t: float) -> None:
        """Both commands of ``step`` were in at ``t``."""
        self._lateness.add(t - self._deadline[step])

    def late(self, role: str, consecutive: int) -> None:
        self.late_by_role[role] += 1
        self.max_consecutive = max(self.max_consecutive, consecutive)

    def late_tick(self) -> None:
        self.late_ticks += 1

    def arrived_late(self, role: str, step: int, t: float) -> None:
        """A command for an earlier tick came in at ``t`` (after that tick held the last one)."""
        late = t - self._deadline[step]
        self._last_late_s[role] = late
        self._lateness.add(late)

    def late_text(self, role: str) -> str:
        v = self._last_late_s[role]
        return "" if v is None else f"; its last late command arrived {v * 1e6:.0f} us after its deadline"

    def tick(self, step: int, lag_s: float) -> None:
        """Real time: tick ``step`` started ``lag_s`` after its planned start."""
        self._lag_s = lag_s
        self._lag_max_s = max(self._lag_max_s, lag_s)

    def summary(self) -> dict:
        """The timing keys of the mode (``lockstep.timing_keys``), as status texts; a
        figure not measured yet is ``"nan"``."""
        lat = self._lateness
        n = len(self._deadline)
        r = (lambda v: f"{v:.1f}")
        median, p99 = lat.quantiles_us(0.5, 0.99)
        spread = (r(median), r(p99), r(lat.max_us)) if lat.count else ("nan",) * 3
        if not self._realtime:
            return {"ticks": n, **dict(zip(("round_trip_median_us", "round_trip_p99_us", "round_trip_max_us"),
                                           spread))}
        return {"ticks": n, "late_ticks": self.late_ticks, "late_pmac": self.late_by_role["pmac"],
                "late_dsp": self.late_by_role["dsp"], "max_consecutive_late": self.max_consecutive,
                **dict(zip(("lateness_median_us", "lateness_p99_us", "lateness_max_us"), spread)),
                "lag_s": f"{self._lag_s:.6f}", "lag_max_s": f"{self._lag_max_s:.6f}"}


class LockstepGate:
    """When the lockstep plant may integrate its next step (docs/design.md §3.2): paced at
    most ``rate`` x real time (``pusupu run --rate``; 0: as fast as the chain runs) and held
    while paused, except for the steps a ``step`` grants. Wall times are monotonic [s].

    The pace is an absolute schedule, re-based at :meth:`start` and at every resume: step
    k (integrated from t_k to t_k+1) is released no earlier than ``T_0 + (k + 1 - k_0) dt /
    rate``, so a slow step is made up by the next ones but a pause is not."""

    def __init__(self, dt_s: float, rate: float = 0.0):
        self.dt_s, self.rate = float(dt_s), float(rate)
        self.paused = False
        self.budget = 0                   # steps still granted while paused
        self._base = (0, 0.0)             # (step k_0, wall T_0) of the pace

    def start(self, step: int, now: float) -> None:
        self._base = (step, now)

    def pause(self) -> None:
        self.paused, self.budget = True, 0

    def resume(self, step: int, now: float) -> None:
        self.paused, self.budget = False, 0
        self.start(step, now)

    def grant(self, steps: int, step: int, now: float) -> bool:
        """Paused: ``steps`` more steps go (paced from ``now``); False when not paused."""
        if not self.paused:
            return False
        if self.budget == 0:
            self.start(step, now)
        self.budget += int(steps)
        return True

    def release_at(self, step: int) -> float | None:
        """The wall time from which ``step`` may be integrated; None while held."""
        if self.paused and self.budget <= 0:
            return None
        if self.rate <= 0:
            return -float("inf")
        k0, t0 = self._base
        return t0 + (step + 1 - k0) * self.dt_s / self.rate

    def released(self) -> bool:
        """A step was integrated; True when that used the last granted step (held again)."""
        if self.paused and self.budget > 0:
            self.budget -= 1
            return self.budget == 0
        return False


def apply_priority(priority: int) -> tuple[str, str | None]:
    """SCHED_FIFO at ``priority`` for every thread of this process (the DDS threads too);
    0: normal scheduling, nothing changed. Returns what the process runs under, as its
    configured status reports it (``"SCHED_FIFO 50"``, ``"normal"``, ``"normal (SCHED_FIFO
    50 refused)"``), and a warning instead of raising when the OS refuses."""
    if priority <= 0:
        return "normal", None
    try:
        param = os.sched_param(int(priority))
        for tid in os.listdir("/proc/self/task"):
            os.sched_setscheduler(int(tid), os.SCHED_FIFO, param)
    except (OSError, AttributeError) as exc:
        return (f"normal (SCHED_FIFO {priority} refused)",
                f"SCHED_FIFO priority {priority} refused ({exc}); running at normal priority")
    return f"SCHED_FIFO {priority}", None


def freeze_heap() -> int:
    """Collect once and move every object that survives into the permanent generation
    (``gc.freeze``), as a chain node becomes active; returns how many were frozen.

    The interpreter's full (generation 2) collection walks every tracked object: 46-65 ms
    in the plant, pmac and dsp with rclpy, numpy and their models loaded, measured with a
    ``gc.callbacks`` probe, at activation. pmac and dsp allocate alike and reached it within
    5 ms of each other, so one mid-run would stop both for longer than the watchdog's 20
    late ticks at 1 kHz. Frozen objects are never walked again; later collections see
    only what the run allocates."""
    gc.collect()
    gc.freeze()
    return gc.get_freeze_count()
