"""Tests of the position controllers (three-loop, 2-DOF IMC, IMC-PID)."""

import math

import numpy as np
import pytest
from scipy.signal import cont2discrete, freqresp, step, tf2ss

from pusupu_common.validation import InputError
from pusupu_position_ctrl import make_position_controller
from pusupu_position_ctrl.base import shipped_config, speed_limit_rad_s
from pusupu_position_ctrl.imc import (imc_feedback_tf, imc_filter_eq18, imc_filter_f2,
                                      imc_pid_gains, matching_imc_pid_lambda)

CFG = shipped_config()
K = CFG["imc"]["model_K_m_per_rad"]
T = CFG["imc"]["model_T_s"]
L1 = CFG["imc"]["lambda1_s"]
L2 = CFG["imc"]["lambda2_s"]
NAMES = ["three_loop", "imc", "imc_pid"]


def tf_eval(num, den, s):
    return np.polyval(num, s) / np.polyval(den, s)


# -- factory and bad input ---------------------------------------------------------------
@pytest.mark.parametrize("name", NAMES)
def test_factory_builds_and_shapes(name):
    c = make_position_controller(name, 0.001, n_axes=5)
    u = c.step(np.full(5, 0.01), np.zeros(5))
    assert u.shape == (5,) and np.all(u > 0)


def test_factory_rejects_unknown_name_and_override():
    with pytest.raises(InputError, match="position controller"):
        make_position_controller("pid9000", 0.001)
    with pytest.raises(InputError, match="lambda3_s"):
        make_position_controller("imc", 0.001, overrides={"lambda3_s": 0.1})


@pytest.mark.parametrize("name,key,value", [
    ("imc", "lambda1_s", 0.0), ("imc", "lambda2_s", -0.02), ("imc", "model_T_s", 0.0),
    ("imc", "model_K_m_per_rad", float("nan")), ("imc_pid", "lambda_s", -1.0),
    ("imc_pid", "derivative_filter_s", 0.0), ("imc_pid", "model_K_m_per_rad", float("inf")),
    ("three_loop", "kp_rad_s_per_mm", float("nan")), ("three_loop", "kp_rad_s_per_mm", 0.0)])
def test_bad_parameters_rejected_at_construction(name, key, value):
    with pytest.raises(InputError, match=key):
        make_position_controller(name, 0.001, overrides={key: value})


@pytest.mark.parametrize("name", NAMES)
def test_nan_measurement_rejected_state_untouched(name):
    rng = np.random.default_rng(1)
    refs = rng.normal(0, 1e-3, (30, 5))
    meas = rng.normal(0, 1e-3, (30, 5))
    a = make_position_controller(name, 0.001)
    b = make_position_controller(name, 0.001)
    for k in range(15):
        a.step(refs[k], meas[k])
        b.step(refs[k], meas[k])
    bad = meas[15].copy()
    bad[2] = np.nan
    with pytest.raises(InputError, match="position measurement"):
        a.step(refs[15], bad)
    with pytest.raises(InputError, match="position reference"):
        a.step(np.full(5, np.inf), meas[15])
    # a continues exactly like b, which never saw the bad input
    for k in range(15, 30):
        np.testing.assert_array_equal(a.step(refs[k], meas[k]), b.step(refs[k], meas[k]))


@pytest.mark.parametrize("name", NAMES)
def test_reset_restores_fresh_behaviour(name):
    a = make_position_controller(name, 0.001, n_axes=2)
    fresh = make_position_controller(name, 0.001, n_axes=2)
    for _ in range(50):
        a.step([0.02, -0.01], [0.0, 0.0])
    a.reset()
    for k in range(20):
        r = np.array([0.001 * k, 0.0])
        np.testing.assert_array_equal(a.step(r, np.zeros(2)), fresh.step(r, np.zeros(2)))


