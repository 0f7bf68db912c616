"""Sensors of the rig: motor encoders and the branch-6 load cell (no ROS).

The encoder is on the motor (semi-closed loop, as on a PMAC axis): it sees the
screw nut, not the slider behind the branch compliance. Its reading is reported
in slider units, angle * lead / (2 pi), quantised to one count.

The load cell sits in branch 6 and measures the branch force (tension and
compression) through its amplifier's low-pass (first or second order; the plant
runs it in the compiled sub-step on the sub-step force, exact ZOH), with a bias that
drifts linearly in time, Gaussian noise (seeded, so a run is reproducible) and the
DSP's conversion: ``bits`` over +-``range_N``, so one quantum is 2 range_N / 2^bits,
and a reading beyond the range is clipped to +-range_N and counted
(:attr:`LoadCell.clipped_readings`). Defaults and their reasons: the plant schema's ``model.load_cell.*``.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np

from pusupu_common.validation import finite, in_range, integer, non_negative, positive

from . import kernels
from .drive import zoh   # the one ZOH discretization

#: widest load-cell range [N] (the drives can push about 3.1 kN; 100 kN is far beyond any cell here)
MAX_RANGE_N = 1.0e5
#: finest conversion [bits] (a 32-bit converter over +-2.5 kN: 1.2 uN steps)
MAX_BITS = 32


@dataclass(frozen=True)
class EncoderParams:
    """Motor encoder: ``counts_per_rev`` counts per motor revolution."""

    counts_per_rev: int = 131072  # 17 bit, typical of the servo motors of this class
    lead_m: float = 0.01

    def __post_init__(self):
        object.__setattr__(self, "counts_per_rev", integer("encoder.counts_per_rev", self.counts_per_rev, low=1))
        object.__setattr__(self, "lead_m", positive("encoder.lead_m", self.lead_m))

    @property
    def resolution_m(self) -> float:
        """Slider travel of one count [m]."""
        return self.lead_m / self.counts_per_rev


def encoder_resolution_m(params: EncoderParams, lead_m=None) -> np.ndarray | float:
    """Slider travel of one count [m] of encoders on motors that turn screws of ``lead_m``
    (one per axis, or one for all; default ``params.lead_m``)."""
    return params.resolution_m if lead_m is None else np.asarray(lead_m) / params.counts_per_rev


def encoder_reading_m(nut_position_m: np.ndarray, params: EncoderParams, lead_m=None) -> np.ndarray:
    """Quantise the nut position to whole encoder counts, in metres. ``lead_m`` (one per
    axis, or one for all) is the screw the encoder's motor turns; default ``params.lead_m``.
    The rounding is ``kernels.encoder_reading``, the one the plant's measurement runs."""
    nut, res = np.broadcast_arrays(np.asarray(nut_position_m, dtype=float),
                                   np.asarray(encoder_resolution_m(params, lead_m), dtype=float))
    out = np.empty(nut.shape)
    kernels.encoder_readings(np.ascontiguousarray(nut).ravel(), np.ascontiguousarray(res).ravel(), out.reshape(-1))
    return out


