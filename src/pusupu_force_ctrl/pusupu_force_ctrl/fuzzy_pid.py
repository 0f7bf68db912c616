"""Fuzzy-PID force controller, Wen et al. eqs. 24-26 (Fig. 10)."""

from __future__ import annotations

from pusupu_common.validation import non_negative

from .base import FuzzyScaledController


class FuzzyPIDForceController(FuzzyScaledController):
    """Fuzzy-PID: ``du = K_u F[K_e e, K_ec ec]`` (eq. 24), ``u = K_I T/(1 - z^-1) du + K_P du`` (eq. 26).

    ``ec`` is the backward difference ``(e_k - e_{k-1}) / dt``, optionally low-pass
    filtered (first order, time constant ``ec_filter_tau_s``, backward Euler;
    0 = unfiltered, the paper's ec). On the first tick after reset ``ec = 0``
    (no previous error). ``F`` is the precomputed surface of :mod:`.fuzzy`.
    The total command adds the common static feedforward (see :class:`ForceController`).

    Args:
        k_e_per_N: K_e, error scaling [1/N] (e = 1/K_e maps to the universe edge).
        k_ec: K_ec, error-rate scaling [s/N].
        k_u_Nm: K_u, output scaling [N m].
        k_p: K_P, weight of du in u [-].
        k_i: K_I, weight of the integral of du [1/s].
        ec_filter_tau_s: time constant of the ec low-pass [s], 0 = none.
        fuzzy_grid_points: nodes per axis of the precomputed surface.
        (common) dt_s, torque_limit_Nm, feedforward_gain, lead_m.
    """

    name = "fuzzy_pid"
    proportional_gain = "k_p"
    integral_gain = "k_i"

    def __init__(self, dt_s: float, k_e_per_N: float, k_ec: float, k_u_Nm: float, k_p: float, k_i: float,
                 torque_limit_Nm: float, ec_filter_tau_s: float, fuzzy_grid_points: int,
                 feedforward_gain: float, lead_m: float):
        super().__init__(dt_s, torque_limit_Nm, feedforward_gain, lead_m)
        self._init_fuzzy(k_e_per_N, k_ec, k_u_Nm, k_p, k_i, fuzzy_grid_points)
        self.ec_filter_tau_s = non_negative("ec_filter_tau_s", ec_filter_tau_s, f"{self.name} force controller")
        self._ec_alpha = self.dt_s / (self.ec_filter_tau_s + self.dt_s)
        self._reset()

    def _reset(self) -> None:
        self._e_prev = None
        self._ec = 0.0
        self._ec_next = 0.0
        self._sum = 0.0          # integral of du [N m s]
        self._sum_next = 0.0
        self._e_next = 0.0
        self._du_Nm = 0.0
        self._du_next = 0.0

    def _propose(self, e_N: float):
        if self._e_prev is None:
            ec_raw = 0.0
        else:
            ec_raw = (e_N - self._e_prev) / self.dt_s
        ec = self._ec + self._ec_alpha * (ec_raw - self._ec)
        du = self._du(e_N, ec)
        self._e_next, self._ec_next, self._du_next = e_N, ec, du
        self._sum_next = self._sum + self.dt_s * du
        return self.k_p * du, self.k_i * self._sum_next, du

    def _p_input(self) -> float:
        return self._du_Nm

    def _retune_integral(self, ki_old: float, ki_new: float, step_Nm: float) -> None:
        self._sum = (ki_old * self._sum + step_Nm) / ki_new

    def _commit(self, integrate: bool) -> None:
        self._e_prev = self._e_next
        self._ec = self._ec_next
        self._du_Nm = self._du_next
        if integrate:
            self._sum = self._sum_next

    @property
    def ec_N_s(self) -> float:
        """Error rate used on the last tick [N/s]."""
        return self._ec

