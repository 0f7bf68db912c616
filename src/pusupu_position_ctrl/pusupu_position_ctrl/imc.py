"""Internal model control of the position loop (Wen et al. eqs. 15-23, docs/design.md §8.3).

Model (eq. 17): M(s) = K / (s (T s + 1)), speed command [rad/s] -> slider position [m];
K [m/rad] and T [s] are identified from the drive by
``pusupu_plant_sim.drive.identify_speed_loop`` (values and procedure in the shipped YAML).

2-DOF IMC (eqs. 20-23): Q2 = M^-1 f2, f2 = (3 l2 s + 1)/(l2 s + 1)^3, Q1 = f1/f2,
f1 = (3 l1 s + 1)/(l1 s + 1)^3. Because M has an integrator, the literal IMC layout
(M run in parallel with the plant) keeps an unbounded internal signal; we run the
equivalent feedback form (eq. 15) instead. Derivation:

    1 - M Q2 = 1 - f2 = [(l2 s + 1)^3 - (3 l2 s + 1)] / (l2 s + 1)^3
             = l2^2 s^2 (l2 s + 3) / (l2 s + 1)^3
    C = Q2 / (1 - M Q2) = (T s + 1)(3 l2 s + 1) / (K l2^2 s (l2 s + 3))

a PID with a first-order filter, biproper, in partial fractions
C(s) = D + r0/s + r1/(s + p) with p = 3/l2, D = 3T/(K l2^2), r0 = 1/(3 K l2^2),
r1 = 8 (1 - 3T/l2) / (3 K l2^2). It runs as ONE 2-state discrete state space
(base.FilteredPid, ZOH, output clamp, conditional-integration anti-windup) on the
error ``Q1 r - y``; the prefilter Q1 (biproper, 4 states) is ZOH-discretized the
same way and starts at steady state on the first reference after a reset.
Nominal closed loop (P = M): y = f1 r + (1 - f2) d.

One-parameter IMC-PID (eqs. 18-19): f = (2 l s + 1)/(l s + 1)^2 gives
C = (2 l s + 1)(T s + 1)/(K l^2 s) = K_P + K_I/s + K_D s with K_P = (2 l + T)/(K l^2),
K_I = 1/(K l^2), K_D = 2T/(K l) (expanding the product, the s^2 coefficient is
2 l T/(K l^2) = 2T/(K l): Wen's printed gains check out; a test derives them from eq. 15).
Run with the derivative filtered, K_D s/(tau_d s + 1).
"""

from __future__ import annotations

import math
from typing import Mapping

import numpy as np

from pusupu_common.config import check_keys
from pusupu_common.validation import finite, positive

from . import kernels
from .base import DiscreteFilter, FilteredPid, PositionController

IMC_KEYS = frozenset({"lambda1_s", "lambda2_s", "model_K_m_per_rad", "model_T_s"})
IMC_PID_KEYS = frozenset({"lambda_s", "model_K_m_per_rad", "model_T_s", "derivative_filter_s"})


# -- continuous transfer functions (numpy poly1d, highest power first) -------------------
def imc_filter_f2(lam: float) -> tuple[np.ndarray, np.ndarray]:
    """f(s) = (3 l s + 1)/(l s + 1)^3, eqs. 22 and 23."""
    return np.array([3.0 * lam, 1.0]), np.poly1d([lam, 1.0]) ** 3


def imc_filter_eq18(lam: float) -> tuple[np.ndarray, np.ndarray]:
    """f(s) = (2 l s + 1)/(l s + 1)^2, eq. 18."""
    return np.array([2.0 * lam, 1.0]), np.poly1d([lam, 1.0]) ** 2


