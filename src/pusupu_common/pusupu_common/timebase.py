"""The lockstep time base (no ROS): control periods in whole nanoseconds.

Step k of a run is at t_k = k * dt_ns nanoseconds exactly. The period is the
control rate's period rounded to a whole nanosecond (1 kHz: exactly 1 ms; a
Turbo PMAC's 2.259 kHz: 442674 ns), and both the in-process engine and the
graph use that same rounded period, so their sample times agree exactly.
"""

from __future__ import annotations

from .validation import in_range

#: the control rates pusupu accepts [Hz] (scenarios, node parameters, periods)
CONTROL_RATE_RANGE_HZ = (10.0, 20000.0)


def control_period_ns(control_rate_hz: float) -> int:
    rate = in_range("control_rate_hz", control_rate_hz, *CONTROL_RATE_RANGE_HZ)
    return int(round(1e9 / rate))


def control_period_s(control_rate_hz: float) -> float:
    return control_period_ns(control_rate_hz) * 1e-9
