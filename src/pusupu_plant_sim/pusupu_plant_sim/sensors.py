"""Sensors of the rig: motor encoders and the branch-6 load cell (no ROS).

The encoder is on the motor (semi-closed loop, as on a PMAC axis): it sees the
screw nut, not the slider behind the branch compliance. Its reading is reported
in slider units, angle * lead / (2 pi), quantised to one count.

The load cell sits in branch 6 and measures the branch force (tension and
compression) with Gaussian noise (seeded, so a run is reproducible), a bias and
a resolution.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from pusupu_common.validation import finite, integer, non_negative, positive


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


def encoder_reading_m(nut_position_m: np.ndarray, params: EncoderParams, lead_m=None) -> np.ndarray:
    """Quantise the nut position to whole encoder counts, in metres. ``lead_m`` (one per
    axis, or one for all) is the screw the encoder's motor turns; default ``params.lead_m``."""
    res = params.resolution_m if lead_m is None else np.asarray(lead_m) / params.counts_per_rev
    return np.round(np.asarray(nut_position_m) / res) * res


@dataclass(frozen=True)
class LoadCellParams:
    """Branch-6 load cell: ``noise_std_N`` Gaussian noise, ``bias_N``, ``resolution_N``."""

    noise_std_N: float = 0.0
    bias_N: float = 0.0
    resolution_N: float = 0.01
    seed: int = 1

    def __post_init__(self):
        object.__setattr__(self, "noise_std_N", non_negative("load_cell.noise_std_N", self.noise_std_N))
        object.__setattr__(self, "bias_N", finite("load_cell.bias_N", self.bias_N))
        object.__setattr__(self, "resolution_N", non_negative("load_cell.resolution_N", self.resolution_N))
        object.__setattr__(self, "seed", integer("load_cell.seed", self.seed, low=0))


class LoadCell:
    """Noisy, biased, quantised reading of one branch force."""

    def __init__(self, params: LoadCellParams):
        self.params = params
        self._rng = np.random.default_rng(params.seed)

    def reset(self) -> None:
        self._rng = np.random.default_rng(self.params.seed)

    def set_noise_std(self, noise_std_N: float) -> None:
        """Change the noise level during a run (e.g. a ROS parameter set)."""
        non_negative("load_cell.noise_std_N", noise_std_N)
        self.params = LoadCellParams(noise_std_N, self.params.bias_N, self.params.resolution_N,
                                     self.params.seed)

    def read(self, force_N: float) -> float:
        p = self.params
        # One draw per sample even without noise keeps the stream aligned when
        # the noise level is changed during a run.
        z = self._rng.standard_normal()
        value = force_N + p.bias_N + p.noise_std_N * z
        if p.resolution_N > 0.0:
            value = math.floor(value / p.resolution_N + 0.5) * p.resolution_N
        return value