# -- IMC algebra ---------------------------------------------------------------------------
def test_closed_form_C_equals_Q2_over_1_minus_MQ2():
    """docs/design.md §8.3's C = (Ts+1)(3 l2 s+1)/(K l2^2 s (l2 s+3)) from eq. 15 by polynomial algebra."""
    c = make_position_controller("imc", 0.001)
    num, den = c.feedback_tf()
    gnum, gden = imc_feedback_tf(K, T, *imc_filter_f2(L2))
    s = 1j * np.logspace(-1, 4, 40)
    # also directly from the definitions, Q2 = M^-1 f2, C = Q2/(1 - M Q2)
    M = K / (s * (T * s + 1))
    f2 = tf_eval(*imc_filter_f2(L2), s)
    direct = (f2 / M) / (1 - f2)
    np.testing.assert_allclose(tf_eval(num, den, s), direct, rtol=1e-8)
    np.testing.assert_allclose(tf_eval(gnum, gden, s), direct, rtol=1e-8)


def test_eq19_gains_from_eq15_with_eq18_filter():
    lam = 0.03
    num, den = imc_feedback_tf(K, T, *imc_filter_eq18(lam))
    # C = (K_D s^2 + K_P s + K_I) / s
    g = imc_pid_gains(K, T, lam)
    assert len(den) == 2 and den[1] == pytest.approx(0.0, abs=1e-20)
    np.testing.assert_allclose(np.asarray(num) / den[0], [g["K_D"], g["K_P"], g["K_I"]], rtol=1e-12)


def test_state_space_realization_matches_transfer_function():
    c = make_position_controller("imc", 0.001)
    A, B, C, D = c.feedback_pid.continuous
    s = 1j * np.logspace(-1, 4, 40)
    h = np.array([(C @ np.linalg.solve(si * np.eye(2) - A, B) + D)[0, 0] for si in s])
    np.testing.assert_allclose(h, tf_eval(*c.feedback_tf(), s), rtol=1e-9)


@pytest.mark.parametrize("name", ["imc", "imc_pid"])
def test_discrete_controller_matches_continuous_at_low_frequency(name):
    dt = 0.001
    c = make_position_controller(name, dt)
    pid = c.feedback_pid
    w = np.array([0.5, 2.0, 10.0, 30.0])
    z = np.exp(1j * w * dt)
    hd = np.array([pid.Cd @ np.linalg.solve(zi * np.eye(2) - pid.Ad, pid.Bd) + pid.Dd for zi in z])
    A, B, C, D = pid.continuous
    hc = np.array([(C @ np.linalg.solve(1j * wi * np.eye(2) - A, B) + D)[0, 0] for wi in w])
    # ZOH of the controller: relative error of order w dt (<= 0.03 here); 5 % bound
    np.testing.assert_allclose(np.abs(hd / hc), 1.0, atol=0.05)


def _closed_loop_on_model(ctrl, dt, n, r=None, d=None):
    """Discrete loop with the nominal model M as plant (ZOH-exact), speed cmd u -> y [m]."""
    A, B, C, D = tf2ss([K], [T, 1.0, 0.0])
    Ad, Bd, Cd, _, _ = cont2discrete((A, B, C, D), dt, method="zoh")
    x = np.zeros(2)
    ys = np.empty(n)
    for k in range(n):
        y = float((Cd @ x)[0])
        ys[k] = y
        u = ctrl.step(np.array([0.0 if r is None else r]), np.array([y]))[0]
        x = Ad @ x + Bd[:, 0] * (u + (0.0 if d is None else d))
    return ys


def test_2dof_nominal_tracking_is_f1():
    """P = M: y = f1 r (eq. 20 with Q1 = f1/f2, Q2 = M^-1 f2)."""
    dt, n = 1.0e-4, 3000
    c = make_position_controller("imc", dt, n_axes=1)
    c.step(np.zeros(1), np.zeros(1))  # prefilter starts at rest (steady state for r = 0)
    y = _closed_loop_on_model(c, dt, n, r=1.0e-3)
    t = np.arange(n) * dt
    _, f1 = step(imc_filter_f2(L1), T=t)
    # sampled loop at 10 kHz against the continuous f1: error of order omega dt ~ 1 %
    assert np.max(np.abs(y - 1.0e-3 * f1)) < 0.02e-3


