import math

import numpy as np
import pytest

from pusupu_analysis import metrics as analysis
from pusupu_common.validation import InputError


def test_position_error_mm():
    err = np.array([[0.001, -0.002], [-0.001, 0.002]])
    stats = analysis.position_error_mm(err)
    assert stats["min"] == pytest.approx([-1.0, -2.0])
    assert stats["max"] == pytest.approx([1.0, 2.0])
    assert stats["rms"] == pytest.approx([1.0, 2.0])


def test_mean_abs_error_and_improvement_eq31():
    f = np.array([[10.0, 0.0], [12.0, 4.0]])
    ref = np.array([[11.0, 1.0], [11.0, 1.0]])
    e = analysis.mean_abs_force_error_N(f, ref)
    assert e == pytest.approx([1.0, 2.0])
    # Wen Table III, branch 6: E_F = 14.53, E_T = 43.41 -> 66.5 % (paper prints 66.28)
    assert analysis.improvement([14.53], [43.41])[0] == pytest.approx(0.6653, abs=1e-4)
    assert analysis.signed_improvement([50.0], [40.0])[0] == pytest.approx(-0.25)
    assert analysis.improvement([50.0], [40.0])[0] == pytest.approx(0.25)
    with pytest.raises(InputError):
        analysis.mean_abs_force_error_N(f, ref[:1])


def test_settling_time():
    t = np.linspace(0, 4, 401)
    e = np.where(t < 2, 0.0, np.exp(-(t - 2) * 5))
    ts = analysis.settling_time_s(t, e, 2.0, 0.01)
    assert ts == pytest.approx(math.log(100) / 5, abs=0.011)
    assert analysis.settling_time_s(t, np.zeros_like(t), 2.0, 0.01) == 0.0
    assert analysis.settling_time_s(t, np.ones_like(t), 2.0, 0.01) == math.inf
