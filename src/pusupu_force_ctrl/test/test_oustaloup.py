"""Filter validation: Oustaloup (plain, improved), discretization, Grunwald-Letnikov, bad input."""

import math

import numpy as np
import pytest
from scipy import signal

from pusupu_common.validation import InputError
from pusupu_force_ctrl.oustaloup import (GrunwaldLetnikov, SosFilter, band_regions, bode_error,
                                         discretize_zpk, fractional_zpk, improved_oustaloup_zpk,
                                         oustaloup_zpk, zpk_freqresp)

ALPHAS = (0.5, 0.75, -0.1)
B, D = 10.0, 9.0


def _errors(zpk, alpha):
    w, masks = band_regions()
    mag, phase = bode_error(*zpk, alpha, w)
    return {r: (np.abs(mag[m]).max(), np.abs(phase[m]).max(), mag[m]) for r, m in masks.items()}


# ---- structure and stability -------------------------------------------------------

def test_pair_counts():
    # N = 4 means 2N + 1 = 9 zero/pole pairs; the improved filter adds a 2nd-order factor
    z, p, _ = oustaloup_zpk(0.5)
    assert len(z) == len(p) == 9
    z, p, _ = improved_oustaloup_zpk(0.5)
    assert len(z) == len(p) == 11
    # s^(1-lambda)/s: the zero at the origin is cancelled, one zero fewer than poles
    z, p, _ = fractional_zpk(-0.1)
    assert len(z) == 10 and len(p) == 11 and not np.any(z == 0.0)


@pytest.mark.parametrize("alpha", np.round(np.linspace(-0.95, 0.95, 39), 3))
@pytest.mark.parametrize("method", ["improved_oustaloup", "oustaloup"])
def test_all_poles_strictly_stable(alpha, method):
    z, p, k = fractional_zpk(alpha, method=method)
    assert np.all(np.real(p) < 0.0)
    f = SosFilter(z, p, k, 1e-3)
    assert np.all(np.abs(f.zpk_discrete[1]) < 1.0)


def test_naive_improved_integral_has_rhp_pole():
    # docs/design.md §9.6.3: for alpha < 0 the extra factor's denominator d(1-a)s^2 + b wh s + d a
    # has a positive real root; this is why improved_oustaloup_zpk refuses alpha < 0.
    a, wh = -0.1, 100.0
    roots = np.roots([D * (1 - a), B * wh, D * a])
    assert np.max(roots.real) > 0.0
    with pytest.raises(InputError, match="right-half-plane"):
        improved_oustaloup_zpk(a)


# ---- Bode validation against ideal s^alpha ----------------------------------------------

@pytest.mark.parametrize("alpha", ALPHAS)
def test_plain_oustaloup_accurate_mid_band(alpha):
    err = _errors(oustaloup_zpk(alpha), alpha)
    # plain filter: ripple only in mid-band (measured 0.003-0.03 dB); 0.05 dB bounds it
    assert err["mid"][0] < 0.05


@pytest.mark.parametrize("alpha", ALPHAS)
def test_improved_mid_band_offset_is_d_over_b_to_the_order(alpha):
    # docs/design.md §9.6.2: the extra factor -> 1 in mid-band, so the improved filter sits at
    # (d/b)^order times s^alpha; for the integral s^(1+alpha)/s the order is 1 + alpha.
    order = alpha if alpha > 0 else 1.0 + alpha
    expected_dB = 20.0 * order * math.log10(D / B)
    mag_mid = _errors(fractional_zpk(alpha), alpha)["mid"][2]
    # tolerance: the extra factor differs from 1 by O(d w / (b wh) + d alpha / (b wh w)) <= 1e-2
    # at the mid-band limits (w = 0.1 and 10 rad/s), i.e. below 0.015 dB
    assert np.all(np.abs(mag_mid - expected_dB) < 0.015)
    if alpha == 0.5:
        assert expected_dB == pytest.approx(-0.4576, abs=1e-4)


