"""The fuzzy map F: rule base, direct inference vs scikit-fuzzy, surface interpolation."""

import numpy as np
import pytest

from pusupu_common.validation import InputError
from pusupu_force_ctrl.fuzzy import (MAX_ERROR, FuzzySurface, direct_inference, rule_table, surface_grid,
                                     surface_nodes)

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
    err = _interp_error(121, pts, direct)
    assert err < MAX_ERROR
    # and it is interpolation error: a coarser grid is worse
    assert _interp_error(61, pts, direct) > err


def test_surface_is_odd_and_symmetric_like_F():
    # F(-e, -ec) = -F(e, ec) and F(e, ec) = F(ec, e); the interpolant keeps both, which
    # lets the dense scan below cover only e >= 0
    s = FuzzySurface()
    for a, b in RNG.uniform(-1.1, 1.1, (2000, 2)):
        assert abs(s(a, b) + s(-a, -b)) < 1e-12
        assert abs(s(a, b) - s(b, a)) < 1e-12


def test_surface_error_bound_on_a_dense_scan():
    # The bound in the docs (MAX_ERROR) on a scan that finds the worst case: every node
    # and 3 points between neighbouring nodes on each axis (F is smooth inside each
    # interpolation piece, so the error is too; 15 points per cell around the worst
    # cells find no larger error), over |ec| <= e only: by oddness and symmetry (test
    # above, to 1e-12) every other point has the error of one there. The reference is
    # the vectorised inference, equal to scikit-fuzzy's to 1e-9 (test above).
    s = FuzzySurface()
    nodes = surface_nodes(s.grid_points)
    between = (nodes[:-1, None] + np.arange(1, 4)[None, :] / 4.0 * np.diff(nodes)[:, None]).ravel()
    ec = np.sort(np.concatenate([nodes, between]))
    e = ec[ec >= 0.0]
    worst, scanned = 0.0, 0
    for k in range(0, e.size, 40):
        rows = e[k:k + 40]
        cols = ec[np.abs(ec) <= rows[-1]]             # |ec| <= e for each row, and a little more
        ref = surface_grid(rows, cols)
        got = np.array([[s(a, b) for b in cols] for a in rows])
        worst = max(worst, float(np.max(np.abs(got - ref))))
        scanned += int(np.sum(np.abs(cols)[None, :] <= rows[:, None]))
    assert scanned == sum(int(np.sum(np.abs(ec) <= a)) for a in e)     # the whole |ec| <= e wedge
    assert worst < MAX_ERROR
    # the bound is tight (the documented number is the measured worst case, rounded up)
    assert worst > 0.95 * MAX_ERROR


def test_surface_exact_at_nodes_and_clamped():
    s = FuzzySurface()
    nodes = s.nodes
    for i, j in [(0, 0), (30, 30), (17, 44), (60, 3)]:
        assert s(nodes[i], nodes[j]) == pytest.approx(direct_inference(nodes[i], nodes[j]), abs=1e-12)
    assert s(5.0, -7.0) == s(1.0, -1.0)
    assert s(0.0, 0.0) == pytest.approx(0.0, abs=1e-12)


def test_surface_odd_sign_consistent_not_monotone():
    s = FuzzySurface()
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
    with pytest.raises(InputError, match="multiple of 12"):
        FuzzySurface(31)    # the kinks between set peaks would not fall on cell diagonals
