"""The compiled per-tick kernels of the position loop against their numpy reference
forms (the code they replaced): equal bit for bit, on random sequences that drive the
output into the clamp and back, for one axis and for several."""

import numpy as np
import pytest

from pusupu_position_ctrl import kernels, make_position_controller
from pusupu_position_ctrl.base import DiscreteFilter, FilteredPid
from pusupu_position_ctrl.following_error import FollowingErrorMonitor


# -- numpy reference forms ------------------------------------------------------------
def reference_filtered_pid_step(c: FilteredPid, x: np.ndarray, e: np.ndarray):
    """FilteredPid's step with whole-array numpy operations: (u, next x)."""
    u_unsat = x @ c.Cd + c.Dd * e
    u = np.minimum(np.maximum(u_unsat, -c.u_max), c.u_max)
    x_next = x * np.diag(c.Ad) + e[:, None] * c.Bd
    frozen = (u != u_unsat) & (e * u_unsat > 0.0)
    x_next[frozen, 0] = x[frozen, 0]
    return u, x_next


def reference_discrete_filter_step(f: DiscreteFilter, x: np.ndarray, r: np.ndarray):
    """DiscreteFilter's step with whole-array numpy operations: (y, next x)."""
    return x @ f.Cd + f.Dd * r, x @ np.ascontiguousarray(f.Ad.T) + r[:, None] * f.Bd


@pytest.mark.parametrize("n_axes", [1, 2, 5])
def test_filtered_pid_and_filter_kernels_equal_the_numpy_form_bit_for_bit(n_axes):
    rng = np.random.default_rng(n_axes)
    pid = FilteredPid(D=40.0, r0=900.0, r1=-300.0, p=120.0, dt_s=1e-3, n_axes=n_axes, u_max=2.0, where="test")
    filt = DiscreteFilter([0.3, 1.0], [0.02 ** 2, 2 * 0.02, 1.0], 1e-3, n_axes, "test")
    clamped = 0
    for k in range(3000):
        # errors from small to well beyond the clamp (D e alone saturates above 0.05)
        e = rng.normal(0.0, 10.0 ** rng.uniform(-5, -1), n_axes)
        x_before = pid.x.copy()
        u_ref, x_ref = reference_filtered_pid_step(pid, x_before, e)
        u = pid.step(e)
        assert np.array_equal(u, u_ref) and np.array_equal(pid.x, x_ref), k
        clamped += int(np.any(np.abs(u) == pid.u_max))
        r = rng.normal(0.0, 1e-2, n_axes)
        filt.start_steady(r)
        y_ref, xf_ref = reference_discrete_filter_step(filt, filt.x.copy(), r)
        y = filt.step(r)
        assert np.array_equal(y, y_ref) and np.array_equal(filt.x, xf_ref), k
    assert 100 < clamped < 2900   # both branches of the anti-windup were exercised


def test_imc_tick_is_its_two_filters_in_series():
    """Imc2Dof.step (one compiled call) equals Q1 then C stepped one by one (the numpy form)."""
    rng = np.random.default_rng(3)
    fused = make_position_controller("imc", 1e-3, n_axes=5)
    parts = make_position_controller("imc", 1e-3, n_axes=5)
    q1, pid = parts.prefilter, parts.feedback_pid
    for k in range(2000):
        ref = 0.02 * np.sin(0.003 * k + np.arange(5)) + rng.normal(0, 1e-4, 5)
        meas = ref + rng.normal(0, 10.0 ** rng.uniform(-6, -2), 5)
        q1.start_steady(ref)
        y_ref, xq = reference_discrete_filter_step(q1, q1.x.copy(), ref)
        u_ref, xc = reference_filtered_pid_step(pid, pid.x.copy(), y_ref - meas)
        q1.x[:], pid.x[:] = xq, xc
        assert np.array_equal(fused.step(ref, meas), u_ref), k


def test_following_error_peak_and_limit_kernels():
    rng = np.random.default_rng(4)
    for _ in range(2000):
        ref = rng.normal(0, 1e-3, 5)
        meas = ref + rng.choice([-1.0, 1.0], 5) * rng.integers(0, 3, 5) * 1e-4   # ties on purpose
        err = ref - meas
        k = int(np.argmax(np.abs(err)))
        assert kernels.largest_abs_difference(ref, meas) == (k, err[k])
        limit = float(np.abs(err).max())
        assert kernels.any_at_limit(err, limit) and not kernels.any_at_limit(err, np.nextafter(limit, 1.0))
    bad = np.array([0.0, np.nan, 0.0])
    assert kernels.largest_abs_difference(bad, np.zeros(3))[0] == -1
    assert not kernels.all_finite(np.zeros(3), np.array([0.0, np.inf, 0.0]))
    assert kernels.all_finite(np.zeros(3), np.ones(3))


def test_monitor_reports_what_the_numpy_form_reports():
    monitor = FollowingErrorMonitor()
    lim = monitor.limits
    ref = np.zeros(5)
    for e, level in ((0.5 * lim.warning_m, "OK"), (lim.warning_m, "OK"),
                     (np.nextafter(lim.warning_m, 1.0), "WARN"), (lim.fatal_m, "WARN"),
                     (np.nextafter(lim.fatal_m, 1.0), "FATAL")):
        meas = np.array([0.0, 0.0, -e, e, 0.0])     # a tie: the first axis counts
        status = monitor.check(ref, meas)
        assert status.level == level
        if level != "OK":
            assert (status.axis, status.error_m) == (3, e)
    assert monitor.worst.level == "FATAL"