@pytest.mark.parametrize("alpha", [0.5, 0.75])
def test_improved_better_at_band_edges_for_derivatives(alpha):
    # What we find (paper Figs. 12-13 claim): for 0 < alpha < 1 the improved filter's
    # worst magnitude and phase errors in the half decade inside each band edge are
    # smaller than the plain filter's (alpha 0.5: 0.39 vs 1.43 dB, 4.7 vs 22.5 deg).
    plain = _errors(oustaloup_zpk(alpha), alpha)
    impr = _errors(improved_oustaloup_zpk(alpha), alpha)
    for edge in ("low_edge", "high_edge"):
        assert impr[edge][0] < 0.5 * plain[edge][0]
        assert impr[edge][1] < 0.25 * plain[edge][1]
    # ... but in mid-band its magnitude is worse (the (d/b)^alpha offset)
    assert impr["mid"][0] > 10 * plain["mid"][0]


def test_improved_integral_not_better_in_magnitude_at_edges():
    # s^-0.1 built as s^0.9/s: at the edges its magnitude error (about 0.96 dB) is larger
    # than the plain filter's (0.28 dB); its phase error is smaller (3.7 vs 4.5 deg).
    alpha = -0.1
    plain = _errors(oustaloup_zpk(alpha), alpha)
    impr = _errors(fractional_zpk(alpha), alpha)
    for edge in ("low_edge", "high_edge"):
        assert impr[edge][0] > plain[edge][0]
    assert max(impr["low_edge"][1], impr["high_edge"][1]) < max(plain["low_edge"][1], plain["high_edge"][1])


@pytest.mark.parametrize("alpha", ALPHAS)
def test_plain_edges_errors_symmetric(alpha):
    # the plain filter's errors are point-symmetric about the band centre (log scale)
    w, m = band_regions()
    mag, phase = bode_error(*oustaloup_zpk(alpha), alpha, w)
    assert np.allclose(mag, -mag[::-1], atol=1e-9)
    assert np.allclose(phase, phase[::-1], atol=1e-9)


# ---- discretization ------------------------------------------------------------------------

@pytest.mark.parametrize("alpha", ALPHAS)
@pytest.mark.parametrize("method", ["improved_oustaloup", "oustaloup"])
@pytest.mark.parametrize("dt_s", [1e-3, 442.7e-6])
def test_discrete_matches_continuous_below_fraction_of_nyquist(alpha, method, dt_s):
    z, p, k = fractional_zpk(alpha, method=method)
    f = SosFilter(z, p, k, dt_s)
    nyq = math.pi / dt_s
    w = np.logspace(-3, math.log10(0.2 * nyq), 400)
    rel = np.abs(f.freqresp(w) / zpk_freqresp(z, p, k, w) - 1.0)
    # Tustin maps w to (2/dt) tan(w dt/2), a relative frequency shift of about (w dt)^2/12
    # (0.8 % at 0.1 and 3.3 % at 0.2 of Nyquist); the response error is that shift times the
    # log-slope (|slope| <= 1 here). Stated bounds: 1 % below 0.1 Nyquist, 3.5 % below 0.2.
    assert rel[w <= 0.1 * nyq].max() < 0.01
    assert rel.max() < 0.035


def test_prewarp_exact_at_the_prewarp_frequency():
    z, p, k = fractional_zpk(0.75)
    w0 = 300.0
    f = SosFilter(z, p, k, 1e-3, prewarp_rad_s=w0)
    assert abs(f.freqresp([w0])[0] / zpk_freqresp(z, p, k, [w0])[0] - 1.0) < 1e-9


def test_hand_written_sections_equal_sosfilt():
    f = SosFilter.fractional(0.75, 1e-3)
    x = np.random.default_rng(3).standard_normal(3000)
    ref = signal.sosfilt(f.sos, x)
    y = np.array([f.step(float(v)) for v in x])
    # same transposed direct form II arithmetic; allow rounding
    assert np.max(np.abs(y - ref)) <= 1e-9 * np.max(np.abs(ref))


def test_peek_does_not_change_state_until_commit():
    f = SosFilter.fractional(-0.1, 1e-3)
    for v in (1.0, 2.0, 0.5):
        f.step(v)
    y1 = f.peek(3.0)
    y2 = f.peek(3.0)
    assert y1 == y2
    f.commit()
    assert f.output == y1
    assert f.peek(3.0) != y1