def test_imc_pid_nominal_tracking_is_eq18_filter():
    dt, n = 1.0e-4, 3000
    c = make_position_controller("imc_pid", dt, n_axes=1, overrides={"derivative_filter_s": 2e-4})
    # 10 um step: the 1-DOF derivative kick (K_D/tau_d * r = 15 rad/s) stays below the
    # speed clamp, so the loop is linear
    y = _closed_loop_on_model(c, dt, n, r=1.0e-5)
    t = np.arange(n) * dt
    _, f = step(imc_filter_eq18(c.lambda_s), T=t)
    # the derivative filter (0.2 ms) and the sampled derivative kick bend the first
    # ~10 ms of the response: 4.4 % of the step seen at 10 kHz, bound 6 %; a wrong gain
    # (e.g. Wen's K_D misread by a factor l) gives tens of %
    assert np.max(np.abs(y - 1.0e-5 * f)) < 0.06e-5


def test_imc_pid_and_2dof_agree_on_load_disturbance_integral():
    """Where they should agree: with l = sqrt(3) l2 both have the integral gain r0 =
    1/(3 K l2^2) = 1/(K l^2), and for a step load d at the plant input the integrated
    error of any integrating controller on an integrating plant is IE = d / r0."""
    lam = matching_imc_pid_lambda(L2)
    assert CFG["imc_pid"]["lambda_s"] == pytest.approx(lam, rel=1e-4)
    dt, n, d = 1.0e-4, 20000, 5.0
    ie = {}
    for name in ("imc", "imc_pid"):
        c = make_position_controller(name, dt, n_axes=1)
        y = _closed_loop_on_model(c, dt, n, d=d)
        ie[name] = np.sum(-y) * dt
    r0 = 1.0 / (3.0 * K * L2 ** 2)
    # rectangle-rule integral of a 2 s transient at 0.1 ms: well under 1 % error
    assert ie["imc"] == pytest.approx(-d / r0, rel=0.01)
    assert ie["imc_pid"] == pytest.approx(ie["imc"], rel=0.01)
    # low-frequency sensitivities agree too: (1 - f2)/(1 - f) -> 1 as w -> 0
    s = 1j * 1e-3
    S2 = 1 - tf_eval(*imc_filter_f2(L2), s)
    S = 1 - tf_eval(*imc_filter_eq18(lam), s)
    assert abs(S2 / S) == pytest.approx(1.0, rel=1e-3)


@pytest.mark.parametrize("name", ["imc", "imc_pid"])
def test_output_saturation_and_anti_windup(name):
    c = make_position_controller(name, 0.001, n_axes=2)
    lim = speed_limit_rad_s()        # the drive's (drives.yaml)
    ints = []
    for _ in range(200):
        u = c.step(np.array([0.5, -0.5]), np.zeros(2))
        assert np.all(np.abs(u) <= lim)
        ints.append(c.feedback_pid.x[:, 0].copy())
    np.testing.assert_allclose(u, [lim, -lim])
    # the integral state is frozen while clamped (without anti-windup it would grow by
    # 0.5 m * 1 ms every tick)
    np.testing.assert_array_equal(ints[-1], ints[10])


# -- three-loop reconciliation and model identification -------------------------------------
def test_three_loop_output_is_kp_times_error_in_mm():
    c = make_position_controller("three_loop", 0.001, n_axes=1)
    u = c.step([0.002], [0.0])
    assert u[0] == pytest.approx(CFG["three_loop"]["kp_rad_s_per_mm"] * 2.0)


