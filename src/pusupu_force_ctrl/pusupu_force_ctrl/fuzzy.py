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
inference vectorised with numpy (only the rules that fire are evaluated), used to
precompute the surface. :class:`FuzzySurface` holds that surface on ``grid_points``
x ``grid_points`` nodes over [-1, 1]^2, graded towards the set peaks, and evaluates
it per tick by hand-written linear/bilinear interpolation that follows F's kinks (a
few microseconds), clamped to the universe; within ``MAX_ERROR`` = 0.0014 of
direct inference at the default 121 nodes. (A uniform 61 x 61 grid with plain
bilinear interpolation, used before, is off by up to 0.021 near e = 0.317,
ec = 0.650: the kinks of min() cross its cells.)
"""

from __future__ import annotations

import math
from functools import lru_cache

import numpy as np

from pusupu_common.validation import InputError, integer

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
    import skfuzzy as fuzz  # lazy: scikit-fuzzy costs ~1.1 s at import; only this test reference uses it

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
        rows = np.flatnonzero(mu_e[i] > 0.0)
        for j in range(7):
            # only where the rule fires: elsewhere min(0, set) = 0 leaves the max unchanged
            cols = np.flatnonzero(mu_ec[j] > 0.0)
            if rows.size == 0 or cols.size == 0:
                continue
            block = np.ix_(rows, cols)
            strength = np.minimum(mu_e[i][rows][:, None], mu_ec[j][cols][None, :])
            agg[block] = np.maximum(agg[block], np.minimum(strength[:, :, None], out_mf[table[i, j]][None, None, :]))
    # Exact centroid of the piecewise-linear aggregate (as skfuzzy's centroid):
    # per segment [x1, x2] of width h, area h (y1 + y2) / 2 and first moment
    # x1 * area + h^2 (y1 + 2 y2) / 6.
    y1, y2 = agg[:, :, :-1], agg[:, :, 1:]
    h = np.diff(universe)
    area = (0.5 * h * (y1 + y2)).sum(axis=2)
    moment = (universe[:-1] * 0.5 * h * (y1 + y2) + h * h * (y1 + 2.0 * y2) / 6.0).sum(axis=2)
    return moment / area   # partition of unity: some rule fires everywhere, area > 0


#: Grading of the surface nodes inside each 1/3-wide block between set peaks (see
#: :func:`block_node_fractions`); chosen by a dense scan of the interpolation error.
GRADING = 0.65
#: Blocks between set peaks over [-1, 1].
BLOCKS = 6
#: Largest |FuzzySurface(121)(e, ec) - F(e, ec)| over [-1, 1]^2: a scan of the nodes
#: and three points between neighbouring nodes on each axis finds 0.001389 (near
#: e = 0.058, ec = -0.942; 15 points per cell around the worst cells find no more);
#: test_fuzzy checks it on that scan.
MAX_ERROR = 0.0014


def block_node_fractions(cells_per_block: int) -> np.ndarray:
    """Node positions inside one block, as fractions 0..1 of the block: z = g(k/n).

    g(z) = z - GRADING sin(2 pi z) / (2 pi) puts the nodes closer together towards the
    set peaks (g'(0) = 1 - GRADING), where F curves most strongly (its interpolation
    error on a uniform grid peaks in the cells next to the peaks), and is symmetric,
    g(1 - z) = 1 - g(z), so z = 1/2 is a node for even n.
    """
    z = np.arange(cells_per_block + 1) / cells_per_block
    z = z - GRADING * np.sin(2.0 * np.pi * z) / (2.0 * np.pi)
    z = 0.5 * (z + 1.0 - z[::-1])   # exactly symmetric
    z[0], z[-1] = 0.0, 1.0
    return z


def surface_nodes(grid_points: int) -> np.ndarray:
    """The surface's nodes on each axis: the same graded nodes in each of the six blocks."""
    n = (grid_points - 1) // BLOCKS
    z = block_node_fractions(n)
    nodes = np.concatenate([-1.0 + (b + z[:-1]) / 3.0 for b in range(BLOCKS)] + [np.array([1.0])])
    return 0.5 * (nodes - nodes[::-1])   # odd, so the symmetrised surface stays on its nodes


@lru_cache(maxsize=8)
def _cached_surface(grid_points: int) -> tuple[tuple[float, ...], ...]:
    nodes = surface_nodes(grid_points)
    values = surface_grid(nodes, nodes)
    # F is odd (symmetric sets and rules); symmetrise away rounding so F(0, 0) == 0 exactly
    values = 0.5 * (values - values[::-1, ::-1])
    return tuple(tuple(float(v) for v in row) for row in values)