def imc_feedback_tf(K: float, T: float, f_num, f_den) -> tuple[np.ndarray, np.ndarray]:
    """C = Q/(1 - M Q) with Q = M^-1 f (eq. 15), by polynomial arithmetic, s^2 cancelled.

    Q/(1 - M Q) = [s (T s + 1) f_num / K] / (f_den - f_num); for filters with f(0) = 1
    and f'(0) = -(..) matched so that f_den - f_num has a double root at 0 (both of
    Wen's filters), one s cancels against Q's s and the other stays as the integrator.
    Returns (num, den) of C with leading zeros removed.
    """
    fn = np.poly1d(f_num)
    fd = np.poly1d(f_den)
    num = np.poly1d([T, 1.0, 0.0]) * fn  # s (T s + 1) f_num
    den = K * (fd - fn)
    # cancel one common factor s (den(0) = 0 and num(0) = 0)
    num_c, rn = np.polydiv(num.coeffs, [1.0, 0.0])
    den_c, rd = np.polydiv(den.coeffs, [1.0, 0.0])
    if abs(rn[-1]) > 1e-12 * max(1.0, np.abs(num.coeffs).max()) or abs(rd[-1]) > 1e-9 * np.abs(den.coeffs).max():
        raise ValueError("filter does not give an integrating controller (f(0) != 1)")
    return np.trim_zeros(num_c, "f"), np.trim_zeros(den_c, "f")


def imc2dof_pid_coefficients(K: float, T: float, lam2: float) -> dict:
    """Partial fractions of C = (T s + 1)(3 l2 s + 1)/(K l2^2 s (l2 s + 3))."""
    base = K * lam2 ** 2
    return {"D": 3.0 * T / base, "r0": 1.0 / (3.0 * base),
            "r1": 8.0 * (1.0 - 3.0 * T / lam2) / (3.0 * base), "p": 3.0 / lam2}


def imc_pid_gains(K: float, T: float, lam: float) -> dict:
    """Eq. 19: K_P = (2 l + T)/(K l^2), K_I = 1/(K l^2), K_D = 2T/(K l)."""
    return {"K_P": (2.0 * lam + T) / (K * lam ** 2), "K_I": 1.0 / (K * lam ** 2), "K_D": 2.0 * T / (K * lam)}


class Imc2Dof(PositionController):
    """2-DOF IMC in its internally stable feedback form, with the prefilter Q1 = f1/f2."""

    name = "imc"

    def __init__(self, dt_s: float, n_axes: int, lambda1_s: float, lambda2_s: float,
                 model_K_m_per_rad: float, model_T_s: float, speed_limit_rad_s: float):
        super().__init__(dt_s, n_axes, speed_limit_rad_s)
        w = "Imc2Dof"
        self.lambda1_s = positive("lambda1_s", lambda1_s, w)
        self.lambda2_s = positive("lambda2_s", lambda2_s, w)
        self.K = positive("model_K_m_per_rad", model_K_m_per_rad, w)
        self.T = positive("model_T_s", model_T_s, w)
        c = imc2dof_pid_coefficients(self.K, self.T, self.lambda2_s)
        self.coefficients = c
        self._C = FilteredPid(c["D"], c["r0"], c["r1"], c["p"], self.dt_s, self.n_axes,
                              self.speed_limit_rad_s, w)
        f1n, f1d = imc_filter_f2(self.lambda1_s)
        f2n, f2d = imc_filter_f2(self.lambda2_s)
        # Q1 = f1/f2 = f1n f2d / (f1d f2n)
        q1n = np.polymul(f1n, np.asarray(f2d))
        q1d = np.polymul(np.asarray(f1d), f2n)
        self._Q1 = DiscreteFilter(q1n, q1d, self.dt_s, self.n_axes, w)
        self._kernel_arguments = self._Q1.kernel_arguments() + self._C.kernel_arguments()

    @classmethod
    def from_config(cls, section: Mapping, speed_limit_rad_s: float, dt_s: float, n_axes: int,
                    where: str) -> "Imc2Dof":
        check_keys(section, IMC_KEYS, where=where)
        return cls(dt_s, n_axes, section["lambda1_s"], section["lambda2_s"],
                   section["model_K_m_per_rad"], section["model_T_s"], speed_limit_rad_s)

    @property
    def feedback_pid(self) -> FilteredPid:
        """The feedback part C(s) = D + r0/s + r1/(s + p) as it runs: its matrices and its
        live state ``x`` (one row per axis), advanced in place by :meth:`step`."""
        return self._C

    @property
    def prefilter(self) -> DiscreteFilter:
        """The reference prefilter Q1 = f1/f2 as it runs (ZOH state space, live state ``x``)."""
        return self._Q1

    def feedback_tf(self) -> tuple[np.ndarray, np.ndarray]:
        """Continuous C(s) = (T s + 1)(3 l2 s + 1) / (K l2^2 s (l2 s + 3)) as (num, den)."""
        num = np.polymul([self.T, 1.0], [3.0 * self.lambda2_s, 1.0])
        den = self.K * self.lambda2_s ** 2 * np.array([self.lambda2_s, 3.0, 0.0])
        return num, den

    def reset(self) -> None:
        self._C.reset()
        self._Q1.reset()

    def step(self, ref_m, meas_m) -> np.ndarray:
        ref, meas = self._inputs(ref_m, meas_m)
        self._Q1.start_steady(ref)
        u = np.empty(self.n_axes)
        # one compiled call: C on Q1 r - y (the filters' states advance in place)
        kernels.imc2dof_step(*self._kernel_arguments, ref, meas, u)
        return u


