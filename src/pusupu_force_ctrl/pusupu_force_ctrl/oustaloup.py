"""Fractional-order operators s^alpha: Oustaloup filters and a Grunwald-Letnikov reference.

Continuous filters (zeros, poles, gain; all in rad/s):

* :func:`oustaloup_zpk` -- the plain Oustaloup filter, Wen et al. eqs. 28-29:
  ``s^alpha ~ K prod_{k=-N..N} (s + w'_k) / (s + w_k)``, ``K = wh^alpha``,
  ``w'_k = wb (wh/wb)^((k + N + (1 - alpha)/2) / (2N + 1))`` (zeros),
  ``w_k  = wb (wh/wb)^((k + N + (1 + alpha)/2) / (2N + 1))`` (poles).
* :func:`improved_oustaloup_zpk` -- the improved filter of Xue et al. (Wen eq. 30),
  in the form of docs/design.md §9.6.2: the same corner frequencies, gain
  ``(d wh / b)^alpha`` and the extra factor
  ``(d s^2 + b wh s) / (d (1 - alpha) s^2 + b wh s + d alpha)``.
  The text of eq. 30 as extracted in ``seeds/`` prints the corners as
  ``(d wb / b)^((alpha - 2k)/(2N+1))`` and ``(b wh / d)^((alpha + 2k)/(2N+1))``:
  that is garbled (it does not even depend on wb for the poles); we use the
  corners above, which are Xue's.
  ``N`` here is the paper's: ``2N + 1`` zero/pole pairs (N = 4 -> 9 pairs).
* :func:`fractional_zpk` -- what the controllers use: the improved filter for
  0 < alpha < 1 and, for a fractional integral -1 < alpha < 0, the stable
  construction ``s^(1 + alpha) / s`` (see its docstring for why not
  ``1 / filter(s^-alpha)``).

Discrete realisation (:class:`SosFilter`): bilinear transform applied directly to
the zeros/poles/gain (``scipy.signal.bilinear_zpk``; optional prewarp at a given
frequency), then second-order sections (``scipy.signal.zpk2sos``), never via
expanded polynomials (an 11th-order filter at 1 kHz has poles within 1e-5 of
z = 1, which expanded coefficients cannot resolve). The per-sample update is a
hand-written transposed direct form II, compiled (``kernels.sos_peek``): no library
call per sample.

:class:`GrunwaldLetnikov` is the short-memory Grunwald-Letnikov operator (Wen eq. 27)
kept as a reference.
"""

from __future__ import annotations

import math

import numpy as np
from scipy import signal

from pusupu_common.validation import InputError, finite, in_range, integer, one_of, positive

from . import kernels

#: Allowed fractional orders: the open interval (-1, 1). |alpha| >= 1 is not a
#: fractional operator of the kind these filters approximate (an integer part
#: should be an explicit s or 1/s), and the improved filter's extra factor has
#: a right-half-plane pole for alpha > 1 (d (1 - alpha) < 0).
ALPHA_MIN = -1.0
ALPHA_MAX = 1.0

_WHERE = "fractional operator"


def _check_order(alpha: float, where: str = _WHERE) -> float:
    return in_range("fractional order alpha", alpha, ALPHA_MIN, ALPHA_MAX, where, low_open=True, high_open=True)


def _check_band(band_rad_s, where: str = _WHERE) -> tuple[float, float]:
    try:
        wb, wh = band_rad_s
    except (TypeError, ValueError):
        raise InputError("band_rad_s", band_rad_s, "a pair [w_b, w_h] of frequencies in rad/s", where) from None
    wb = positive("band_rad_s[0] (w_b)", wb, where)
    wh = positive("band_rad_s[1] (w_h)", wh, where)
    if not wh > wb:
        raise InputError("band_rad_s", [wb, wh], "a non-empty band with 0 < w_b < w_h (rad/s)", where)
    return wb, wh


def _check_n(n: int, where: str = _WHERE) -> int:
    return integer("filter order N", n, low=1, high=20, where=where)


def _corners(alpha: float, n: int, wb: float, wh: float) -> tuple[np.ndarray, np.ndarray]:
    """Zero and pole corner frequencies w'_k, w_k (rad/s), k = -N..N (eq. 29 / docs/design.md §9.6.1)."""
    k = np.arange(-n, n + 1, dtype=float)
    ratio = wh / wb
    w_zero = wb * ratio ** ((k + n + 0.5 - 0.5 * alpha) / (2 * n + 1))
    w_pole = wb * ratio ** ((k + n + 0.5 + 0.5 * alpha) / (2 * n + 1))
    return w_zero, w_pole


