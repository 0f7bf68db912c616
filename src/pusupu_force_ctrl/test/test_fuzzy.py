"""The fuzzy map F: rule base, direct inference vs scikit-fuzzy, surface interpolation."""

import numpy as np
import pytest

from pusupu_common.validation import InputError
from pusupu_force_ctrl.fuzzy import FuzzySurface, direct_inference, rule_table, surface_grid

RNG = np.random.default_rng(20261212)


def test_rule_table_is_diagonal_pd_type():
    t = rule_table()
    assert t[3, 3] == 3                     # ZO, ZO -> ZO
    assert t[0, 0] == 0 and t[6, 6] == 6    # NB, NB -> NB; PB, PB -> PB
    assert t[4, 2] == 3                     # PS, NS -> ZO
    assert np.all(t == t.T)                 # e and ec symmetric
    assert np.all(np.diff(t, axis=0) >= 0) and np.all(np.diff(t, axis=1) >= 0)


def test_vectorised_inference_equals_skfuzzy_direct():
    pts = RNG.uniform(-1.2, 1.2, (40, 2))
    direct = np.array([direct_inference(a, b) for a, b in pts])
    vec = np.array([surface_grid([a], [b])[0, 0] for a, b in pts])
    # same membership functions, same exact piecewise-linear centroid: only rounding differs
    assert np.max(np.abs(vec - direct)) < 1e-9


def _interp_error(grid_points, pts, direct):
    s = FuzzySurface(grid_points)
    return np.max(np.abs(np.array([s(a, b) for a, b in pts]) - direct))


def test_surface_matches_direct_inference_on_random_points():
    # 300 random points, some outside the universe (clamped in both paths)
    pts = RNG.uniform(-1.3, 1.3, (300, 2))
    direct = np.array([direct_inference(a, b) for a, b in pts])
    err61 = _interp_error(61, pts, direct)
    # Tolerance 0.01 (1 % of the universe, about 1.1 % of F's range +-0.89): bilinear
    # interpolation is exact on planes, so the error comes from the kinks of min() that
    # lie inside cells of width 1/30; measured about 0.007.
    assert err61 < 0.01
    # and it is interpolation error: a coarser grid is worse
    assert _interp_error(31, pts, direct) > err61


def test_surface_exact_at_nodes_and_clamped():
    s = FuzzySurface(61)
    nodes = s.nodes
    for i, j in [(0, 0), (30, 30), (17, 44), (60, 3)]:
        assert s(nodes[i], nodes[j]) == pytest.approx(direct_inference(nodes[i], nodes[j]), abs=1e-12)
    assert s(5.0, -7.0) == s(1.0, -1.0)
    assert s(0.0, 0.0) == pytest.approx(0.0, abs=1e-12)


def test_surface_odd_sign_consistent_not_monotone():
    s = FuzzySurface(61)
    v, x = s.values, s.nodes
    assert np.array_equal(v, -v[::-1, ::-1])              # F(-e, -ec) = -F(e, ec)
    quadrant = (x[:, None] >= 0) & (x[None, :] >= 0)
    assert np.all(v[quadrant] >= 0.0)                     # sign of the quadrant
    assert 0.8 < v.max() < 1.0                            # centroid of a clipped edge set
    # Mamdani min/max + centroid is not monotone: pin the size of the dips we found
    dip = -min(np.diff(v, axis=0).min(), np.diff(v, axis=1).min())
    assert 0.0 < dip < 0.02


def test_bad_grid():
    with pytest.raises(InputError, match="grid_points"):
        FuzzySurface(3)
