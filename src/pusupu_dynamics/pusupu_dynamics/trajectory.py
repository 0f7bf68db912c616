"""Platform pose trajectories q(t) = (x, y, z [m], alpha, beta, gamma [rad]).

``PoseTrajectory.sample(t_s)`` returns (q, qd, qdd), each (..., 6) for t_s of shape (...).
``check(geom)`` refuses, before a run, a trajectory that leaves a stroke, cannot be
reached by a link, or passes a near-singular G, naming the time and the branch;
``check_slider_rates(geom, speed, accel)`` one that asks a slider for more speed or
acceleration than its drive can give, naming the segment (waypoints) and the limit.
``times(dt)`` refuses more than ``pusupu_common.timebase.MAX_RUN_STEPS`` samples.
"""

from __future__ import annotations

import math
from typing import Callable

import numpy as np

from pusupu_common.timebase import MAX_RUN_STEPS
from pusupu_common.validation import InputError, finite_array, positive

from .checks import G_WHAT, defaults
from .fast import solve
from .geometry import Geometry

#: samples checked at a time by :meth:`PoseTrajectory.check` and ``check_slider_rates``:
#: every check is per sample, so chunks find the same first violation as one batch,
#: while the kinematics' temporaries (about 7.7 kB a sample, 40 MB a chunk) stay
#: bounded (a 10-minute run at 1 kHz checked in one batch peaked at 4.6 GB)
CHECK_CHUNK_SAMPLES = 5_000


def _chunks(t: np.ndarray):
    for start in range(0, len(t), CHECK_CHUNK_SAMPLES):
        yield t[start:start + CHECK_CHUNK_SAMPLES]


class PoseTrajectory:
    """Base type: subclasses define ``duration_s`` and ``_sample(t) -> (q, qd, qdd)``."""

    duration_s: float

    def sample(self, t_s):
        t = finite_array("t_s (time)", t_s)
        if np.any(t < 0.0) or np.any(t > self.duration_s + 1e-12):
            bad = t[(t < 0.0) | (t > self.duration_s + 1e-12)].reshape(-1)[0]
            raise InputError("t_s (time) [s]", float(bad), f"times in [0, {self.duration_s}] s")
        return self._sample(t)

    def _sample(self, t):  # pragma: no cover - abstract
        raise NotImplementedError

    def times(self, dt_s: float) -> np.ndarray:
        """Sample times 0, dt, ..., duration (the end included) [s]."""
        dt = positive("dt_s", dt_s)
        n_float = self.duration_s / dt
        if not n_float <= MAX_RUN_STEPS:      # also NaN/inf durations: no array of that size
            raise InputError("samples of the trajectory", f"{n_float:.4g} ({self.duration_s:.6g} s every {dt:g} s)",
                             f"at most {MAX_RUN_STEPS} (pusupu_common.timebase.MAX_RUN_STEPS)")
        n = int(math.floor(n_float + 1e-9))
        t = np.arange(n + 1) * dt
        if self.duration_s - t[-1] > 1e-9:
            t = np.append(t, self.duration_s)
        return t

    def check(self, geom: Geometry, dt_s: float = 0.001) -> None:
        """Refuse stroke, reach and conditioning violations anywhere on the trajectory.

        The InputError names the time [s] and the branch (from the kinematics messages).
        """
        limit = defaults()["condition_number_max"]
        for t in _chunks(self.times(dt_s)):
            q, _, _ = self.sample(t)
            z = np.zeros_like(q)
            try:   # the production kernels: the same G and condition numbers the planner gets
                sol = solve(geom, q, z, z, methods=("wls", "non_redundant"), check_conditioning=False)
            except InputError as exc:
                raise _at_time(exc, t) from None
            for what, cond in ((G_WHAT[True], sol.condition_number["wls"]),
                               (G_WHAT[False], sol.condition_number["non_redundant"])):
                if np.any(~(cond <= limit)):
                    i = int(np.argmax(~(cond <= limit)))
                    raise InputError(f"condition number of {what}", f"{cond[i]:.4g} at t = {t[i]:.4f} s",
                                     f"at most condition_number_max = {limit:g}")


    def segments(self) -> list[tuple[str, np.ndarray]]:
        """(label, times) of the parts whose own extremes the rate check must see
        besides the control grid (waypoints: each segment's own samples)."""
        return []

    def check_slider_rates(self, geom: Geometry, speed_max_m_s: float, accel_max_m_s2: float,
                           dt_s: float = 0.001) -> None:
        """Refuse a trajectory whose slider speed |l_dot_i| or acceleration |l_ddot_i| exceeds
        what a drive can give (``speed_max_m_s``, ``accel_max_m_s2``), on the control grid and
        on each segment's own samples, naming the segment, the time, the branch and the limit
        of the earliest sample over a limit (the control grid first, then the segments)."""
        # the numpy reference gives l_ddot (the kernels do not): loaded here only, so the planner and
        # the plant never load it (test_fast.py::test_production_code_does_not_use_the_reference)
        # lazy: kane + kinematics cost 12-35 ms at import (load 10 on 2 cores)
        from .kane import BodyMotion, PartialVelocities
        from .kinematics import PoseTerms  # lazy: part of the same 12-35 ms
        vmax = positive("slider speed limit [m/s]", speed_max_m_s)
        amax = positive("slider acceleration limit [m/s^2]", accel_max_m_s2)
        grid = [("", t) for t in _chunks(self.times(dt_s))]
        for label, t in grid + [(label, t) for label, ts in self.segments() for t in _chunks(ts)]:
            q, qd, qdd = self.sample(t)
            m = BodyMotion(PartialVelocities(geom, PoseTerms(geom, q)), qd, qdd)
            checks = (("speed", m.ld, vmax, "m/s"), ("acceleration", m.ldd, amax, "m/s^2"))
            over = [~(np.abs(x) <= limit) for _, x, limit, _ in checks]
            over_any = np.any(over[0] | over[1], axis=1)
            if not np.any(over_any):
                continue
            # the earliest sample over a limit (its speed before its acceleration), so the
            # refusal is the same however the samples are chunked
            k = int(np.argmax(over_any))
            (what, x, limit, unit), row = next((c, o[k]) for c, o in zip(checks, over) if np.any(o[k]))
            i = int(np.argmax(row))
            seg = f"{label}, " if label else ""
            raise InputError(f"slider {i + 1} {what} [{unit}]", f"{x[k, i]:.4g} ({seg}t = {t[k]:.6g} s)",
                             f"at most {limit:.4g} {unit}, what the drive can give "
                             "(the plant's drive.* parameters, pusupu_plant_sim/schema/plant.yaml)")