def oustaloup_zpk(alpha: float, band_rad_s=(1e-2, 1e2), n: int = 4):
    """Plain Oustaloup approximation of s^alpha (Wen eqs. 28-29).

    Returns ``(z, p, k)``: zeros and poles (rad/s, negative reals) and gain.
    Valid for alpha in (-1, 1); all poles are -w_k < 0, so it is stable for any
    order in that range.
    """
    alpha = _check_order(alpha)
    wb, wh = _check_band(band_rad_s)
    n = _check_n(n)
    w_zero, w_pole = _corners(alpha, n, wb, wh)
    return -w_zero, -w_pole, wh ** alpha


def improved_oustaloup_zpk(alpha: float, band_rad_s=(1e-2, 1e2), n: int = 4,
                           b: float = 10.0, d: float = 9.0):
    """Improved Oustaloup approximation of s^alpha (Xue et al.; Wen eq. 30, docs/design.md §9.6.2).

    ``s^alpha ~ (d wh / b)^alpha (d s^2 + b wh s) / (d (1-alpha) s^2 + b wh s + d alpha)
    * prod_{k=-N..N} (s + w'_k) / (s + w_k)``.

    Only 0 <= alpha < 1 is accepted: for alpha < 0 the extra factor's
    denominator has constant term d alpha < 0, i.e. a right-half-plane pole
    (docs/design.md §9.6.3). Use :func:`fractional_zpk` for fractional integrals.

    As published, the extra factor tends to 1 in mid-band, so the filter sits
    below s^alpha there by (d/b)^alpha (docs/design.md §9.6.2); this function does not
    correct that (tests pin it).
    """
    alpha = _check_order(alpha)
    if alpha < 0.0:
        raise InputError("fractional order alpha", alpha,
                         "0 <= alpha < 1 for the improved filter (for alpha < 0 its extra factor has a "
                         "right-half-plane pole; use fractional_zpk, which builds s^alpha = s^(1+alpha)/s)",
                         "improved Oustaloup filter")
    wb, wh = _check_band(band_rad_s)
    n = _check_n(n)
    b = positive("improved Oustaloup b", b, "improved Oustaloup filter")
    d = positive("improved Oustaloup d", d, "improved Oustaloup filter")
    w_zero, w_pole = _corners(alpha, n, wb, wh)
    if alpha == 0.0:                             # the extra factor is exactly 1
        return -w_zero, -w_pole, 1.0
    # Extra factor: numerator d s^2 + b wh s = d s (s + b wh / d)
    extra_zeros = np.array([0.0, -b * wh / d])
    # denominator d (1 - alpha) s^2 + b wh s + d alpha: real roots, both < 0 for 0 < alpha < 1
    extra_poles = np.roots([d * (1.0 - alpha), b * wh, d * alpha])
    # gain: (d wh / b)^alpha times the leading-coefficient ratio d / (d (1 - alpha))
    gain = (d * wh / b) ** alpha * d / (d * (1.0 - alpha))
    z = np.concatenate([extra_zeros, -w_zero])
    p = np.concatenate([extra_poles, -w_pole])
    return z, np.real_if_close(p), gain


def fractional_zpk(alpha: float, band_rad_s=(1e-2, 1e2), n: int = 4, b: float = 10.0,
                   d: float = 9.0, method: str = "improved_oustaloup"):
    """Stable continuous approximation of s^alpha, -1 < alpha < 1, for a controller.

    ``method`` is ``"improved_oustaloup"`` (default) or ``"oustaloup"`` (plain).

    For a fractional integral (alpha < 0) with the improved filter we use
    ``s^alpha = s^(1 + alpha) / s``: the improved filter of order 1 + alpha in (0, 1)
    has a zero at s = 0 (its extra factor's numerator is s (d s + b wh)), which the
    1/s cancels exactly, so the zero is removed analytically and no pole is
    added. The result has 2N + 3 poles, all real and strictly negative
    (finite DC gain, -20 dB/decade above the band), and is strictly proper.
    The alternative ``1 / filter(s^-alpha)`` turns that same zero at s = 0 into a
    pole at s = 0: a pure integrator, only marginally stable, on an
    11th-order filter. docs/design.md §9.6.3 weighs both; we take the one whose poles
    are all strictly stable.
    """
    one_of("fractional method", method, ("improved_oustaloup", "oustaloup"), _WHERE)
    alpha = _check_order(alpha)
    if method == "oustaloup":
        return oustaloup_zpk(alpha, band_rad_s, n)
    if alpha >= 0.0:
        return improved_oustaloup_zpk(alpha, band_rad_s, n, b, d)
    z, p, k = improved_oustaloup_zpk(1.0 + alpha, band_rad_s, n, b, d)
    at_origin = np.flatnonzero(z == 0.0)
    assert at_origin.size == 1  # the extra factor's s
    return np.delete(z, at_origin[0]), p, k


