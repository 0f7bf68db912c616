"""PI baseline force controller (the comparison base of Wen et al. Table III)."""

from __future__ import annotations

from pusupu_common.validation import non_negative

from .base import ForceController


class PIForceController(ForceController):
    """``tau = tau_ff + kp e + ki * integral(e)``, integral by backward rectangles
    (``I_k = I_{k-1} + dt e_k``), with the common saturation and anti-windup.

    Args:
        kp_Nm_per_N: proportional gain [N m / N].
        ki_Nm_per_Ns: integral gain [N m / (N s)].
        (common) dt_s, torque_limit_Nm, feedforward_gain, lead_m: see :class:`ForceController`.
    """

    name = "pi"
    proportional_gain = "kp_Nm_per_N"
    integral_gain = "ki_Nm_per_Ns"

    def __init__(self, dt_s: float, kp_Nm_per_N: float, ki_Nm_per_Ns: float, torque_limit_Nm: float,
                 feedforward_gain: float, lead_m: float):
        super().__init__(dt_s, torque_limit_Nm, feedforward_gain, lead_m)
        where = "pi force controller"
        self.kp_Nm_per_N = non_negative("kp_Nm_per_N", kp_Nm_per_N, where)
        self.ki_Nm_per_Ns = non_negative("ki_Nm_per_Ns", ki_Nm_per_Ns, where)
        self._reset()

    def _reset(self) -> None:
        self._integral_Ns = 0.0
        self._integral_next = 0.0

    def _propose(self, e_N: float):
        self._integral_next = self._integral_Ns + self.dt_s * e_N
        return self.kp_Nm_per_N * e_N, self.ki_Nm_per_Ns * self._integral_next, e_N

    def _p_input(self) -> float:
        return self._error_N

    def _retune_integral(self, ki_old: float, ki_new: float, step_Nm: float) -> None:
        self._integral_Ns = (ki_old * self._integral_Ns + step_Nm) / ki_new

    def _commit(self, integrate: bool) -> None:
        if integrate:
            self._integral_Ns = self._integral_next
