"""Fractional-order fuzzy-PID force controller (Wen et al. section III.D, Fig. 11).

The fuzzy-PID of eqs. 24-26 with the integer-order operators replaced:
``ec = D^mu e`` (s^mu, paper mu = 0.75) and the integral of du by
``I^lambda du`` (s^-lambda, paper lambda = 0.1):

``du = K_u F[K_e e, K_ec D^mu e]``,  ``u = K_I s^-lambda du + K_P du`` (+ common feedforward).

The operators are, by ``method``:

* ``improved_oustaloup`` (default, the paper's): Xue's improved filter on the band
  ``band_rad_s`` with ``n``, ``b``, ``d``; s^-lambda built as s^(1-lambda)/s
  (see :func:`.oustaloup.fractional_zpk`); discretized by the bilinear transform
  on the zpk form (optionally prewarped) and run as second-order sections;
* ``oustaloup``: the plain Oustaloup filter (eqs. 28-29), same discretization;
* ``grunwald_letnikov``: short-memory GL sums with ``gl_memory_samples`` samples.

Both operators start from zero history at reset (eq. 27 with a = 0). Anti-windup
holds the state of the s^-lambda operator (see :class:`ForceController`); the
s^mu operator always advances.
"""

from __future__ import annotations

from pusupu_common.validation import in_range, integer, one_of

from .base import FuzzyScaledController
from .oustaloup import GrunwaldLetnikov, SosFilter

METHODS = ("improved_oustaloup", "oustaloup", "grunwald_letnikov")


class FOFPIDForceController(FuzzyScaledController):
    """Fractional-order fuzzy-PID.

    Args:
        k_e_per_N: K_e [1/N].
        k_ec: K_ec [s^mu / N].
        k_u_Nm: K_u [N m].
        k_p: K_P [-].
        k_i: K_I [1/s^lambda].
        lambda_order: order of the fractional integral s^-lambda, in (0, 1).
        mu_order: order of the fractional derivative s^mu, in (0, 1).
        method: ``improved_oustaloup`` | ``oustaloup`` | ``grunwald_letnikov``.
        band_rad_s: [w_b, w_h] of the Oustaloup filters [rad/s].
        n: Oustaloup order N (2N + 1 zero/pole pairs).
        b, d: improved-filter constants (paper: 10, 9).
        prewarp_rad_s: bilinear prewarp frequency [rad/s]; 0 or None: plain Tustin.
        gl_memory_samples: memory length of the GL operators [samples].
        fuzzy_grid_points: nodes per axis of the precomputed fuzzy surface.
        (common) dt_s, torque_limit_Nm, feedforward_gain, lead_m.
    """

    name = "fofpid"
    # K_I only: a step of the P part could not be taken up by the fractional integral,
    # whose state (Oustaloup sections or GL history) can be rescaled but not offset
    proportional_gain = None
    integral_gain = "k_i"

    def __init__(self, dt_s: float, k_e_per_N: float, k_ec: float, k_u_Nm: float, k_p: float, k_i: float,
                 torque_limit_Nm: float, lambda_order: float, mu_order: float, method: str, band_rad_s,
                 n: int, b: float, d: float, prewarp_rad_s: float | None, gl_memory_samples: int,
                 fuzzy_grid_points: int, feedforward_gain: float, lead_m: float):
        super().__init__(dt_s, torque_limit_Nm, feedforward_gain, lead_m)
        where = f"{self.name} force controller"
        self._init_fuzzy(k_e_per_N, k_ec, k_u_Nm, k_p, k_i, fuzzy_grid_points)
        self.lambda_order = in_range("lambda_order", lambda_order, 0.0, 1.0, where, low_open=True, high_open=True)
        self.mu_order = in_range("mu_order", mu_order, 0.0, 1.0, where, low_open=True, high_open=True)
        self.method = one_of("method", method, METHODS, where)
        self.band_rad_s = tuple(band_rad_s) if isinstance(band_rad_s, (list, tuple)) else band_rad_s
        self.n = n
        self.b = b
        self.d = d
        # 0 (a ROS parameter cannot be null) and None both mean no prewarp
        prewarp_rad_s = None if prewarp_rad_s is None or prewarp_rad_s == 0 else prewarp_rad_s
        self.prewarp_rad_s = prewarp_rad_s
        self.gl_memory_samples = integer("gl_memory_samples", gl_memory_samples, low=1, high=10_000_000,
                                         where=where)
        if method == "grunwald_letnikov":
            self.derivative = GrunwaldLetnikov(self.mu_order, self.dt_s, self.gl_memory_samples)
            self.integral = GrunwaldLetnikov(-self.lambda_order, self.dt_s, self.gl_memory_samples)
        else:
            kw = dict(band_rad_s=self.band_rad_s, n=n, b=b, d=d, method=method, prewarp_rad_s=prewarp_rad_s)
            self.derivative = SosFilter.fractional(self.mu_order, self.dt_s, **kw)
            self.integral = SosFilter.fractional(-self.lambda_order, self.dt_s, **kw)
        self._reset()

    def _reset(self) -> None:
        self.derivative.reset()
        self.integral.reset()
        self._ec = 0.0
        self._du_Nm = 0.0
        self._ec_next = 0.0
        self._du_next = 0.0

    def _propose(self, e_N: float):
        ec = self.derivative.peek(e_N)
        du = self._du(e_N, ec)
        i_new = self.k_i * self.integral.peek(du)
        self._ec_next, self._du_next = ec, du
        return self.k_p * du, i_new, du

    def _p_input(self) -> float:
        return self._du_Nm

    def _retune_integral(self, ki_old: float, ki_new: float, step_Nm: float) -> None:
        # the response to the past du keeps its weight k_i_old (linear filter: scale its state)
        self.integral.scale_state(ki_old / ki_new)

    def _commit(self, integrate: bool) -> None:
        self.derivative.commit()
        if integrate:
            self.integral.commit()
        self._ec = self._ec_next
        self._du_Nm = self._du_next

    @property
    def ec(self) -> float:
        """D^mu e of the last tick [N / s^mu]."""
        return self._ec