def zpk_freqresp(z, p, k, w_rad_s) -> np.ndarray:
    """Complex response of a continuous zpk at s = j w, evaluated factor by factor."""
    s = 1j * np.asarray(w_rad_s, dtype=float)
    h = np.full(s.shape, complex(k))
    for zi in z:
        h = h * (s - zi)
    for pi in p:
        h = h / (s - pi)
    return h


def discretize_zpk(z, p, k, dt_s: float, prewarp_rad_s: float | None = None):
    """Bilinear (Tustin) transform on the zpk form; optional prewarp.

    With ``prewarp_rad_s = w0`` the discrete response equals the continuous one
    exactly at w0 (the bilinear constant 2/T becomes w0 / tan(w0 T / 2)).
    ``w0`` must lie below the Nyquist frequency pi / T.
    """
    dt_s = positive("dt_s", dt_s, "discretization")
    fs = 1.0 / dt_s
    if prewarp_rad_s is not None:
        w0 = positive("prewarp_rad_s", prewarp_rad_s, "discretization")
        if not w0 < math.pi / dt_s:
            raise InputError("prewarp_rad_s", w0, f"a frequency below Nyquist pi/dt = {math.pi / dt_s:.6g} rad/s",
                             "discretization")
        fs = w0 / (2.0 * math.tan(w0 * dt_s / 2.0))
    return signal.bilinear_zpk(np.asarray(z), np.asarray(p), k, fs)


class SosFilter:
    """A discrete filter as cascaded second-order sections, stepped one sample at a time.

    Built from a continuous zpk by :func:`discretize_zpk` and ``scipy.signal.zpk2sos``
    once; each sample runs a transposed direct form II per section, compiled
    (``kernels.sos_peek``, about 10 float operations per section). ``peek(x)`` computes the
    output and the next state without keeping it; ``commit()`` keeps it
    (conditional integration in the controllers uses this); ``step(x)`` does both.
    """

    def __init__(self, z, p, k, dt_s: float, prewarp_rad_s: float | None = None):
        zd, pd, kd = discretize_zpk(z, p, k, dt_s, prewarp_rad_s)
        sos = signal.zpk2sos(zd, pd, kd)
        if not np.all(np.isfinite(sos)):
            raise InputError("filter coefficients", sos, "finite numbers (filter could not be discretized)",
                             "SosFilter")
        self.dt_s = float(dt_s)
        self.sos = sos
        self.zpk_discrete = (zd, pd, kd)
        # (b0, b1, b2, a1, a2) per section (a0 == 1 from zpk2sos)
        self._coef = np.ascontiguousarray(sos[:, [0, 1, 2, 4, 5]], dtype=float)
        self._state = np.zeros(2 * len(sos))
        self._pending = self._state.copy()
        self._y = 0.0
        self._y_pending = 0.0

    @classmethod
    def fractional(cls, alpha: float, dt_s: float, band_rad_s=(1e-2, 1e2), n: int = 4, b: float = 10.0,
                   d: float = 9.0, method: str = "improved_oustaloup", prewarp_rad_s: float | None = None):
        """Discrete s^alpha from :func:`fractional_zpk`."""
        z, p, k = fractional_zpk(alpha, band_rad_s, n, b, d, method)
        return cls(z, p, k, dt_s, prewarp_rad_s)

    def reset(self) -> None:
        """Zero history (the signal was 0 before t = 0, as in eq. 27 with a = 0)."""
        self._state[:] = 0.0
        self._pending[:] = 0.0
        self._y = 0.0
        self._y_pending = 0.0

    @property
    def output(self) -> float:
        """Last committed output."""
        return self._y

    def peek(self, x: float) -> float:
        """Output for input ``x``; the new state is pending until :meth:`commit`
        (``kernels.sos_peek``)."""
        y = kernels.sos_peek(self._coef, self._state, self._pending, float(x))
        self._y_pending = y
        return y

    def commit(self) -> None:
        """Keep the state computed by the last :meth:`peek`."""
        self._state, self._pending = self._pending, self._state
        self._y = self._y_pending

    def scale_state(self, factor: float) -> None:
        """Multiply the committed state (so the response to the past input) by ``factor``."""
        self._state = factor * self._state
        self._pending = self._state.copy()
        self._y *= factor

    def step(self, x: float) -> float:
        y = self.peek(x)
        self.commit()
        return y

    def freqresp(self, w_rad_s) -> np.ndarray:
        """Discrete frequency response at z = exp(j w dt), from the sections."""
        _, h = signal.sosfreqz(self.sos, worN=np.asarray(w_rad_s, dtype=float) * self.dt_s)
        return h