def test_three_loop_closed_loop_poles_match_design_rule():
    """Table II over the drive: dominant REAL pole near 10 pi rad/s, the rest faster and damped."""
    from pusupu_plant_sim.drive import IX_TH, continuous_speed_loop_model, default_drive_params
    p = default_drive_params()
    A, B = continuous_speed_loop_model(p)
    kp = CFG["three_loop"]["kp_rad_s_per_mm"] * 1000.0 * p.screw_m_per_rad  # rad/s per rad
    Acl = A.copy()
    Acl[:, IX_TH] -= B[:, 0] * kp
    ev = np.linalg.eigvals(Acl)
    ev = ev[np.argsort(np.abs(ev))]
    assert np.all(ev.real < 0)
    # slowest: the speed PI's integral pole (-0.2 rad/s), nearly cancelled by its zero
    assert abs(ev[0] - (-1.0 / p.speed_ti_s)) < 0.01
    dominant = ev[1]
    assert abs(dominant.imag) < 1e-9                      # critically damped: no overshoot
    assert 0.8 * 10 * math.pi < -dominant.real < 1.0 * 10 * math.pi
    others = ev[2:]
    assert np.all(np.abs(others) > 3 * abs(dominant))
    assert np.all(-others.real / np.abs(others) > 0.7)


def test_identified_model_matches_shipped_yaml():
    from pusupu_plant_sim.drive import identify_speed_loop
    ident = identify_speed_loop()
    # identified inside the linear range: no limit reached, asserted from the drive's own
    # held current reference and speed (a 10 rad/s step used to hit the 30 A clamp)
    assert ident["peak_current_ref_A"] < 0.5 * ident["current_limit_A"]
    assert ident["peak_speed_rad_s"] < 0.1 * ident["speed_limit_rad_s"]
    assert ident["rms_residual_rel"] < 0.02  # first-order fit of a zeta ~0.8 loop
    # the YAML rounds to 5 (K) and 4 (T) significant digits
    assert ident["K_m_per_rad"] == pytest.approx(K, rel=1e-4)
    assert ident["T_s"] == pytest.approx(T, rel=1e-3)
    assert CFG["imc_pid"]["model_K_m_per_rad"] == K and CFG["imc_pid"]["model_T_s"] == T


def test_identification_is_linear_and_refuses_saturating_steps():
    from pusupu_plant_sim.drive import identify_speed_loop
    small, larger = identify_speed_loop(step_rad_s=0.5), identify_speed_loop(step_rad_s=4.0)
    # linear range: the fit does not depend on the step size (homogeneity)
    assert larger["T_s"] == pytest.approx(small["T_s"], rel=1e-9)
    assert larger["K_m_per_rad"] == pytest.approx(small["K_m_per_rad"], rel=1e-9)
    with pytest.raises(InputError, match="step_rad_s"):
        identify_speed_loop(step_rad_s=10.0)    # 60 A asked of the 30 A limit


def test_identified_model_reproduces_the_linear_speed_loop():
    # The unlimited continuous loop (continuous speed PI) fitted the same way gives the same
    # first-order model to within the sampling of the speed PI (0.1 ms of a 7 ms lag).
    from scipy.optimize import curve_fit
    from pusupu_plant_sim.drive import (IX_W, continuous_speed_loop_model, default_drive_params,
                                        identify_speed_loop, zoh)
    p = default_drive_params()
    A, B = continuous_speed_loop_model(p)
    dt, n = 1.0e-4, 3000
    Ad, Bd = zoh(A, B, dt)
    x, w = np.zeros(A.shape[0]), np.empty(n)
    for k in range(n):
        x = Ad @ x + Bd @ np.array([1.0, 0.0])
        w[k] = x[IX_W]
    t = np.arange(1, n + 1) * dt
    (kw, tau), _ = curve_fit(lambda tt, a, b: a * (1.0 - np.exp(-tt / b)), t, w, p0=(1.0, 0.01))
    ident = identify_speed_loop()
    assert ident["K_speed"] == pytest.approx(kw, rel=2e-3)
    assert ident["T_s"] == pytest.approx(tau, rel=0.02)