class ImcPid(PositionController):
    """One-parameter IMC-PID (eq. 19) with a filtered derivative, one-degree-of-freedom."""

    name = "imc_pid"

    def __init__(self, dt_s: float, n_axes: int, lambda_s: float, model_K_m_per_rad: float,
                 model_T_s: float, derivative_filter_s: float, speed_limit_rad_s: float):
        super().__init__(dt_s, n_axes, speed_limit_rad_s)
        w = "ImcPid"
        self.lambda_s = positive("lambda_s", lambda_s, w)
        self.K = positive("model_K_m_per_rad", model_K_m_per_rad, w)
        self.T = positive("model_T_s", model_T_s, w)
        self.tau_d = positive("derivative_filter_s", derivative_filter_s, w)
        g = imc_pid_gains(self.K, self.T, self.lambda_s)
        for k, v in g.items():
            finite(k, v, w)
        self.gains = g
        # K_P + K_I/s + K_D s/(tau_d s + 1) = (K_P + K_D/tau_d) + K_I/s - (K_D/tau_d^2)/(s + 1/tau_d)
        self._C = FilteredPid(g["K_P"] + g["K_D"] / self.tau_d, g["K_I"], -g["K_D"] / self.tau_d ** 2,
                              1.0 / self.tau_d, self.dt_s, self.n_axes, self.speed_limit_rad_s, w)

    @classmethod
    def from_config(cls, section: Mapping, speed_limit_rad_s: float, dt_s: float, n_axes: int,
                    where: str) -> "ImcPid":
        check_keys(section, IMC_PID_KEYS, where=where)
        return cls(dt_s, n_axes, section["lambda_s"], section["model_K_m_per_rad"], section["model_T_s"],
                   section["derivative_filter_s"], speed_limit_rad_s)

    @property
    def feedback_pid(self) -> FilteredPid:
        """The PID with filtered derivative (eq. 19) as it runs: its matrices and its live
        state ``x`` (one row per axis), advanced in place by :meth:`step`."""
        return self._C

    def reset(self) -> None:
        self._C.reset()

    def step(self, ref_m, meas_m) -> np.ndarray:
        ref, meas = self._inputs(ref_m, meas_m)
        return self._C.step(ref - meas)


def matching_imc_pid_lambda(lambda2_s: float) -> float:
    """l = sqrt(3) l2: IMC-PID with the 2-DOF feedback part's low-frequency sensitivity."""
    return math.sqrt(3.0) * lambda2_s
