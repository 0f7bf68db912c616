import numpy as np
import pytest

from pusupu_dynamics.distribution import Minimax, NonRedundant, WeightedLeastSquares
from pusupu_dynamics.inverse_dynamics import inverse_dynamics, run_trajectory
from pusupu_dynamics.kane import (bias_force, force_matrix, generalized_force, kinetic_energy, mass_matrix,
                                  potential_energy)
from pusupu_dynamics.kinematics import home_pose
from pusupu_dynamics.trajectory import DouCircle



def lagrange_force(geom, q, qd, qdd):
    """d/dt dT/dqd - dT/dq + dV/dq by numerical differentiation, T and V from the body
    velocities and positions (independent of the Kane assembly and of M, h)."""
    h_v, h_t, h_q = 1e-3, 1e-5, 1e-6
    eye = np.eye(6)

    def dT_dqd(qq, vv):   # T is quadratic in qd: the central difference is exact up to rounding
        return np.stack([(kinetic_energy(geom, qq, vv + h_v * e) - kinetic_energy(geom, qq, vv - h_v * e))
                         / (2 * h_v) for e in eye], axis=-1)

    p_plus = dT_dqd(q + qd * h_t + 0.5 * qdd * h_t ** 2, qd + qdd * h_t)
    p_minus = dT_dqd(q - qd * h_t + 0.5 * qdd * h_t ** 2, qd - qdd * h_t)
    dpdt = (p_plus - p_minus) / (2 * h_t)
    dT_dq = np.stack([(kinetic_energy(geom, q + h_q * e, qd) - kinetic_energy(geom, q - h_q * e, qd)) / (2 * h_q)
                      for e in eye], axis=-1)
    dV_dq = np.stack([(potential_energy(geom, q + h_q * e) - potential_energy(geom, q - h_q * e)) / (2 * h_q)
                      for e in eye], axis=-1)
    return dpdt - dT_dq + dV_dq


@pytest.mark.parametrize("form", ["production", "reference"])
def test_kane_matches_lagrange_on_random_states(geom, states, production, form):
    # 40 random states over the workspace with large rates (inertial terms ~ 10-100 N, gravity
    # ~ 1000 N). Numerical-differentiation error: rounding of T (~1 J) over h_v*h_t = 1e-8 gives
    # ~1e-8 N, of V (~500 J) over h_q = 1e-6 gives ~1e-7 N; truncation O(h^2) below that.
    # Tolerance 1e-5 N (Nm): 8 orders below the forces, far above the numerical noise, and a
    # wrong term (e.g. a missing Coriolis term ~ 1 N) would fail it.
    # Production: the compiled kernels (planner and plant); reference: the numpy kane module.
    q, qd, qdd = states(geom, 40, seed=10)
    F = (production.generalized_force(q, qd, qdd) if form == "production"
         else generalized_force(geom, q, qd, qdd))
    FL = lagrange_force(geom, q, qd, qdd)
    assert np.max(np.abs(F - FL)) < 1e-5, np.max(np.abs(F - FL), axis=0)
    # and the check is not vacuous: without gravity the inertial part alone is large
    assert np.max(np.abs(F - bias_force(geom, q, np.zeros_like(qd)))) > 10.0


@pytest.mark.parametrize("form", ["production", "reference"])
def test_mass_matrix_and_bias_reproduce_generalized_force(geom, states, production, form):
    # F' is affine in qdd, so F' = M qdd + h must hold to rounding (1e-9 of ~1e3 N).
    # Production: M and h as the plant gets them, F' as the planner gets it.
    q, qd, qdd = states(geom, 30, seed=11)
    impl = production if form == "production" else None
    M = impl.mass_matrix(q) if impl else mass_matrix(geom, q)
    assert np.allclose(M, np.swapaxes(M, -1, -2), atol=1e-12)
    assert np.all(np.linalg.eigvalsh(M) > 0)
    F = impl.generalized_force(q, qd, qdd) if impl else generalized_force(geom, q, qd, qdd)
    h = impl.bias_force(q, qd) if impl else bias_force(geom, q, qd)
    assert np.allclose(np.einsum("nij,nj->ni", M, qdd) + h, F, atol=1e-9)
    # T = 1/2 qd^T M qd (same body velocities)
    assert np.allclose(0.5 * np.einsum("ni,nij,nj->n", qd, M, qd), kinetic_energy(geom, q, qd), rtol=1e-12)


def _energy_rate(geom, traj, t, h=1e-6):
    def E(tt):
        q, qd, _ = traj.sample(tt)
        return kinetic_energy(geom, q, qd) + potential_energy(geom, q)
    return (E(t + h) - E(t - h)) / (2 * h)


@pytest.mark.parametrize("method", ["wls", "minimax"])
def test_power_balance_on_dou_circle(geom, method):
    # sum_i F_qi l_dot_i (+ M_c gamma_dot, zero here) = d/dt (T + V): internal (null-space)
    # forces do no work. d/dt by central differences (h = 1e-6 s) away from the speed-profile
    # kinks; rounding ~ 1e-16 * 500 J / 1e-6 s = 5e-8 W. Tolerance 1e-5 W against powers of
    # order 10 W (the platform climbs and falls with the sliders' inclination).
    traj = DouCircle(geom)
    t = np.linspace(0.01, traj.duration_s - 0.01, 400)
    t = t[np.min(np.abs(t[:, None] - np.array([traj.ramp_s, traj.duration_s - traj.ramp_s])), axis=1) > 1e-4]
    q, qd, qdd = traj.sample(t)
    res = inverse_dynamics(geom, q, qd, qdd, methods=(method,))
    power = np.sum(res.distributions[method].branch_force_N * res.slider_velocity_m_s, axis=-1)
    dE = _energy_rate(geom, traj, t)
    assert np.max(np.abs(power - dE)) < 1e-5
    assert np.max(np.abs(dE)) > 1e-3   # the check has something to compare


