"""Common pieces of the position controllers: interface, shipped YAML, discrete PID-with-filter.

All controllers are vectorized over the axes and keep per-axis state.
Interface: ``step(ref_m, meas_m) -> speed_cmd_rad_s`` (arrays of shape (n_axes,)), ``reset()``.
"""

from __future__ import annotations

import numpy as np
from scipy.signal import cont2discrete, tf2ss

from pusupu_common.config import drive_value, shipped_yaml
from pusupu_common.validation import InputError, finite, finite_array, integer, positive

from . import kernels

PKG = "pusupu_position_ctrl"
CONFIG_FILE = "position_controllers.yaml"


def shipped_config() -> dict:
    """The shipped position_controllers.yaml (read in this one place)."""
    return shipped_yaml(PKG, CONFIG_FILE)


def speed_limit_rad_s() -> float:
    """Every controller's output clamp: the drive's speed limit (the plant schema's drive.speed_limit_rad_s, one source)."""
    return drive_value("speed_limit_rad_s")


class PositionController:
    """Base: n_axes, dt_s, output clamp, input checking."""

    name = "base"

    def __init__(self, dt_s: float, n_axes: int, speed_limit_rad_s: float):
        where = type(self).__name__
        self.dt_s = positive("dt_s", dt_s, where)
        self.n_axes = integer("n_axes", n_axes, 1, None, where)
        self._shape = (self.n_axes,)
        self.speed_limit_rad_s = positive("speed_limit_rad_s", speed_limit_rad_s, where)

    def _inputs(self, ref_m, meas_m) -> tuple[np.ndarray, np.ndarray]:
        ref = np.asarray(ref_m, dtype=float)
        meas = np.asarray(meas_m, dtype=float)
        if ref.shape == self._shape and meas.shape == self._shape and kernels.all_finite(ref, meas):
            return ref, meas  # fast path: shapes right, all finite
        n = self.n_axes
        where = f"{type(self).__name__}.step"
        ref = finite_array("position reference [m]", ref_m, (n,), where)
        meas = finite_array("position measurement [m]", meas_m, (n,), where)
        return ref, meas

    def step(self, ref_m, meas_m) -> np.ndarray:  # pragma: no cover - interface
        raise NotImplementedError

    def reset(self) -> None:  # pragma: no cover - interface
        raise NotImplementedError


class FilteredPid:
    """C(s) = D + r0 / s + r1 / (s + p), vectorized over axes, discretized by ZOH.

    A diagonal realization (state 0: integral of the error, state 1: first-order
    filter) with A = diag(0, -p), B = [1, 1]^T, C = [r0, r1], D. ZOH (scipy
    cont2discrete) is exact for the error held over a control period. Output clamp
    +-u_max with anti-windup by conditional integration: the integral state is frozen
    on an axis whose output is clamped while the error pushes further into the clamp.
    """

    def __init__(self, D: float, r0: float, r1: float, p: float, dt_s: float, n_axes: int,
                 u_max: float, where: str):
        for q, v in (("D", D), ("r0", r0), ("r1", r1)):
            finite(f"controller coefficient {q}", v, where)
        p = positive("controller filter pole p [1/s]", p, where)
        A = np.diag([0.0, -p])
        B = np.array([[1.0], [1.0]])
        C = np.array([[r0, r1]])
        Dm = np.array([[D]])
        Ad, Bd, Cd, Dd, _ = cont2discrete((A, B, C, Dm), dt_s, method="zoh")
        self.Ad, self.Bd, self.Cd, self.Dd = Ad, np.ascontiguousarray(Bd[:, 0]), np.ascontiguousarray(Cd[0]), float(Dd[0, 0])
        assert Ad[0, 1] == 0.0 and Ad[1, 0] == 0.0  # diagonal A -> diagonal Ad
        self._ad = np.diag(Ad).copy()
        self.continuous = (A, B, C, Dm)
        self.u_max = u_max
        self.x = np.zeros((n_axes, 2))

    def reset(self) -> None:
        self.x[:] = 0.0

    def step(self, e: np.ndarray) -> np.ndarray:
        """Output for the error ``e`` (n_axes,) held over the period; the state advances
        in place (``kernels.filtered_pid_step``)."""
        u = np.empty(self.x.shape[0])
        kernels.filtered_pid_step(*self.kernel_arguments(), e, u)
        return u

    def kernel_arguments(self) -> tuple:
        """State (updated in place) and coefficients, as ``kernels.filtered_pid_step`` takes them."""
        return self.x, self.Cd, self.Dd, self._ad, self.Bd, self.u_max


class DiscreteFilter:
    """A proper SISO transfer function num/den, ZOH-discretized, vectorized over axes.

    ``init_steady`` puts each axis at the steady state for its first input after a
    reset (unit DC gain filters then start without a transient).
    """

    def __init__(self, num, den, dt_s: float, n_axes: int, where: str):
        num = np.atleast_1d(np.asarray(num, float))
        den = np.atleast_1d(np.asarray(den, float))
        if len(num) > len(den):
            raise InputError("filter", f"numerator degree {len(num) - 1} > denominator degree {len(den) - 1}",
                             "a proper transfer function", where)
        A, B, C, D = tf2ss(num, den)
        Ad, Bd, Cd, Dd, _ = cont2discrete((A, B, C, D), dt_s, method="zoh")
        self.Ad, self.Bd, self.Cd, self.Dd = Ad, np.ascontiguousarray(Bd[:, 0]), np.ascontiguousarray(Cd[0]), float(Dd[0, 0])
        nx = Ad.shape[0]
        # steady state for a unit constant input: x = (I - Ad)^-1 Bd
        self._x_unit = np.linalg.solve(np.eye(nx) - Ad, self.Bd)
        self._AdT = np.ascontiguousarray(Ad.T)
        self.x = np.zeros((n_axes, nx))
        self._fresh = True

    def reset(self) -> None:
        self.x[:] = 0.0
        self._fresh = True

    def step(self, r: np.ndarray) -> np.ndarray:
        """Output for the input ``r`` (n_axes,); the state advances in place
        (``kernels.discrete_filter_step``)."""
        self.start_steady(r)
        y = np.empty(self.x.shape[0])
        kernels.discrete_filter_step(*self.kernel_arguments(), r, y)
        return y

    def kernel_arguments(self) -> tuple:
        """State (updated in place) and coefficients, as ``kernels.discrete_filter_step`` takes them."""
        return self.x, self._AdT, self.Cd, self.Dd, self.Bd

    def start_steady(self, r: np.ndarray) -> None:
        """After a reset, put each axis at the steady state for its input ``r`` (once)."""
        if self._fresh:
            self.x[:] = np.outer(r, self._x_unit)
            self._fresh = False
