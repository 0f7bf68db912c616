"""The DSP's section of a scenario file: ``link``, the PMAC -> DSP setpoint path
(see ``role.SetpointLink``; defaults and their reasons: ``config/link.yaml``)::

    link: {delay_s: 0.001, setpoint_rate_hz: null}   # any subset; null: every period

The delay is applied in whole control periods, the nearest to ``delay_s`` (halves
up; ``role.delay_periods_of``); the run's summary reports the rounding
(``role.LinkParams.report``). Refused before anything starts (naming the file and the
key): a delay that is not a number in [0, 600] s, a delay of as many periods as the
run or more, a rate that is not a whole fraction of the control rate.
"""

from __future__ import annotations

from pusupu_common.config import check_keys, shipped_yaml
from pusupu_common.timebase import control_period_s
from pusupu_common.validation import InputError, finite, in_range, located

from .role import MAX_DELAY_S, LinkParams, delay_periods_of

LINK_KEYS = {"delay_s", "setpoint_rate_hz"}


def link_params(section: dict | None, where: str, control_rate_hz: float, n_steps: int) -> LinkParams:
    """LinkParams from link.yaml's defaults and a scenario's ``link`` section (or None)."""
    shipped = shipped_yaml("pusupu_force_ctrl", "link.yaml")
    check_keys(shipped, LINK_KEYS, where="link.yaml")
    values = dict(shipped)
    if section is not None:
        if not isinstance(section, dict):
            raise InputError("link", section, "a mapping with keys " + ", ".join(sorted(LINK_KEYS)), where)
        check_keys(section, set(), LINK_KEYS, where=f"{where}: link")
        values.update(section)
    where = f"{where}: link"
    dt = control_period_s(control_rate_hz)
    delay_s = in_range("delay_s", values["delay_s"], 0.0, MAX_DELAY_S, where)
    delay = delay_periods_of(delay_s, dt, where)
    if delay >= n_steps:
        raise InputError("delay_s", values["delay_s"],
                         f"less than the run's {n_steps} control periods ({n_steps * dt:g} s at "
                         f"{control_rate_hz:g} Hz; {delay_s:g} s is {delay} periods)", where)
    rate = values["setpoint_rate_hz"]
    hold = 1
    if rate is not None:
        rate = finite("setpoint_rate_hz", rate, where)
        ratio = control_rate_hz / rate if rate > 0 else -1.0
        hold = round(ratio)
        if not (rate > 0 and hold >= 1 and abs(ratio - hold) <= 1e-9 * ratio):
            raise InputError("setpoint_rate_hz", values["setpoint_rate_hz"],
                             f"null or the control rate {control_rate_hz:g} Hz divided by a whole number "
                             f"(e.g. {control_rate_hz:g}, {control_rate_hz / 2:g}, {control_rate_hz / 4:g})", where)
        if hold > n_steps:
            raise InputError("setpoint_rate_hz", rate, f"at least one setpoint during the run "
                             f"(>= {control_rate_hz / n_steps:g} Hz)", where)
    return located(where, lambda: LinkParams(delay, hold, delay_s))