def _at_time(exc: InputError, t: np.ndarray) -> InputError:
    text = str(exc.allowed)
    marker = "sample "
    if marker in text:
        try:
            idx = int(text.split(marker, 1)[1].split(",")[0].split(")")[0].strip("( "))
            text = text.replace(f"{marker}{idx}", f"t = {t[idx]:.4f} s")
        except (ValueError, IndexError):
            pass
    return InputError(exc.quantity, exc.value, text, exc.where)


class DouCircle(PoseTrajectory):
    """Dou's numerical example (Dou 3.2): a circle in the XY plane at the home height.

    The platform centre starts at (centre_x + r, centre_y) and runs once round the circle
    counter-clockwise, orientation fixed at zero; the arc length follows a trapezoidal
    speed profile: accelerate at ``accel_m_s2``, cruise, decelerate at ``accel_m_s2``, with
    the mean speed over the whole motion ``mean_speed_m_s``. The cruise speed v_c solves
    S = v_c (T - v_c / a) with T = S / v_mean: v_c = (a T - sqrt(a^2 T^2 - 4 a S)) / 2,
    about 140.8 mm/s for Dou's numbers (200 mm diameter, 250 mm/s^2, 125 mm/s).
    """

    def __init__(self, geom: Geometry | None = None, diameter_m: float = 0.2, accel_m_s2: float = 0.25,
                 mean_speed_m_s: float = 0.125, centre_xy_m=(0.0, 0.0), height_m: float | None = None):
        geom = Geometry.default() if geom is None else geom
        self.radius_m = 0.5 * positive("diameter_m", diameter_m)
        self.accel_m_s2 = positive("accel_m_s2", accel_m_s2)
        self.mean_speed_m_s = positive("mean_speed_m_s", mean_speed_m_s)
        c = finite_array("centre_xy_m", centre_xy_m, (2,))
        self.centre_xy_m = (float(c[0]), float(c[1]))
        self.height_m = geom.home_height_m if height_m is None else positive("height_m", height_m)
        self.length_m = 2.0 * math.pi * self.radius_m
        self.duration_s = self.length_m / self.mean_speed_m_s
        a, T, S = self.accel_m_s2, self.duration_s, self.length_m
        disc = a * a * T * T - 4.0 * a * S
        if disc < 0.0:
            raise InputError("accel_m_s2", accel_m_s2,
                             f"at least {4.0 * S / T ** 2:.6g} m/s^2 (4 S / T^2) to reach the mean speed")
        self.cruise_speed_m_s = 0.5 * (a * T - math.sqrt(disc))
        self.ramp_s = self.cruise_speed_m_s / a

    def arc(self, t):
        """Arc length s(t) [m], speed [m/s] and tangential acceleration [m/s^2]."""
        a, vc, tr, T = self.accel_m_s2, self.cruise_speed_m_s, self.ramp_s, self.duration_s
        t = np.asarray(t, dtype=float)
        up, down = t < tr, t > T - tr
        td = T - t
        s = np.where(up, 0.5 * a * t * t, np.where(down, self.length_m - 0.5 * a * td * td, 0.5 * a * tr * tr + vc * (t - tr)))
        v = np.where(up, a * t, np.where(down, a * td, vc))
        acc = np.where(up, a, np.where(down, -a, 0.0))
        return s, v, acc

    def _sample(self, t):
        r = self.radius_m
        s, v, a = self.arc(t)
        th = s / r
        c, sn = np.cos(th), np.sin(th)
        q = np.zeros(t.shape + (6,))
        qd = np.zeros_like(q)
        qdd = np.zeros_like(q)
        q[..., 0] = self.centre_xy_m[0] + r * c
        q[..., 1] = self.centre_xy_m[1] + r * sn
        q[..., 2] = self.height_m
        qd[..., 0] = -sn * v
        qd[..., 1] = c * v
        # tangential a along (-sin, cos), centripetal v^2/r towards the centre
        qdd[..., 0] = -sn * a - c * v * v / r
        qdd[..., 1] = c * a - sn * v * v / r
        return q, qd, qdd


