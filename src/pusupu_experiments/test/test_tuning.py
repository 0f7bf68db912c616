"""The common force-controller tuning procedure (issue 4 item 4)."""

import math

import numpy as np
import pytest

from pusupu_experiments import tuning
from pusupu_common.validation import InputError


def test_unit_cube_maps_to_the_documented_bounds_in_log_space():
    for name, params in tuning.PARAMETERS.items():
        lo = tuning.gains_from_unit(name, np.zeros(len(params)))
        hi = tuning.gains_from_unit(name, np.ones(len(params)))
        mid = tuning.gains_from_unit(name, np.full(len(params), 0.5))
        for key, low, high in params:
            assert lo[key] == pytest.approx(low, rel=1e-12)
            assert hi[key] == pytest.approx(high, rel=1e-12)
            assert mid[key] == pytest.approx(math.sqrt(low * high), rel=1e-12)   # geometric mean
        # the fixed values ride along with every candidate
        for key, value in tuning.FIXED[name].items():
            assert mid[key] == value


def test_cost_terms_by_hand():
    ref = np.array([100.0, 110.0, 120.0, 130.0])
    force = ref + np.array([2.0, -2.0, 2.0, -2.0])          # |e| = 2 N everywhere
    tau = np.array([0.0, 0.01, 0.0, 0.01])                  # |dtau| = 0.01 N m per tick
    lead = 0.01
    terms = tuning.cost_terms(force, ref, tau, lead)
    assert terms["E6_N"] == pytest.approx(2.0)
    assert terms["R_N"] == pytest.approx(0.01 * 2 * math.pi / lead)
    assert terms["J_N"] == pytest.approx(2.0 + tuning.W_RATE * 0.01 * 2 * math.pi / lead)
    bad = tuning.cost_terms(np.array([1.0, np.nan]), ref[:2], tau[:2], lead)
    assert bad["failed"] and bad["J_N"] == tuning.FAILED_COST


SHORT_TOUR = """
kind: robot
description: the first leg of tuning_waypoints, shortened (test only)
control_rate_hz: 1000
settle_s: 0.1
geometry: default
trajectory:
  type: waypoints
  times_s: [0.0, 0.4]
  poses:
    - [0.0,   0.0,  0.30, 0.0, 0.0,   0.0]
    - [0.02,  0.01, 0.30, 0.0, 0.01,  0.0]
distribution: wls
redundant: true
"""


def test_tuning_runs_end_to_end_and_improves_on_the_start_point(tmp_path):
    # A tiny budget on a short tour (planning the whole 3.4 s tuning trajectory
    # for every candidate would take most of the test's time), and only its
    # first 0.3 s simulated: the start point (centre of the log box), 2 Sobol
    # points, 2 Nelder-Mead runs. The procedure must return a best J strictly
    # below the start's (it can fail: every other point might be worse).
    path = tmp_path / "short_tour.yaml"
    path.write_text(SHORT_TOUR)
    result = tuning.tune("pi", budget=5, n_explore=2, scenario=str(path), duration_s=0.3)
    assert result["n_runs"] == 5 == len(result["log"])
    assert all(np.isfinite(t["J_N"]) for t in result["log"])
    assert result["best"]["J_N"] < result["start"]["J_N"]
    assert result["best"]["J_N"] == min(t["J_N"] for t in result["log"])
    for key, (low, high) in result["bounds"].items():
        assert low <= result["best_gains"][key] <= high


def test_bad_budget_is_refused():
    with pytest.raises(InputError, match="n_explore"):
        tuning.tune("pi", budget=4, n_explore=4, duration_s=0.1)
    with pytest.raises(InputError, match="budget"):
        tuning.tune("pi", budget=1, n_explore=0, duration_s=0.1)
    with pytest.raises(InputError, match="force controller"):
        tuning.gains_from_unit("pid", [0.5])
