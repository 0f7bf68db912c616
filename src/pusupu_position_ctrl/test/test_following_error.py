import pytest

from pusupu_common.validation import InputError
from pusupu_position_ctrl.following_error import FollowingErrorLimits, FollowingErrorMonitor


def test_levels_and_worst():
    mon = FollowingErrorMonitor(FollowingErrorLimits(warning_m=0.001, fatal_m=0.004))
    assert mon.check([0.0, 0.0], [0.0005, -0.0002]).level == "OK"
    warn = mon.check([0.0, 0.0], [0.0, -0.002])
    assert (warn.level, warn.axis) == ("WARN", 2) and warn.error_m == pytest.approx(0.002)
    fatal = mon.check([0.01, 0.0], [0.0, 0.0])
    assert fatal.level == "FATAL" and fatal.axis == 1 and "fatal" in fatal.message
    assert mon.check([0.0], [0.0]).level == "OK" and mon.worst.level == "FATAL"


def test_shipped_limits_and_bad_limits():
    lim = FollowingErrorLimits.default()
    assert 0 < lim.warning_m <= lim.fatal_m
    with pytest.raises(InputError, match="fatal_m"):
        FollowingErrorLimits(warning_m=0.01, fatal_m=0.001)
    with pytest.raises(InputError, match="warning_m"):
        FollowingErrorLimits(warning_m=-1.0, fatal_m=0.001)
    with pytest.raises(InputError, match="encoder"):
        FollowingErrorMonitor(lim).check([0.0], [float("nan")])