class FuzzySurface:
    """Precomputed control surface of F, interpolated per tick along its kinks.

    Inside each block between neighbouring set peaks (local coordinates s, t in
    [0, 1]) two sets fire per input with memberships (1 - s, s) and (1 - t, t), so the
    rule strengths are mins of those and F has kinks exactly on the lines s = t,
    s = 1 - t, s = 1/2 and t = 1/2. The nodes are the same graded nodes
    (:func:`block_node_fractions`) in every block, ``grid_points - 1`` a multiple of
    12 (an even number of cells per block), so those lines are cell diagonals and
    cell edges: a cell crossed by s = t is split into two triangles along that
    diagonal, a cell crossed by s = 1 - t along the other one, and each triangle is
    interpolated linearly; the other cells bilinearly. F is then smooth inside every
    piece and the error comes from curvature only. Default 121 nodes per axis
    (20 cells per block); the bound on the error is ``MAX_ERROR`` (tested on a dense
    scan). Construction is cached per grid size; inputs outside [-1, 1] are clamped
    (consistent with fuzzification).
    """

    def __init__(self, grid_points: int = 121):
        self.grid_points = integer("fuzzy grid_points", grid_points, low=13, high=1201, where="FuzzySurface")
        if (self.grid_points - 1) % (2 * BLOCKS):
            raise InputError("fuzzy grid_points", grid_points,
                             "1 + a multiple of 12 (an even number of cells between set peaks)", "FuzzySurface")
        n = (self.grid_points - 1) // BLOCKS
        self._n = n
        self._table = _cached_surface(self.grid_points)
        nodes = surface_nodes(self.grid_points)
        self._nodes = tuple(float(x) for x in nodes)
        self._inv_width = tuple(float(1.0 / w) for w in np.diff(nodes))
        z = block_node_fractions(n)
        self._z = tuple(float(v) for v in z)
        # cell of a local coordinate s: lut[int(s * bins)] or the next one (bins finer
        # than the narrowest cell, so a bin holds at most one node)
        self._bins = int(math.ceil(2.0 / float(np.diff(z).min())))
        self._lut = tuple(int(np.searchsorted(z, b / self._bins, side="right") - 1) for b in range(self._bins))

    @property
    def values(self) -> np.ndarray:
        """The surface at the nodes, shape (grid_points, grid_points): [e index, ec index]."""
        return np.array(self._table)

    @property
    def nodes(self) -> np.ndarray:
        return np.array(self._nodes)

    def __call__(self, e_n: float, ec_n: float) -> float:
        """F(e_n, ec_n) interpolated; inputs clamped to [-1, 1]."""
        if e_n < -1.0:
            e_n = -1.0
        elif e_n > 1.0:
            e_n = 1.0
        if ec_n < -1.0:
            ec_n = -1.0
        elif ec_n > 1.0:
            ec_n = 1.0
        # cell of each input (inlined: this runs every tick): block, then the graded
        # node inside the block through the lookup table
        n = self._n
        bins = self._bins
        z = self._z
        u = (e_n + 1.0) * 3.0
        bi = int(u)
        if bi > 5:          # the last block (BLOCKS - 1) holds e = 1
            bi = 5
        su = u - bi
        q = int(su * bins)
        a = self._lut[q if q < bins else bins - 1]
        if a < n - 1 and su >= z[a + 1]:
            a += 1
        v = (ec_n + 1.0) * 3.0
        bj = int(v)
        if bj > 5:
            bj = 5
        sv = v - bj
        q = int(sv * bins)
        b = self._lut[q if q < bins else bins - 1]
        if b < n - 1 and sv >= z[b + 1]:
            b += 1
        i = bi * n + a
        j = bj * n + b
        fu = (e_n - self._nodes[i]) * self._inv_width[i]
        fv = (ec_n - self._nodes[j]) * self._inv_width[j]
        row0 = self._table[i]
        row1 = self._table[i + 1]
        f00 = row0[j]
        f01 = row0[j + 1]
        f10 = row1[j]
        f11 = row1[j + 1]
        if a == b:              # s = t runs along this cell's diagonal
            if fu >= fv:
                return f00 + fu * (f10 - f00) + fv * (f11 - f10)
            return f00 + fv * (f01 - f00) + fu * (f11 - f01)
        if a + b == n - 1:      # s = 1 - t runs along the other diagonal
            if fu + fv <= 1.0:
                return f00 + fu * (f10 - f00) + fv * (f01 - f00)
            return f11 + (1.0 - fu) * (f01 - f11) + (1.0 - fv) * (f10 - f11)
        lo = f00 + fv * (f01 - f00)
        return lo + fu * (f10 + fv * (f11 - f10) - lo)