def test_residual_of_g_tau(geom):
    # All three methods satisfy G tau = F' to rounding (forces ~1e3 N: 1e-8 N).
    res = run_trajectory(geom, DouCircle(geom), dt_s=0.01)
    for d in res.distributions.values():
        explicit = np.max(np.abs(np.einsum("nij,nj->ni", res.G, d.tau) - res.F_prime))
        assert explicit < 1e-8 and np.max(d.residual) < 1e-8, d.method
    assert np.all(res.distributions["non_redundant"].branch_force_N[:, 5] == 0.0)


def test_symmetry_at_home(geom):
    # The default geometry is 3-fold symmetric with mirror pairs, so at the centred home pose at
    # rest every branch is equivalent: WLS (and minimax) forces are equal and the constraint
    # torque is zero (rounding tolerance 1e-9 N). Production path (what the planner plans).
    q = home_pose(geom)
    res = inverse_dynamics(geom, q, np.zeros(6), np.zeros(6), methods=("wls", "minimax"))
    F = res.F_prime
    for r in res.distributions.values():
        assert np.allclose(r.branch_force_N, r.branch_force_N[0], atol=1e-9)
        assert abs(r.constraint_torque_Nm) < 1e-9
    # and the six share what the platform side must carry in z (sum of z rows of J_A is 6)
    assert np.isclose(r.branch_force_N.sum(), F[2], rtol=1e-12)


def _explicit_wls(G, F, w):
    Wi = np.diag(1 / w)
    return np.einsum("ij,njk,nk->ni", Wi, np.swapaxes(G, -1, -2),
                     np.linalg.solve(G @ Wi @ np.swapaxes(G, -1, -2), F[..., None])[..., 0])


def test_wls_equals_explicit_formula_and_minimax_is_optimal(geom, states):
    q, qd, qdd = states(geom, 25, seed=12)
    G = force_matrix(geom, q)
    F = generalized_force(geom, q, qd, qdd)
    w = np.array([1.0, 2.0, 0.5, 1.0, 3.0, 1.0, 0.1])
    # weights exist in the reference only; production plans with W = I
    r = WeightedLeastSquares(weights=w).distribute(G, F)
    assert np.allclose(r.tau, _explicit_wls(G, F, w), atol=1e-9)
    # production (W = I, and minimax) against the explicit formula and a brute-force search
    res = inverse_dynamics(geom, q, qd, qdd, methods=("wls", "minimax"))
    G, F = res.G, res.F_prime
    wls, mm = res.distributions["wls"], res.distributions["minimax"]
    assert np.allclose(wls.tau, _explicit_wls(G, F, np.ones(7)), atol=1e-9)
    peak = np.max(np.abs(mm.branch_force_N), axis=-1)
    assert np.all(peak <= np.max(np.abs(wls.branch_force_N), axis=-1) + 1e-9)
    # brute force over the null-space line: no t on a fine grid does better (tolerance 1e-9 N)
    from pusupu_dynamics.distribution import null_vector
    n = null_vector(G)
    grid = np.linspace(-2000, 2000, 40001)
    vals = np.max(np.abs(mm.tau[:, None, :6] + grid[None, :, None] * n[:, None, :6]), axis=-1)
    assert np.all(peak <= vals.min(axis=1) + 1e-9)
    assert np.all(np.abs(vals.min(axis=1) - peak) < 0.2)   # grid step 0.1 x |n| <= 1: within 0.2 N


@pytest.mark.parametrize("form", ["production", "reference"])
def test_minimax_with_limits(geom, states, form):
    q, qd, qdd = states(geom, 10, seed=13)
    G = force_matrix(geom, q)
    F = generalized_force(geom, q, qd, qdd)

    def minimax(limits=None):
        if form == "reference":
            return Minimax(force_limits_N=limits).distribute(G, F)
        return inverse_dynamics(geom, q, qd, qdd, methods=("minimax",), force_limits_N=limits).distributions["minimax"]

    free = minimax()
    # a generous limit does not change the answer; a tight limit on branch 1 is respected
    same = minimax([5000.0] * 6)
    assert np.allclose(same.tau, free.tau)
    lim1 = 0.9 * np.min(np.abs(free.branch_force_N[:, 0]))
    lims = [lim1, 5000, 5000, 5000, 5000, 5000]
    r = minimax(lims)
    assert np.all(np.abs(r.branch_force_N[:, 0]) <= lim1 + 1e-9)
    assert not np.allclose(r.tau, free.tau)   # the limit is active
    assert np.max(r.residual) < 1e-8


@pytest.mark.parametrize("form", ["production", "reference"])
def test_single_external_wrench_applies_to_every_sample(geom, production, form):
    """A (6,) wrench with a batch of states equals the same wrench tiled per sample."""
    F = production.generalized_force if form == "production" else (
        lambda *a, **k: generalized_force(geom, *a, **k))
    q = np.tile(home_pose(geom), (3, 1))
    q[:, 0] += [0.0, 0.01, 0.02]
    z = np.zeros_like(q)
    w = np.array([10.0, -5.0, 30.0, 1.0, 2.0, -0.5])
    one = F(q, z, z, external_wrench=w)
    tiled = F(q, z, z, external_wrench=np.tile(w, (3, 1)))
    assert np.array_equal(one, tiled)
    assert not np.allclose(one, F(q, z, z))
