"""The DSP role's work for one control tick (no ROS): branch 6's force loop, or zero
torque when the robot runs non-redundant (branch 6 disconnected). The dsp node and
the in-process engine both call :meth:`DspRole.step`, so the PMAC -> DSP link
(:class:`SetpointLink`) modelled here is the same in both engines by construction.

The rig's link (Dou et al. 2014, section 4): the DSP fixes its time base with the PMAC
over a serial port, so that branch 6's force follows the platform's pose; the load cell
is the DSP's own input. What reaches the DSP late is therefore the setpoint (the time
it belongs to), not the measurement: a transport delay given in seconds and applied in
whole control periods (``delay_periods``, the nearest to the seconds:
:func:`delay_periods_of`; the rounding is reported, :meth:`LinkParams.report`) and an
update every ``hold_periods`` periods (a link slower than the loop), held in between.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass

from pusupu_common.timebase import MAX_RUN_DURATION_S
from pusupu_common.validation import in_range, integer

from .base import ForceController


#: longest link delay [s]: the longest run
MAX_DELAY_S = MAX_RUN_DURATION_S


def delay_periods_of(delay_s: float, control_period_s: float, where: str | None = None) -> int:
    """The whole control periods nearest to a link delay of ``delay_s`` (halves round up):
    the DSP acts once per period, so a setpoint can only be taken up at a tick."""
    delay_s = in_range("link delay_s", delay_s, 0.0, MAX_DELAY_S, where)
    return int(math.floor(delay_s / control_period_s + 0.5))


@dataclass(frozen=True)
class LinkParams:
    """The setpoint path PMAC -> DSP: ``delay_periods`` >= 0 whole control periods of
    transport delay; a new setpoint every ``hold_periods`` >= 1 periods. ``delay_s``: the
    delay asked for in seconds, which ``delay_periods`` rounds (None: asked in periods)."""

    delay_periods: int = 0
    hold_periods: int = 1
    delay_s: float | None = None

    def __post_init__(self):
        object.__setattr__(self, "delay_periods", integer("link.delay_periods", self.delay_periods, 0, 1_000_000))
        object.__setattr__(self, "hold_periods", integer("link.hold_periods", self.hold_periods, 1, 1_000_000))
        if self.delay_s is not None:
            object.__setattr__(self, "delay_s", in_range("link.delay_s", self.delay_s, 0.0, MAX_DELAY_S))

    def report(self, control_period_s: float) -> dict:
        """What the link does at this period, for a run's summary: the delay asked for
        [s], the whole periods applied, the delay they give [s] and the rounding, applied
        minus asked [s]; the hold [periods]."""
        used = self.delay_periods * control_period_s
        asked = used if self.delay_s is None else self.delay_s
        return {"delay_s": asked, "delay_periods": self.delay_periods, "delay_applied_s": used,
                "delay_rounding_s": used - asked, "setpoint_hold_periods": self.hold_periods}


def link_of(delay_s: float, hold_periods: int, control_period_s: float, where: str | None = None) -> LinkParams:
    """The link of a delay [s] and a hold [periods] at a control period (the dsp node's
    parameters ``link_delay_s`` and ``setpoint_hold_periods``)."""
    return LinkParams(delay_periods_of(delay_s, control_period_s, where), hold_periods, delay_s)


class SetpointLink:
    """Tick k gives the setpoint sent at the last tick s <= k - delay with s a multiple
    of hold; before the first one arrives, the first setpoint (the plant starts in
    equilibrium with it)."""

    def __init__(self, params: LinkParams | None = None):
        self.params = params or LinkParams()
        self._sent = deque(maxlen=self.params.delay_periods + 1)
        self._k = 0
        self._held = None

    def pass_setpoint(self, force_ref_N: float) -> float:
        p = self.params
        self._sent.append(force_ref_N)
        if self._held is None:
            self._held = force_ref_N
        s = self._k - p.delay_periods   # the tick whose message arrives now
        if s >= 0 and s % p.hold_periods == 0:
            self._held = self._sent[0]
        self._k += 1
        return self._held


class DspRole:
    """Force controller of branch 6; ``redundant=False`` commands zero torque. ``link``:
    the setpoint path (default: none, the setpoint of the tick itself)."""

    def __init__(self, controller: ForceController, redundant: bool = True, link: LinkParams | None = None):
        self.controller = controller
        self.redundant = bool(redundant)
        self.link = SetpointLink(link)
        self._direct = self.link.params.delay_periods == 0 and self.link.params.hold_periods == 1
        self.reference_N = None      # the setpoint the controller acted on at the last tick

    def step(self, force_ref_N: float, force_meas_N: float) -> float:
        """Torque command [N m] from the branch-6 setpoint sent for this tick and the load cell
        [N]. The setpoint the link delivered, the one acted on, is then :attr:`reference_N`."""
        ref = force_ref_N if self._direct else self.link.pass_setpoint(force_ref_N)
        self.reference_N = ref
        return self.controller.step(ref, force_meas_N) if self.redundant else 0.0

    @property
    def saturated(self) -> bool:
        return bool(self.controller.saturated)
