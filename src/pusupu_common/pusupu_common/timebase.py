"""The lockstep time base (no ROS): control periods in whole nanoseconds.

Step k of a run is at t_k = k * dt_ns nanoseconds exactly. The period is the
control rate's period rounded to a whole nanosecond (1 kHz: exactly 1 ms; a
Turbo PMAC's 2.259 kHz: 442674 ns), and both the in-process engine and the
graph use that same rounded period, so their sample times agree exactly.
"""

from __future__ import annotations

from pusupu_common.validation import InputError, in_range

#: the control rates pusupu accepts [Hz] (scenarios, node parameters, periods)
CONTROL_RATE_RANGE_HZ = (10.0, 20000.0)
#: the longest run (trajectory + settling) a scenario may ask for [s]
MAX_RUN_DURATION_S = 600.0
#: the most control steps of one run, whatever the control rate: bounds its memory (the
#: plan holds 320 bytes per step and the in-process record 408: about 440 MB at this bound)
MAX_RUN_STEPS = 600_000


def check_run_length(duration_s: float, control_rate_hz: float, where: str | None = None,
                     quantity: str = "run duration [s]") -> float:
    """Refuse a run longer than MAX_RUN_DURATION_S or with more than MAX_RUN_STEPS steps."""
    duration = in_range(quantity, duration_s, 0.0, MAX_RUN_DURATION_S, where)
    steps = duration * control_rate_hz
    if steps > MAX_RUN_STEPS:
        raise InputError(quantity, duration_s, f"at most {MAX_RUN_STEPS} control steps: "
                         f"{MAX_RUN_STEPS / control_rate_hz:g} s at {control_rate_hz:g} Hz", where)
    return duration


def control_period_ns(control_rate_hz: float) -> int:
    rate = in_range("control_rate_hz", control_rate_hz, *CONTROL_RATE_RANGE_HZ)
    return int(round(1e9 / rate))


def control_period_s(control_rate_hz: float) -> float:
    return control_period_ns(control_rate_hz) * 1e-9