@dataclass(frozen=True)
class LoadCellParams:
    """Branch-6 load cell: ``noise_std_N`` Gaussian noise, ``bias_N`` plus ``bias_drift_N_s``
    times t, a conversion of ``bits`` over +-``range_N`` (0 bits: no quantisation; the
    range clips in any case); a low-pass of ``filter_order`` 1 or 2 with corner
    ``bandwidth_hz`` (0: an ideal cell) and, for order 2, ``damping_ratio``."""

    noise_std_N: float = 0.0
    bias_N: float = 0.0
    range_N: float = 2500.0
    bits: int = 0
    seed: int = 1
    bandwidth_hz: float = 0.0
    filter_order: int = 2
    damping_ratio: float = 0.7071067811865476
    bias_drift_N_s: float = 0.0

    def __post_init__(self):
        object.__setattr__(self, "noise_std_N", non_negative("load_cell.noise_std_N", self.noise_std_N))
        object.__setattr__(self, "bias_N", finite("load_cell.bias_N", self.bias_N))
        object.__setattr__(self, "range_N", in_range("load_cell.range_N", self.range_N, 0.0, MAX_RANGE_N,
                                                      low_open=True))
        object.__setattr__(self, "bits", integer("load_cell.bits", self.bits, 0, MAX_BITS))
        object.__setattr__(self, "seed", integer("load_cell.seed", self.seed, low=0))
        object.__setattr__(self, "bandwidth_hz", in_range("load_cell.bandwidth_hz", self.bandwidth_hz, 0.0, 1.0e6))
        object.__setattr__(self, "filter_order", integer("load_cell.filter_order", self.filter_order, 1, 2))
        object.__setattr__(self, "damping_ratio",
                           in_range("load_cell.damping_ratio", self.damping_ratio, 0.0, 10.0, low_open=True))
        object.__setattr__(self, "bias_drift_N_s", finite("load_cell.bias_drift_N_s", self.bias_drift_N_s))

    @property
    def resolution_N(self) -> float:
        """One quantum of the conversion [N]: the range 2 range_N over 2^bits (0: none)."""
        return 2.0 * self.range_N / 2 ** self.bits if self.bits else 0.0

    @property
    def filtered(self) -> bool:
        return self.bandwidth_hz > 0.0

    def continuous_filter(self) -> tuple[np.ndarray, np.ndarray]:
        """(A, B) of the low-pass, state (y, y'), input the true force: order 1
        y' = w_c (u - y); order 2 y'' = w_n^2 (u - y) - 2 zeta w_n y' (w = 2 pi bandwidth_hz)."""
        A = np.zeros((2, 2))
        B = np.zeros((2, 1))
        wc = 2.0 * math.pi * self.bandwidth_hz
        if self.filter_order == 1:
            A[0, 0], B[0, 0] = -wc, wc
        else:
            A[0, 1] = 1.0
            A[1, 0], A[1, 1], B[1, 0] = -wc * wc, -2.0 * self.damping_ratio * wc, wc * wc
        return A, B

    def discrete_filter(self, dt_s: float) -> tuple[np.ndarray, np.ndarray]:
        """Exact ZOH (Ad (2, 2), Bd (2,)) over ``dt_s``; an ideal cell passes the input through."""
        if not self.filtered:
            return np.zeros((2, 2)), np.array([1.0, 0.0])
        Ad, Bd = zoh(*self.continuous_filter(), dt_s)
        return Ad, Bd[:, 0].copy()


NORMALS_PER_DRAW = 1024   # the cell's noise is drawn this many samples at a time


class LoadCell:
    """Noisy, biased, clipped and quantised reading of one branch force.

    A reading beyond +-range_N reads +-range_N and adds one to :attr:`clipped_readings`.
    The standard normals come from the seeded generator NORMALS_PER_DRAW at a time (one
    call instead of one per tick); a block continues the stream exactly where single
    draws would, so the readings are those of one draw per sample."""

    def __init__(self, params: LoadCellParams):
        self.params = params
        self.reset()

    def reset(self) -> None:
        self._rng = np.random.default_rng(self.params.seed)
        self._normals: list[float] = []
        self._next_normal = 0
        self._quantum = self.params.resolution_N
        self.clipped_readings = 0      # readings beyond the range, read as +-range_N

    def set_noise_std(self, noise_std_N: float) -> None:
        """Change the noise level during a run (e.g. a ROS parameter set)."""
        non_negative("load_cell.noise_std_N", noise_std_N)
        self.params = dataclasses.replace(self.params, noise_std_N=noise_std_N)

    def read(self, force_N: float, t_s: float = 0.0) -> float:
        """The reading at time ``t_s`` of a cell whose (filtered) force is ``force_N``."""
        p = self.params
        # One draw per sample even without noise keeps the stream aligned when
        # the noise level is changed during a run.
        if self._next_normal == len(self._normals):
            self._normals = self._rng.standard_normal(NORMALS_PER_DRAW).tolist()
            self._next_normal = 0
        z = self._normals[self._next_normal]
        self._next_normal += 1
        value = force_N + p.bias_N + p.bias_drift_N_s * t_s + p.noise_std_N * z
        if value > p.range_N or value < -p.range_N:     # (a NaN passes on, as the force it came from)
            value = p.range_N if value > 0.0 else -p.range_N
            self.clipped_readings += 1
        q = self._quantum
        if q > 0.0:
            value = math.floor(value / q + 0.5) * q
        return value
