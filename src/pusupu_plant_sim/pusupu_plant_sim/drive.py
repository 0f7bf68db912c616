"""Servo drives of the 6PUS-UPU axes (Wen et al. Fig. 3, Table I; docs/design.md §7.1). No ROS.

One axis, from the drive's current reference ``i_ref`` [A] to the motor angle:

    current PI (G_ACR)   u   = K_I (1 + 1/(T_I s)) (i_ref - i)        [V command]
    PWM inverter         v   = K_n / (tau_v s + 1) u                  [V]
    PMSM armature        L di/dt = v - R i - K_e omega               (back-EMF K_e omega)
    shaft                J domega/dt = K_e i - b omega - T_load      (T_load from the screw)
    angle                dtheta/dt = omega
    ball screw           x_nut = theta * lead / (2 pi)   (K_s = lead/(2 pi) = 5/pi mm/rad)

P_n = 1 and SI units, so K_e is both the torque constant [N m/A] and the back-EMF
constant [V s/rad]. This five-state linear system (states z_I, v, i, omega, theta;
inputs i_ref and T_load) is discretized EXACTLY once, by zero-order hold over the
sub-step (matrix exponential of the augmented system), so the ~21 us electrical time
constant L/R and the 100 us inverter lag cost nothing per step.

Modes:
  * speed mode (axes 1-5): a digital speed PI (G_ASR) sampled at the sub-step,
    ``T_ref = K_V (1 + 1/(T_V s)) (omega_cmd - omega)`` [N m], ``i_ref = T_ref / K_e``,
    with the speed command clamped to +-speed_limit and i_ref clamped to
    +-current_limit; anti-windup by conditional integration (the integrator is frozen
    while the output is clamped and the error pushes further into the clamp).
  * torque mode (axis 6): current loop only, ``i_ref = T_cmd / K_e`` clamped.

Table II interpretation (documented in the plant schema, schema/plant.yaml): both PIs are K (1 + 1/(T s))
with T an integral time; the speed PI outputs a torque reference.

Inputs held over one sub-step: the command (speed [rad/s] or torque [N m]) and the
external load torque on the motor shaft [N m] (positive opposes positive rotation; the
plant feeds branch force * lead / (2 pi) plus any load-torque disturbance).
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Mapping, Sequence

import numpy as np
from scipy.linalg import expm

from pusupu_common.config import check_keys
from pusupu_common.validation import (InputError, finite_array, integer, non_negative,
                                      one_of, positive)

from .kernels import drive_substep
from .plant_params import drive_config

_FILE = "the plant schema's drive.* parameters"
MODES = ("speed", "torque")
N_STATE = 5  # z_I (current-PI integral, V), v (inverter output, V), i (A), omega (rad/s), theta (rad)
IX_ZI, IX_V, IX_I, IX_W, IX_TH = range(N_STATE)


@dataclass(frozen=True)
class DriveParams:
    """Parameters of one servo drive (Wen Table I/II), SI units. Validated on construction."""

    inductance_H: float
    resistance_ohm: float
    torque_constant_Nm_A: float
    inertia_kg_m2: float
    inverter_time_constant_s: float
    inverter_gain: float
    screw_lead_m: float
    viscous_friction_Nm_s_rad: float
    current_kp_V_A: float
    current_ti_s: float
    speed_kp_Nm_s_rad: float
    speed_ti_s: float
    current_limit_A: float
    speed_limit_rad_s: float

    def __post_init__(self):
        where = "DriveParams"
        for f in dataclasses.fields(self):
            check = non_negative if f.name == "viscous_friction_Nm_s_rad" else positive
            object.__setattr__(self, f.name, check(f.name, getattr(self, f.name), where))

    @property
    def screw_m_per_rad(self) -> float:
        """K_s = lead / (2 pi) [m/rad]."""
        return self.screw_lead_m / (2.0 * math.pi)

    def replace(self, **changes) -> "DriveParams":
        """A copy with some fields changed (validated again)."""
        unknown = sorted(set(changes) - {f.name for f in dataclasses.fields(self)})
        if unknown:
            raise InputError(f"drive parameter {unknown[0]!r}", changes[unknown[0]],
                             "one of " + ", ".join(f.name for f in dataclasses.fields(self)))
        return dataclasses.replace(self, **changes)


def load_drive_config(data: Mapping | None = None, where: str = _FILE) -> tuple[DriveParams, tuple[str, ...]]:
    """Drive parameters and per-axis modes from ``data`` (``{"drive": {...}, "modes": [...]}``;
    default: the plant schema's defaults, :func:`pusupu_plant_sim.plant_params.drive_config`)."""
    if data is None:
        data = drive_config()
    check_keys(data, {"drive", "modes"}, where=where)
    fields = {f.name for f in dataclasses.fields(DriveParams)}
    check_keys(data["drive"], fields, where=f"{where}: drive")
    params = DriveParams(**data["drive"])
    modes = data["modes"]
    if not isinstance(modes, (list, tuple)) or not modes:
        raise InputError("modes", modes, "a non-empty list of 'speed' or 'torque'", where)
    modes = tuple(one_of(f"modes[{k}]", m, MODES, where) for k, m in enumerate(modes))
    return params, modes


def default_drive_params() -> DriveParams:
    """The shipped drive parameters (Table I/II)."""
    return load_drive_config()[0]


def continuous_axis_model(p: DriveParams) -> tuple[np.ndarray, np.ndarray]:
    """Continuous (A, B) of one axis: x = [z_I, v, i, omega, theta], w = [i_ref, T_load]."""
    A = np.zeros((N_STATE, N_STATE))
    B = np.zeros((N_STATE, 2))
    kI, tI = p.current_kp_V_A, p.current_ti_s
    # current PI: u = kI (i_ref - i) + z_I ; dz_I/dt = kI / T_I (i_ref - i)
    A[IX_ZI, IX_I] = -kI / tI
    B[IX_ZI, 0] = kI / tI
    # inverter: tau_v dv/dt = K_n u - v
    g = p.inverter_gain / p.inverter_time_constant_s
    A[IX_V, IX_ZI] = g
    A[IX_V, IX_I] = -g * kI
    A[IX_V, IX_V] = -1.0 / p.inverter_time_constant_s
    B[IX_V, 0] = g * kI
    # armature: L di/dt = v - R i - K_e omega
    A[IX_I, IX_V] = 1.0 / p.inductance_H
    A[IX_I, IX_I] = -p.resistance_ohm / p.inductance_H
    A[IX_I, IX_W] = -p.torque_constant_Nm_A / p.inductance_H
    # shaft: J domega/dt = K_e i - b omega - T_load
    A[IX_W, IX_I] = p.torque_constant_Nm_A / p.inertia_kg_m2
    A[IX_W, IX_W] = -p.viscous_friction_Nm_s_rad / p.inertia_kg_m2
    B[IX_W, 1] = -1.0 / p.inertia_kg_m2
    A[IX_TH, IX_W] = 1.0
    return A, B


def continuous_speed_loop_model(p: DriveParams) -> tuple[np.ndarray, np.ndarray]:
    """Continuous speed-mode axis without limits, the speed PI taken as continuous.

    States [z_I, v, i, omega, theta, z_V] (z_V: speed-PI integral [N m]); inputs
    [omega_cmd, T_load]. For analysis (loop poles, the three-loop reconciliation);
    the simulated drive samples its speed PI at the sub-step instead.
    """
    A5, B5 = continuous_axis_model(p)
    A = np.zeros((N_STATE + 1, N_STATE + 1))
    B = np.zeros((N_STATE + 1, 2))
    A[:N_STATE, :N_STATE] = A5
    B[:N_STATE, 1] = B5[:, 1]
    # i_ref = (K_V (omega_cmd - omega) + z_V) / K_e
    kv, ke = p.speed_kp_Nm_s_rad, p.torque_constant_Nm_A
    A[:N_STATE, IX_W] += B5[:, 0] * (-kv / ke)
    A[:N_STATE, N_STATE] += B5[:, 0] / ke
    B[:N_STATE, 0] = B5[:, 0] * kv / ke
    A[N_STATE, IX_W] = -kv / p.speed_ti_s
    B[N_STATE, 0] = kv / p.speed_ti_s
    return A, B


def zoh(A: np.ndarray, B: np.ndarray, dt_s: float) -> tuple[np.ndarray, np.ndarray]:
    """Exact zero-order-hold discretization via the matrix exponential of [[A, B], [0, 0]]."""
    n, m = B.shape
    M = np.zeros((n + m, n + m))
    M[:n, :n] = A
    M[:n, n:] = B
    E = expm(M * dt_s)
    return E[:n, :n], E[:n, n:]


class DriveBank:
    """Several servo drives stepped together as one block-diagonal discrete system.

    Args:
        params_per_axis: one DriveParams per axis (or a single one for all axes).
        modes: "speed" or "torque" per axis.
        dt_sub_s: the sub-step [s]; commands and load torques are held over it.

    ``step(commands, load_torques_Nm)`` advances one sub-step. Commands are speed
    commands [rad/s] for speed-mode axes and torque commands [N m] for torque-mode axes.
    """

    def __init__(self, params_per_axis: DriveParams | Sequence[DriveParams],
                 modes: Sequence[str], dt_sub_s: float):
        self.dt_sub_s = positive("dt_sub_s", dt_sub_s, "DriveBank")
        modes = tuple(modes)
        n = integer("number of axes", len(modes), 1, None, "DriveBank")
        self.modes = tuple(one_of(f"modes[{k}]", m, MODES, "DriveBank") for k, m in enumerate(modes))
        if isinstance(params_per_axis, DriveParams):
            params_per_axis = [params_per_axis] * n
        params_per_axis = list(params_per_axis)
        if len(params_per_axis) != n:
            raise InputError("params_per_axis", f"{len(params_per_axis)} entries",
                             f"one DriveParams per mode ({n})", "DriveBank")
        for k, p in enumerate(params_per_axis):
            if not isinstance(p, DriveParams):
                raise InputError(f"params_per_axis[{k}]", type(p).__name__, "a DriveParams", "DriveBank")
        self.n_axes = n
        self._params = params_per_axis
        self._speed_mode = np.array([m == "speed" for m in self.modes])
        # per-axis ZOH blocks: x_a+ = Ad[a] x_a + Bd[a] (i_ref_a, T_load_a)
        self._Ad = np.zeros((n, N_STATE, N_STATE))
        self._Bd = np.zeros((n, N_STATE, 2))
        self._nx = n * N_STATE
        self._x2 = np.zeros((n, N_STATE))   # state per axis; _x is its flat view
        self._x = self._x2.reshape(-1)
        self._w = np.zeros(2 * n)           # held inputs [i_ref..., T_load...]
        self._z_speed = np.zeros(n)   # speed-PI integral [N m]
        self._fric = np.zeros((n, 4))  # friction on the shaft per axis (kernels.drive_substep); none
        for k in range(n):
            self._discretize(k)
        self._refresh_vectors()

    # -- construction helpers -------------------------------------------------------
    def _discretize(self, k: int) -> None:
        self._Ad[k], self._Bd[k] = zoh(*continuous_axis_model(self._params[k]), self.dt_sub_s)

    def _refresh_vectors(self) -> None:
        P = self._params
        self._ke = np.array([p.torque_constant_Nm_A for p in P])
        self._kv = np.array([p.speed_kp_Nm_s_rad for p in P])
        self._kv_int = self._kv / np.array([p.speed_ti_s for p in P]) * self.dt_sub_s
        self._i_max = np.array([p.current_limit_A for p in P])
        self._w_max = np.array([p.speed_limit_rad_s for p in P])
        self._ks = np.array([p.screw_m_per_rad for p in P])
        self._inv_ke = 1.0 / self._ke

    @property
    def params(self) -> tuple[DriveParams, ...]:
        return tuple(self._params)

    def set_inertia(self, axis: int, inertia_kg_m2: float) -> None:
        """Change one axis's inertia J (disturbance scenarios); re-discretizes that axis."""
        axis = integer("axis", axis, 0, self.n_axes - 1, "DriveBank.set_inertia")
        self.set_params(axis, self._params[axis].replace(inertia_kg_m2=inertia_kg_m2))

    def set_params(self, axis: int, params: DriveParams) -> None:
        """Replace one axis's parameters, keeping its state; re-discretizes that axis."""
        axis = integer("axis", axis, 0, self.n_axes - 1, "DriveBank.set_params")
        if not isinstance(params, DriveParams):
            raise InputError("params", type(params).__name__, "a DriveParams", "DriveBank.set_params")
        self._params[axis] = params
        self._discretize(axis)
        self._refresh_vectors()

    def set_friction(self, coulomb_Nm, breakaway_Nm, viscous_Nm_s_rad, stribeck_rad_s) -> None:
        """Friction on each motor shaft (rails and screw reflected there: ``plant.py``), one
        value per axis or one for all: Coulomb and breakaway torque [N m], viscous [N m s/rad],
        Stribeck speed [rad/s] (0: no Stribeck hump). All zero: no friction."""
        n = self.n_axes
        rows = []
        for name, value in (("coulomb_Nm", coulomb_Nm), ("breakaway_Nm", breakaway_Nm),
                            ("viscous_Nm_s_rad", viscous_Nm_s_rad), ("stribeck_rad_s", stribeck_rad_s)):
            v = np.broadcast_to(np.asarray(value, dtype=float), (n,))
            v = finite_array(f"friction {name}", v, (n,), "DriveBank.set_friction")
            if np.any(v < 0):
                raise InputError(f"friction {name}", v.tolist(), ">= 0", "DriveBank.set_friction")
            rows.append(v)
        c, s_, b, w = rows
        if np.any(s_ < c):
            raise InputError("friction breakaway_Nm", s_.tolist(), f">= the Coulomb torque {c.tolist()}",
                             "DriveBank.set_friction")
        self._fric[:] = np.stack(rows, axis=1)

    @property
    def friction(self) -> np.ndarray:
        """(n, 4): Coulomb, breakaway [N m], viscous [N m s/rad], Stribeck speed [rad/s] per axis."""
        return self._fric.copy()

    # -- state ----------------------------------------------------------------------
    def reset(self) -> None:
        """All states to zero (at rest, angle 0, integrators empty)."""
        self._x[:] = 0.0
        self._z_speed[:] = 0.0
        self._w[:] = 0.0

    def set_equilibrium(self, angle_rad, torque_Nm) -> None:
        """Start at rest at ``angle_rad`` while holding ``torque_Nm`` on every axis.

        Every state is set to its steady value, so a plant that starts in static
        equilibrium has no start-up transient: i = T / K_e, v = R i (omega = 0,
        di/dt = 0), current-PI integral z_I = v / K_n (zero current error),
        speed-PI integral = T on speed-mode axes (zero speed error).
        """
        n = self.n_axes
        angle = finite_array("equilibrium angle [rad]", angle_rad, (n,), "DriveBank.set_equilibrium")
        torque = finite_array("equilibrium torque [N m]", torque_Nm, (n,), "DriveBank.set_equilibrium")
        current = torque / self._ke
        if np.any(np.abs(current) > self._i_max):
            raise InputError("equilibrium current [A]", current.tolist(),
                             f"within the current limits {self._i_max.tolist()}", "DriveBank.set_equilibrium")
        x = self._x.reshape(n, N_STATE)
        voltage = np.array([p.resistance_ohm for p in self._params]) * current
        x[:, IX_ZI] = voltage / np.array([p.inverter_gain for p in self._params])
        x[:, IX_V] = voltage
        x[:, IX_I] = current
        x[:, IX_W] = 0.0
        x[:, IX_TH] = angle
        self._z_speed[:] = np.where(self._speed_mode, torque, 0.0)
        self._w[:n] = current
        self._w[n:] = torque

    @property
    def state(self) -> dict:
        """A copy of the full state: ``x`` (n, 5) = [z_I, v, i, omega, theta] and the speed-PI integral."""
        return {"x": self._x.reshape(self.n_axes, N_STATE).copy(), "speed_integral_Nm": self._z_speed.copy()}

    @property
    def angle_rad(self) -> np.ndarray:
        return self._x[IX_TH::N_STATE].copy()

    @property
    def speed_rad_s(self) -> np.ndarray:
        return self._x[IX_W::N_STATE].copy()

    @property
    def current_A(self) -> np.ndarray:
        return self._x[IX_I::N_STATE].copy()

    @property
    def torque_Nm(self) -> np.ndarray:
        """Motor torque K_e i [N m]."""
        return self._ke * self._x[IX_I::N_STATE]

    @property
    def nut_position_m(self) -> np.ndarray:
        """Slider-side screw (nut) position theta * lead / (2 pi) [m]."""
        return self._ks * self._x[IX_TH::N_STATE]

    @property
    def nut_velocity_m_s(self) -> np.ndarray:
        return self._ks * self._x[IX_W::N_STATE]

    @property
    def current_reference_A(self) -> np.ndarray:
        """The current reference held over the last sub-step [A]."""
        return self._w[:self.n_axes].copy()

    # -- stepping -------------------------------------------------------------------
    def step(self, commands, load_torques_Nm) -> None:
        """Advance one sub-step with ``commands`` and ``load_torques_Nm`` held (shape (n_axes,)).

        NaN/Inf inputs raise InputError before any state changes.
        """
        n = self.n_axes
        cmd = np.asarray(commands, dtype=float)
        load = np.asarray(load_torques_Nm, dtype=float)
        if cmd.shape != (n,) or load.shape != (n,) or not math.isfinite(cmd.dot(cmd) + load.dot(load)):
            # slow path only to build the error (or to accept huge-but-finite values)
            cmd = finite_array("drive command", cmd, (n,), "DriveBank.step")
            load = finite_array("load torque [N m]", load, (n,), "DriveBank.step")
        drive_substep(self._x2, self._w, self._Ad, self._Bd, self._z_speed, cmd, load,
                      self._speed_mode, self._kv, self._kv_int, self._inv_ke, self._i_max, self._w_max,
                      self._fric)

    def kernel_arguments(self) -> tuple:
        """The arrays the compiled plant loop needs (views: it steps this bank in place)."""
        return (self._x2, self._w, self._Ad, self._Bd, self._z_speed, self._speed_mode, self._kv,
                self._kv_int, self._inv_ke, self._i_max, self._w_max, self._fric)

    def sensor_arguments(self) -> tuple:
        """The arrays the compiled plant measurement reads: the state (n, 5) and per axis the
        screw's lead / (2 pi) [m/rad] and K_e [N m/A] (of :attr:`nut_position_m`,
        :attr:`nut_velocity_m_s` and :attr:`torque_Nm`)."""
        return self._x2, self._ks, self._ke


def identify_speed_loop(params: DriveParams | None = None, dt_sub_s: float = 1.0e-4,
                        duration_s: float = 0.3, step_rad_s: float = 2.0) -> dict:
    """Identify M(s) = K / (s (T s + 1)) from speed command [rad/s] to slider position [m].

    Procedure (reproducible, deterministic): one speed-mode drive at rest, no load, a
    speed-command step of ``step_rad_s`` run for ``duration_s``; least-squares fit of the
    speed response to ``omega(t) = K_w step (1 - exp(-t / T))``
    (scipy.optimize.curve_fit). Then K = K_w * lead / (2 pi) [m/rad] and T [s].

    The fit is only meaningful in the linear range: the speed PI's first output is
    K_V * step [N m], so with the shipped drive (K_V = 1 N m s/rad, 30 A = 5 N m) a
    step above 5 rad/s saturates the current reference and the fit describes the
    clamp, not the loop (a 10 rad/s step asks for 60 A and gives T = 9.31 ms instead
    of 7.09 ms). The default 2 rad/s peaks at 12 A. The drive's own held current
    reference and speed are watched on every sub-step, and InputError is raised if
    the current limit or the speed limit is reached.

    Returns a dict with K_m_per_rad, T_s, K_speed (dimensionless speed-loop gain), the
    fit's rms residual relative to the step, and the peaks the identification reached
    (peak_current_ref_A, peak_speed_rad_s) next to the drive's limits.
    """
    # only this identification uses scipy.optimize, which the plant node does not load otherwise
    # lazy: scipy.optimize adds ~0.4 s to the plant node's start-up (measured after scipy.linalg)
    from scipy.optimize import curve_fit

    p = params if params is not None else default_drive_params()
    where = "identify_speed_loop"
    step_rad_s = positive("step_rad_s", step_rad_s, where)
    bank = DriveBank([p], ["speed"], dt_sub_s)
    n = int(round(positive("duration_s", duration_s, where) / dt_sub_s))
    t = np.arange(1, n + 1) * dt_sub_s
    w = np.empty(n)
    i_ref = np.empty(n)
    cmd = np.array([step_rad_s])
    zero = np.zeros(1)
    for k in range(n):
        bank.step(cmd, zero)
        w[k] = bank.speed_rad_s[0]
        i_ref[k] = bank.current_reference_A[0]
    peak_i = float(np.max(np.abs(i_ref)))
    peak_w = float(np.max(np.abs(w)))
    # the drive clips i_ref to exactly +-current_limit_A, so reaching it means clamped
    if peak_i >= p.current_limit_A or max(peak_w, step_rad_s) >= p.speed_limit_rad_s:
        raise InputError("step_rad_s", step_rad_s,
                         f"a step that keeps the drive linear (it reached {peak_i:.3g} A of "
                         f"{p.current_limit_A:g} A, {peak_w:.3g} rad/s of {p.speed_limit_rad_s:g} rad/s)",
                         where)

    def model(tt, kw, tau):
        return kw * step_rad_s * (1.0 - np.exp(-tt / tau))

    (kw, tau), _ = curve_fit(model, t, w, p0=(1.0, 0.01))
    resid = float(np.sqrt(np.mean((model(t, kw, tau) - w) ** 2)) / step_rad_s)
    return {"K_m_per_rad": float(kw * p.screw_m_per_rad), "T_s": float(tau),
            "K_speed": float(kw), "rms_residual_rel": resid,
            "peak_current_ref_A": peak_i, "current_limit_A": float(p.current_limit_A),
            "peak_speed_rad_s": peak_w, "speed_limit_rad_s": float(p.speed_limit_rad_s)}


def make_drive_bank(dt_sub_s: float, overrides: Mapping | None = None) -> DriveBank:
    """The six shipped drives (the plant schema's drive.* defaults), with optional ``drive`` field overrides for all axes."""
    params, modes = load_drive_config()
    if overrides:
        params = params.replace(**dict(overrides))
    return DriveBank([params] * len(modes), modes, dt_sub_s)