class WaypointTrajectory(PoseTrajectory):
    """User-defined pose trajectory through waypoints, quintic between them.

    ``times_s`` (n,) strictly increasing from 0; ``poses`` (n, 6). Each segment is a
    rest-to-rest quintic (zero velocity and acceleration at every waypoint), so q, qd
    and qdd are continuous.
    """

    def __init__(self, times_s, poses):
        t = finite_array("times_s", times_s)
        q = finite_array("poses", poses, (6,))
        if t.ndim != 1 or t.size < 2:
            raise InputError("times_s", t, "a 1-D list of at least 2 times [s]")
        if q.shape != (t.size, 6):
            raise InputError("poses shape", q.shape, f"({t.size}, 6), one pose per time")
        if t[0] != 0.0 or np.any(np.diff(t) <= 0.0):
            raise InputError("times_s", t, "strictly increasing times starting at 0 s")
        self.times_s, self.poses = t, q
        self.duration_s = float(t[-1])

    def segments(self) -> list[tuple[str, np.ndarray]]:
        # a quintic's peak speed is at mid-segment, its peak accelerations at u = 0.21, 0.79:
        # 33 points per segment see both however short the segment is against the control period
        u = np.linspace(0.0, 1.0, 33)
        return [(f"segment {j + 1} (t = {t0:.6g} .. {t1:.6g} s)", t0 + (t1 - t0) * u)
                for j, (t0, t1) in enumerate(zip(self.times_s[:-1], self.times_s[1:]))]

    def _sample(self, t):
        k = np.clip(np.searchsorted(self.times_s, t, side="right") - 1, 0, self.times_s.size - 2)
        t0, t1 = self.times_s[k], self.times_s[k + 1]
        h = t1 - t0
        u = ((t - t0) / h)[..., None]
        q0, q1 = self.poses[k], self.poses[k + 1]
        dq = q1 - q0
        s = u ** 3 * (10.0 - 15.0 * u + 6.0 * u * u)
        ds = 30.0 * u * u * (1.0 - u) ** 2 / h[..., None]
        dds = 60.0 * u * (1.0 - 3.0 * u + 2.0 * u * u) / (h[..., None] ** 2)
        return q0 + s * dq, ds * dq, dds * dq


class CallableTrajectory(PoseTrajectory):
    """A trajectory given as a function ``fn(t_s) -> (q, qd, qdd)``, vectorized over t."""

    def __init__(self, fn: Callable, duration_s: float):
        self.fn = fn
        self.duration_s = positive("duration_s", duration_s)

    def _sample(self, t):
        q, qd, qdd = self.fn(t)
        shape = t.shape + (6,)
        out = []
        for name, x in (("q", q), ("qd", qd), ("qdd", qdd)):
            arr = finite_array(f"{name} returned by the trajectory function", x, (6,))
            if arr.shape != shape:
                raise InputError(f"{name} returned by the trajectory function, shape", arr.shape, f"{shape}")
            out.append(arr)
        return tuple(out)