def test_sine_response_in_band():
    # D^0.75 of sin(t) (1 rad/s, mid-band) after transients: amplitude (d/b)^0.75, lead 67.5 deg
    dt = 1e-3
    f = SosFilter.fractional(0.75, dt)
    t = np.arange(int(400 / dt)) * dt
    x = np.sin(t)
    y = signal.sosfilt(f.sos, x)   # same arithmetic as step() (test above), faster for 4e5 samples
    tail = t > 300.0   # slowest pole ~0.007 rad/s: transient decays slowly, so fit on the tail
    basis = np.column_stack([np.sin(t[tail]), np.cos(t[tail]), np.ones(tail.sum())])
    (a, b, _), *_ = np.linalg.lstsq(basis, y[tail], rcond=None)
    amp, ph = math.hypot(a, b), math.degrees(math.atan2(b, a))
    assert amp == pytest.approx((D / B) ** 0.75, rel=0.01)
    assert ph == pytest.approx(67.5, abs=1.0)


# ---- Grunwald-Letnikov ------------------------------------------------------------------------

@pytest.mark.parametrize("alpha", [0.5, 0.75, -0.1])
def test_gl_of_ramp_matches_analytic(alpha):
    # D^alpha t = t^(1-alpha) / Gamma(2-alpha); GL is first-order accurate in h,
    # so at t = 2 s, h = 1 ms the relative error is O(1e-3 / 2); allow 1e-3.
    h, n = 1e-3, 2001
    g = GrunwaldLetnikov(alpha, h, memory_samples=n)
    y = [g.step(k * h) for k in range(n)]
    t = (n - 1) * h
    assert y[-1] == pytest.approx(t ** (1 - alpha) / math.gamma(2 - alpha), rel=1e-3)


def test_gl_short_memory_error_within_bound():
    # constant input 1 since t = 0: D^0.5 1 = t^-0.5 / Gamma(0.5). With memory L h = 0.1 s
    # the dropped tail is bounded by (L h)^-alpha / Gamma(1 - alpha).
    alpha, h, L = 0.5, 1e-3, 100
    g = GrunwaldLetnikov(alpha, h, memory_samples=L)
    y = [g.step(1.0) for _ in range(2000)]
    t = 1999 * h
    exact = t ** -alpha / math.gamma(1 - alpha)
    bound = (L * h) ** -alpha / math.gamma(1 - alpha)
    err = abs(y[-1] - exact)
    assert 0.1 * bound < err < bound    # the truncation is real and bounded


# ---- bad input --------------------------------------------------------------------------------

@pytest.mark.parametrize("alpha", [1.0, -1.0, 1.5, -2.0, math.nan, math.inf])
def test_bad_order(alpha):
    with pytest.raises(InputError, match="fractional order alpha") as info:
        fractional_zpk(alpha)
    assert "(-1.0, 1.0)" in str(info.value) or "finite" in str(info.value)


@pytest.mark.parametrize("band", [(1.0, 1.0), (100.0, 0.01), (-1.0, 10.0), (0.0, 10.0), (1.0, math.inf),
                                  (1.0,), "abc"])
def test_bad_band(band):
    with pytest.raises(InputError, match="band"):
        oustaloup_zpk(0.5, band_rad_s=band)


@pytest.mark.parametrize("n", [0, -3, 2.5, "4"])
def test_bad_n(n):
    with pytest.raises(InputError, match="filter order N"):
        improved_oustaloup_zpk(0.5, n=n)


@pytest.mark.parametrize("kw", [dict(b=math.nan), dict(d=math.inf), dict(b=0.0), dict(d=-9.0)])
def test_bad_b_d(kw):
    with pytest.raises(InputError, match="improved Oustaloup"):
        improved_oustaloup_zpk(0.5, **kw)


def test_bad_method_dt_prewarp_memory():
    with pytest.raises(InputError, match="fractional method"):
        fractional_zpk(0.5, method="foo")
    z, p, k = fractional_zpk(0.5)
    with pytest.raises(InputError, match="dt_s"):
        discretize_zpk(z, p, k, math.nan)
    with pytest.raises(InputError, match="prewarp_rad_s"):
        discretize_zpk(z, p, k, 1e-3, prewarp_rad_s=4000.0)   # above Nyquist pi/dt
    with pytest.raises(InputError, match="memory_samples"):
        GrunwaldLetnikov(0.5, 1e-3, memory_samples=0)
