"""One interface for every force controller of branch 6 (the DSP role).

A controller maps the force setpoint and the load-cell force of branch 6 to the
torque command of drive 6 (torque mode), once per control period ``dt_s``:

``tau = clip(tau_ff + p_term + i_term, -torque_limit_Nm, torque_limit_Nm)``

Common to all controllers, done here once so comparisons are fair:

* **Static feedforward** of the reference,
  ``tau_ff = feedforward_gain * force_ref_N * lead_m / (2 pi)``: the torque that
  holds a slider force F through a ball screw of lead ``lead_m`` in statics
  (ideal screw, no friction). ``feedforward_gain = 1`` is full static
  feedforward, ``0`` switches it off; the same value is used for every controller.
* **Output saturation** at +-``torque_limit_Nm``.
* **Anti-windup by conditional integration (clamping)**: each controller
  proposes its output with its integrating state advanced. The command is
  that output, clipped. If it is beyond the limit and the integrator's input
  pushes further into saturation (``drive * (tau_unsat - tau_sat) > 0``), the
  advanced integrating state is discarded (held at its previous value) for this
  tick, so the integral never winds up beyond the value that first saturated
  the command, and the command leaves the limit as soon as the error reverses.
  Gains are >= 0, so the sign of the integrator input is the sign of its effect
  on the torque.
* **Input checks**: a NaN/Inf reference or measurement raises
  :class:`~pusupu_common.validation.InputError` before any state changes.

Subclasses implement :meth:`_propose` and :meth:`_commit` (and :meth:`_reset`).
"""

from __future__ import annotations

import math

from pusupu_common.validation import InputError, finite, non_negative, positive

from .fuzzy import FuzzySurface