class GrunwaldLetnikov:
    """Short-memory Grunwald-Letnikov operator D^alpha (Wen eq. 27), a reference.

    ``y_k = h^-alpha * sum_{j=0}^{L} c_j x_{k-j}`` with ``c_0 = 1``,
    ``c_j = c_{j-1} (1 - (alpha + 1) / j)`` (these are (-1)^j binom(alpha, j)),
    samples before t = 0 taken as zero (a = 0 in eq. 27), and memory length
    ``L = memory_samples`` (``L h`` seconds of history; older samples are
    dropped, the short-memory principle). For a signal bounded by M and
    alpha > 0 the dropped tail is bounded by about ``M (L h)^-alpha / Gamma(1 - alpha)``
    (since |c_j| ~ j^(-1-alpha) / |Gamma(-alpha)|). For alpha < 0 the tail does
    not vanish with L: the operator is then a moving-window fractional integral,
    equal to eq. 27 only while t <= L h. Cost per sample: one dot product of
    length L.
    """

    def __init__(self, alpha: float, dt_s: float, memory_samples: int = 1000):
        where = "Grunwald-Letnikov operator"
        self.alpha = _check_order(alpha, where)
        self.dt_s = positive("dt_s", dt_s, where)
        self.memory_samples = integer("memory_samples", memory_samples, low=1, high=10_000_000, where=where)
        c = np.empty(self.memory_samples + 1)
        c[0] = 1.0
        for j in range(1, c.size):
            c[j] = c[j - 1] * (1.0 - (self.alpha + 1.0) / j)
        w = c * self.dt_s ** (-self.alpha)
        self._w0 = float(w[0])
        self._w_old = w[1:].copy()
        # History ring buffer of the last L samples, stored twice (buf[i] == buf[i + L])
        # so the newest-first window buf[pos : pos + L] is always one contiguous slice.
        self._L = self.memory_samples
        self._buf = np.zeros(2 * self._L)
        self._pos = 0
        self._y = 0.0
        self._x_pending = 0.0
        self._y_pending = 0.0

    def reset(self) -> None:
        self._buf[:] = 0.0
        self._pos = 0
        self._y = 0.0

    @property
    def output(self) -> float:
        return self._y

    def peek(self, x: float) -> float:
        L, pos = self._L, self._pos
        y = self._w0 * x + float(np.dot(self._w_old, self._buf[pos:pos + L]))
        self._x_pending = x
        self._y_pending = y
        return y

    def commit(self) -> None:
        L = self._L
        self._pos = pos = (self._pos - 1) % L
        self._buf[pos] = self._x_pending
        self._buf[pos + L] = self._x_pending
        self._y = self._y_pending

    def scale_state(self, factor: float) -> None:
        """Multiply the remembered input history (so the response to it) by ``factor``."""
        self._buf *= factor
        self._y *= factor

    def step(self, x: float) -> float:
        y = self.peek(x)
        self.commit()
        return y


def bode_error(z, p, k, alpha: float, w_rad_s):
    """Magnitude error [dB] and phase error [deg] of a continuous zpk against ideal s^alpha
    (20 alpha log10 w dB, 90 alpha deg) at the frequencies ``w_rad_s``."""
    w = np.asarray(w_rad_s, dtype=float)
    h = zpk_freqresp(z, p, k, w)
    mag_err_dB = 20.0 * np.log10(np.abs(h)) - 20.0 * alpha * np.log10(w)
    phase_err_deg = np.degrees(np.unwrap(np.angle(h))) - 90.0 * alpha
    return mag_err_dB, phase_err_deg


def band_regions(band_rad_s=(1e-2, 1e2), edge_decades: float = 0.5, points_per_decade: int = 100):
    """Log grid over the band and masks of its regions, for the filter validation.

    Returns ``(w, masks)``, masks ``"band"`` (all of [wb, wh]), ``"low_edge"`` / ``"high_edge"``
    (the ``edge_decades`` inside each edge) and ``"mid"`` (one decade or more from both edges).
    """
    wb, wh = _check_band(band_rad_s)
    decades = math.log10(wh / wb)
    w = np.logspace(math.log10(wb), math.log10(wh), int(round(decades * points_per_decade)) + 1)
    edge = 10.0 ** edge_decades
    masks = {
        "band": np.ones(w.shape, bool),
        "low_edge": w <= wb * edge * (1 + 1e-12),
        "high_edge": w >= wh / edge * (1 - 1e-12),
        "mid": (w >= wb * 10.0 * (1 - 1e-12)) & (w <= wh / 10.0 * (1 + 1e-12)),
    }
    return w, masks
