"""The fuzzy map F of Wen et al. eq. 24 and its precomputed control surface.

``delta_u = K_u * F[K_e * e, K_ec * ec]`` (eq. 24). The scaling by K_e, K_ec, K_u
belongs to the controllers (:mod:`.fuzzy_pid`, :mod:`.fofpid`); this module is
the normalised map F: [-1, 1] x [-1, 1] -> [-1, 1], defined once:

* **Fuzzification**: 7 triangular sets per input, NB NM NS ZO PS PM PB, with
  peaks at -1, -2/3, -1/3, 0, 1/3, 2/3, 1 and feet at the neighbouring peaks
  (a partition of unity: memberships sum to 1 everywhere). Inputs are clamped
  to [-1, 1] first, so beyond the universe NB / PB hold with membership 1.
* **Rule base**: the usual diagonal PD-type table (Macvicar-Whelan): with set
  indices i (e) and j (ec) in -3..3, the rule ``IF e is A_i AND ec is B_j THEN
  du is C_sat(i + j)``, sat clamping to -3..3. 49 rules; e.g.
  ``NB, NB -> NB``, ``ZO, ZO -> ZO``, ``PS, NS -> ZO``, ``PM, PB -> PB``.
* **Inference**: Mamdani: AND = min, implication = min (clipping), aggregation = max.
* **Defuzzification**: centroid of the aggregated output set over the output
  universe [-1, 1], sampled at ``OUTPUT_POINTS`` points and taken as piecewise
  linear between them (skfuzzy's centroid), with the same 7 triangular sets.

Properties (tested): F is odd, F(0, 0) = 0, F has the sign of its quadrant
(e, ec >= 0 -> F >= 0), and it spans about +-0.89. It is *not* monotone: the
min/max-centroid combination gives small dips (about 0.012, found near
|e_n| = 0.8); a known property of Mamdani min/max inference, kept as is. (The centroid of a
  clipped edge triangle lies inside the universe, so F spans about +-0.8, not +-1.)

:func:`direct_inference` evaluates one point with scikit-fuzzy's membership and
defuzzification functions (the reference, slow); :func:`surface_grid` is the same
inference vectorised with numpy, used to precompute the surface. :class:`FuzzySurface`
holds that surface on a regular grid of ``grid_points`` x ``grid_points`` nodes
over [-1, 1]^2 and evaluates it per tick by hand-written bilinear interpolation
(a few microseconds), clamped to the universe.
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np

from pusupu_common.validation import integer

SET_NAMES = ("NB", "NM", "NS", "ZO", "PS", "PM", "PB")
#: Peaks of the 7 triangular sets on the normalised universe [-1, 1].
PEAKS = tuple(i / 3.0 for i in range(-3, 4))
#: Samples of the output universe used by the centroid.
OUTPUT_POINTS = 601


def rule_table() -> np.ndarray:
    """7 x 7 table of output set indices 0..6: row = set of e, column = set of ec."""
    i = np.arange(7)[:, None] - 3
    j = np.arange(7)[None, :] - 3
    return np.clip(i + j, -3, 3) + 3


def _triangles_abc() -> list[tuple[float, float, float]]:
    """(foot, peak, foot) of each set; the edge sets have their outer foot at the peak."""
    abc = []
    for m, c in enumerate(PEAKS):
        a = PEAKS[m - 1] if m > 0 else c
        b = PEAKS[m + 1] if m < 6 else c
        abc.append((a, c, b))
    return abc


def _memberships(x: np.ndarray) -> np.ndarray:
    """Membership of each (clamped) x in the 7 sets, shape (7, *x.shape); vectorised trimf."""
    x = np.clip(x, -1.0, 1.0)
    out = np.empty((7,) + x.shape)
    for m, (a, c, b) in enumerate(_triangles_abc()):
        left = np.ones_like(x) if c == a else (x - a) / (c - a)
        right = np.ones_like(x) if b == c else (b - x) / (b - c)
        out[m] = np.clip(np.minimum(left, right), 0.0, 1.0)
    return out


def output_universe() -> np.ndarray:
    return np.linspace(-1.0, 1.0, OUTPUT_POINTS)


def direct_inference(e_n: float, ec_n: float) -> float:
    """F(e_n, ec_n) by Mamdani min/max inference and centroid, with scikit-fuzzy's functions.

    The reference the surface is tested against; about a millisecond per call.
    """
    import skfuzzy as fuzz

    universe = output_universe()
    abc = _triangles_abc()
    out_mf = [fuzz.trimf(universe, list(t)) for t in abc]
    e_n = min(max(e_n, -1.0), 1.0)
    ec_n = min(max(ec_n, -1.0), 1.0)
    mu_e = [fuzz.trimf(np.array([e_n]), list(t))[0] for t in abc]
    mu_ec = [fuzz.trimf(np.array([ec_n]), list(t))[0] for t in abc]
    table = rule_table()
    aggregated = np.zeros_like(universe)
    for i in range(7):
        for j in range(7):
            strength = min(mu_e[i], mu_ec[j])
            if strength > 0.0:
                aggregated = np.fmax(aggregated, np.fmin(strength, out_mf[table[i, j]]))
    return float(fuzz.defuzz(universe, aggregated, "centroid"))


def surface_grid(e_n: np.ndarray, ec_n: np.ndarray) -> np.ndarray:
    """F on the outer product of the sample vectors e_n and ec_n, shape (len(e_n), len(ec_n)).

    Same inference as :func:`direct_inference`, vectorised.
    """
    universe = output_universe()
    out_mf = _memberships(universe)                         # (7, U)
    mu_e = _memberships(np.asarray(e_n, dtype=float))       # (7, E)
    mu_ec = _memberships(np.asarray(ec_n, dtype=float))     # (7, C)
    table = rule_table()
    agg = np.zeros((mu_e.shape[1], mu_ec.shape[1], universe.size))
    for i in range(7):
        for j in range(7):
            strength = np.minimum(mu_e[i][:, None], mu_ec[j][None, :])    # (E, C)
            np.maximum(agg, np.minimum(strength[:, :, None], out_mf[table[i, j]][None, None, :]), out=agg)
    # Exact centroid of the piecewise-linear aggregate (as skfuzzy's centroid):
    # per segment [x1, x2] of width h, area h (y1 + y2) / 2 and first moment
    # x1 * area + h^2 (y1 + 2 y2) / 6.
    y1, y2 = agg[:, :, :-1], agg[:, :, 1:]
    h = np.diff(universe)
    area = (0.5 * h * (y1 + y2)).sum(axis=2)
    moment = (universe[:-1] * 0.5 * h * (y1 + y2) + h * h * (y1 + 2.0 * y2) / 6.0).sum(axis=2)
    return moment / area   # partition of unity: some rule fires everywhere, area > 0


@lru_cache(maxsize=8)
def _cached_surface(grid_points: int) -> tuple[tuple[float, ...], ...]:
    nodes = np.linspace(-1.0, 1.0, grid_points)
    values = surface_grid(nodes, nodes)
    # F is odd (symmetric sets and rules); symmetrise away rounding so F(0, 0) == 0 exactly
    values = 0.5 * (values - values[::-1, ::-1])
    return tuple(tuple(float(v) for v in row) for row in values)


class FuzzySurface:
    """Precomputed control surface of F with bilinear interpolation per tick.

    The surface is sampled on ``grid_points`` x ``grid_points`` equally spaced
    nodes over [-1, 1]^2 (default 61: spacing 1/30, so every set peak, where the
    memberships have kinks, is a node; the kinks of min() inside a cell are
    not, and they set the interpolation error, see the tests). Construction is cached per grid size.
    Inputs outside [-1, 1] are clamped (consistent with fuzzification).
    """

    def __init__(self, grid_points: int = 61):
        self.grid_points = integer("fuzzy grid_points", grid_points, low=7, high=1001, where="FuzzySurface")
        self._table = _cached_surface(self.grid_points)
        self._step = 2.0 / (self.grid_points - 1)
        self._inv_step = 1.0 / self._step
        self._last = self.grid_points - 2   # last cell index

    @property
    def values(self) -> np.ndarray:
        """The surface at the nodes, shape (grid_points, grid_points): [e index, ec index]."""
        return np.array(self._table)

    @property
    def nodes(self) -> np.ndarray:
        return np.linspace(-1.0, 1.0, self.grid_points)

    def __call__(self, e_n: float, ec_n: float) -> float:
        """F(e_n, ec_n) by bilinear interpolation; inputs clamped to [-1, 1]."""
        if e_n < -1.0:
            e_n = -1.0
        elif e_n > 1.0:
            e_n = 1.0
        if ec_n < -1.0:
            ec_n = -1.0
        elif ec_n > 1.0:
            ec_n = 1.0
        u = (e_n + 1.0) * self._inv_step
        v = (ec_n + 1.0) * self._inv_step
        i = int(u)
        j = int(v)
        if i > self._last:
            i = self._last
        if j > self._last:
            j = self._last
        fu = u - i
        fv = v - j
        row0 = self._table[i]
        row1 = self._table[i + 1]
        a = row0[j] + fv * (row0[j + 1] - row0[j])
        b = row1[j] + fv * (row1[j + 1] - row1[j])
        return a + fu * (b - a)