class ForceController:
    """Base class: common feedforward, saturation, anti-windup, input checks.

    Args:
        dt_s: control period [s].
        torque_limit_Nm: symmetric torque command limit [N m].
        feedforward_gain: weight of the static feedforward (1 = full, 0 = off).
        lead_m: ball screw lead [m per revolution].
    """

    name = "base"
    #: the gains that may change while the controller runs (:meth:`retune`): the
    #: proportional-type and the integral-type weight; every other setting shapes a
    #: filter or a surface built at construction
    proportional_gain: str | None = None
    integral_gain: str | None = None

    def __init__(self, dt_s: float, torque_limit_Nm: float, feedforward_gain: float, lead_m: float):
        where = f"{self.name} force controller"
        self.dt_s = positive("dt_s", dt_s, where)
        self.torque_limit_Nm = positive("torque_limit_Nm", torque_limit_Nm, where)
        self.feedforward_gain = non_negative("feedforward_gain", feedforward_gain, where)
        self.lead_m = positive("lead_m", lead_m, where)
        self._ff_Nm_per_N = self.feedforward_gain * self.lead_m / (2.0 * math.pi)
        self._reset_common()

    # -- common state -----------------------------------------------------
    def _reset_common(self) -> None:
        self._error_N = 0.0
        self._output_Nm = 0.0
        self._saturated = False
        self._feedforward_Nm = 0.0
        self._p_term_Nm = 0.0
        self._i_term_Nm = 0.0
        self._integrator_held = False

    def reset(self) -> None:
        """Back to the state at construction (zero history)."""
        self._reset_common()
        self._reset()

    # -- the tick -----------------------------------------------------------
    def step(self, force_ref_N: float, force_meas_N: float) -> float:
        """One control period: torque command [N m] for drive 6."""
        ref, meas = force_ref_N, force_meas_N
        # fast path (every tick): two floats with a finite difference, so both finite
        if not (type(ref) is float and type(meas) is float and math.isfinite(ref - meas)):
            where = f"{self.name} force controller"
            ref = finite("force_ref_N", force_ref_N, where)
            meas = finite("force_meas_N (load cell)", force_meas_N, where)
        e = ref - meas
        ff = self._ff_Nm_per_N * ref
        p, i, drive = self._propose(e)
        lim = self.torque_limit_Nm
        u = ff + p + i
        integrate = not ((u > lim and drive > 0.0) or (u < -lim and drive < 0.0))
        u_sat = lim if u > lim else (-lim if u < -lim else u)
        self._commit(integrate)
        self._error_N = e
        self._feedforward_Nm = ff
        self._p_term_Nm = p
        self._i_term_Nm = i
        self._integrator_held = not integrate
        self._saturated = u_sat != u
        self._output_Nm = u_sat
        return u_sat

    # -- run-time gain changes ------------------------------------------------
    @classmethod
    def retunable(cls) -> tuple[str, ...]:
        """The gains :meth:`retune` takes."""
        return tuple(g for g in (cls.proportional_gain, cls.integral_gain) if g)

    def retune(self, gains) -> None:
        """Change gains of :meth:`retunable` between two ticks, bumplessly: the integrating
        state is rescaled so that the integral part keeps its value and takes up the step
        of the proportional part at the last tick's proportional input, so the command the
        last tick computed is what the new gains give for it (no jump from the change
        itself; the new gains act on what comes next). The integral gain must stay > 0
        (it carries the integral part)."""
        where = f"{self.name} force controller (run-time change)"
        for k in gains:
            if k not in self.retunable():
                raise InputError(f"gain {k!r}", gains[k], "one of " + ", ".join(self.retunable()), where)
        new = {k: non_negative(k, v, where) for k, v in gains.items()}
        ki_old = getattr(self, self.integral_gain)
        ki_new = positive(self.integral_gain, new.get(self.integral_gain, ki_old), where)
        kp_old = getattr(self, self.proportional_gain) if self.proportional_gain else 0.0
        kp_new = new.get(self.proportional_gain, kp_old) if self.proportional_gain else 0.0
        self._retune_integral(ki_old, ki_new, (kp_old - kp_new) * self._p_input())
        for k, v in new.items():
            setattr(self, k, v)

    def _p_input(self) -> float:
        """The last committed tick's input of the proportional-type part."""
        raise NotImplementedError

    def _retune_integral(self, ki_old: float, ki_new: float, step_Nm: float) -> None:
        """Rescale the integrating state: integral part (new gain) = old one + ``step_Nm``."""
        raise NotImplementedError

    # -- for subclasses -----------------------------------------------------
    def _propose(self, e_N: float) -> tuple[float, float, float, float]:
        """Tentative terms for error ``e_N`` without changing state.

        Returns ``(p_term_Nm, i_term_Nm, drive)``: the proportional-type and the
        integral-type parts with the integrating state advanced by this tick, and
        ``drive``, the integrator input of this tick (its sign is what matters).
        """
        raise NotImplementedError

    def _commit(self, integrate: bool) -> None:
        """Advance the state computed by the last :meth:`_propose`; hold the
        integrating state if ``integrate`` is False."""
        raise NotImplementedError

    def _reset(self) -> None:
        raise NotImplementedError

    # -- read-only internals for plotting --------------------------------------
    @property
    def error_N(self) -> float:
        """Force error ref - meas of the last tick [N]."""
        return self._error_N

    @property
    def output_Nm(self) -> float:
        """Torque command of the last tick, after saturation [N m]."""
        return self._output_Nm

    @property
    def saturated(self) -> bool:
        """True if the last command was clipped at the torque limit."""
        return self._saturated

    @property
    def feedforward_Nm(self) -> float:
        return self._feedforward_Nm

    @property
    def p_term_Nm(self) -> float:
        """Proportional-type part of the last command [N m]."""
        return self._p_term_Nm

    @property
    def i_term_Nm(self) -> float:
        """Integral-type part of the last command [N m]."""
        return self._i_term_Nm

    @property
    def integrator_held(self) -> bool:
        """True if anti-windup held the integrating state on the last tick."""
        return self._integrator_held

    def internals(self) -> dict[str, float]:
        """The last tick's internals as a flat mapping (for recording)."""
        return {
            "error_N": self._error_N, "output_Nm": self._output_Nm, "saturated": float(self._saturated),
            "feedforward_Nm": self._feedforward_Nm, "p_term_Nm": self._p_term_Nm,
            "i_term_Nm": self._i_term_Nm, "integrator_held": float(self._integrator_held),
        }


class FuzzyScaledController(ForceController):
    """The part fuzzy-PID and FOFPID share (Wen eqs. 24 and 26): the scaling factors,
    the precomputed fuzzy surface, du = K_u F[K_e e, K_ec ec], and its internals.
    Subclasses supply ec (a difference or D^mu) and the integral of du."""

    def _init_fuzzy(self, k_e_per_N: float, k_ec: float, k_u_Nm: float, k_p: float, k_i: float,
                    fuzzy_grid_points: int) -> None:
        where = f"{self.name} force controller"
        self.k_e_per_N = positive("k_e_per_N", k_e_per_N, where)
        self.k_ec = non_negative("k_ec", k_ec, where)
        self.k_u_Nm = positive("k_u_Nm", k_u_Nm, where)
        self.k_p = non_negative("k_p", k_p, where)
        self.k_i = non_negative("k_i", k_i, where)
        self.surface = FuzzySurface(fuzzy_grid_points)
        self._ec = 0.0
        self._du_Nm = 0.0

    def _du(self, e_N: float, ec: float) -> float:
        """Eq. 24: du = K_u F[K_e e, K_ec ec] [N m]."""
        return self.k_u_Nm * self.surface(self.k_e_per_N * e_N, self.k_ec * ec)

    @property
    def du_Nm(self) -> float:
        """Fuzzy output du of the last tick [N m]."""
        return self._du_Nm

    def internals(self) -> dict[str, float]:
        out = super().internals()
        out.update(ec=self._ec, du_Nm=self._du_Nm)
        return out
