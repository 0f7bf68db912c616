"""The DSP's section of a scenario file: ``link``, the PMAC -> DSP setpoint path
(see ``role.SetpointLink``; defaults and their reasons: ``config/link.yaml``)::

    link: {delay_periods: 1, setpoint_rate_hz: null}   # any subset; null: every period

Refused before anything starts (naming the file and the key): a negative or
non-integer delay, a delay as long as the run or longer, a rate that is not a
whole fraction of the control rate.
"""

from __future__ import annotations

import math

from pusupu_common.config import check_keys, shipped_yaml
from pusupu_common.validation import InputError, finite, located

from .role import LinkParams

LINK_KEYS = {"delay_periods", "setpoint_rate_hz"}


def _whole(quantity: str, value, where: str, low: int) -> int:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value) \
            or value != int(value) or value < low:
        raise InputError(quantity, value, f"a whole number >= {low}", where)
    return int(value)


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
    delay = _whole("delay_periods", values["delay_periods"], where, 0)
    if delay >= n_steps:
        raise InputError("delay_periods", delay,
                         f"fewer than the run's {n_steps} control periods "
                         f"({n_steps / control_rate_hz:g} s at {control_rate_hz:g} Hz)", where)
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
    return located(where, lambda: LinkParams(delay, hold))
