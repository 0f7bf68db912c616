"""The production kernels (pusupu_dynamics.fast: the planner's and the plant's code)
against the vectorised numpy reference (kinematics, kane, distribution).

Tolerance: both paths evaluate the same equations in a different order of floating-point
operations, so they agree to ~1e-15 relative to the largest entry of each quantity
(measured: <= 1e-13 N on forces of ~1e3 N). We require 1e-9 relative to the largest
entry of the reference quantity: six orders above rounding, while any wrong or missing
term (inertial terms are >= 1e-3 of the gravity load on these states) fails it.
"""

import subprocess
import sys
import textwrap

import numpy as np
import pytest

from pusupu_common.validation import InputError
from pusupu_dynamics import fast, kane, kinematics
from pusupu_dynamics.distribution import METHODS, Minimax, condition_numbers, minimax_parameter
from pusupu_dynamics.geometry import RECORD_DTYPE

RTOL = 1e-9
N_STATES = 60


@pytest.fixture(scope="module")
def warm(geom):
    """Every kernel compiled (or loaded from the cache) once per module."""
    fast.warm(geom, kinematics.home_pose(geom))


@pytest.fixture(scope="module")
def samples(geom, states):
    return states(geom, N_STATES, seed=20)


def close(fast_value, ref_value):
    ref_value = np.asarray(ref_value)
    scale = np.max(np.abs(ref_value))
    assert scale > 0.0
    err = np.max(np.abs(np.asarray(fast_value) - ref_value))
    assert err <= RTOL * scale, f"error {err:.3g} against scale {scale:.3g}"


def test_geometry_record_fields(geom):
    rec = geom.record
    assert rec.dtype == RECORD_DTYPE and rec.shape == (1,) and not rec.flags.writeable
    for name in RECORD_DTYPE.names:
        assert np.array_equal(rec[name][0], getattr(geom, name)), name
    assert geom.record is rec   # built once per Geometry


def test_mechanism_kernels_match_reference(geom, warm, samples):
    q, qd, qdd = samples
    ref = {"s": kinematics.inverse_kinematics(geom, q), "J": kinematics.slider_jacobian(geom, q),
           "G": kane.force_matrix(geom, q), "M": kane.mass_matrix(geom, q), "h": kane.bias_force(geom, q, qd),
           "F": kane.generalized_force(geom, q, qd, qdd)}
    wrench = np.array([30.0, -20.0, 50.0, 4.0, -6.0, 2.5])
    # (the reference needs the wrench per sample: a single (6,) wrench does not broadcast over a batch)
    F_w = kane.generalized_force(geom, q, qd, qdd, external_wrench=np.tile(wrench, (q.shape[0], 1)))
    sol = fast.solve(geom, q, qd, qdd, methods=())
    sol_w = fast.solve(geom, q, qd, qdd, methods=(), external_wrench=wrench)
    close(sol.slider_m, ref["s"])
    close(sol.G, ref["G"])
    close(sol.F_prime, ref["F"])
    close(sol_w.F_prime, F_w)
    close(sol.slider_velocity_m_s, np.einsum("nij,nj->ni", ref["J"], qd))
    for k in range(q.shape[0]):
        terms = fast.plant_terms(geom, q[k], qd[k])
        assert isinstance(terms, fast.PlantTerms)
        for got, key in ((terms.slider_m, "s"), (terms.J_A, "J"), (terms.M, "M"), (terms.h, "h"), (terms.G, "G")):
            close(got, ref[key][k])
        assert np.array_equal(terms.M, terms.M.T)
    # the comparison is not vacuous: the velocity/acceleration terms are far above the tolerance
    assert np.min(np.max(np.abs(ref["F"] - kane.bias_force(geom, q, np.zeros_like(qd))), axis=-1)) > 1.0


def test_solve_matches_reference_distributions(geom, warm, samples):
    q, qd, qdd = samples
    G, F = kane.force_matrix(geom, q), kane.generalized_force(geom, q, qd, qdd)
    sol = fast.solve(geom, q, qd, qdd)
    for method, dist in METHODS.items():
        ref = dist().distribute(G, F)
        close(sol.tau[method], ref.tau)
        assert np.all(np.abs(sol.condition_number[method] - ref.condition_number) <= RTOL * ref.condition_number)
        assert np.max(sol.residual[method]) < 1e-9 and np.max(ref.residual) < 1e-9
    assert np.all(sol.tau["non_redundant"][:, 5] == 0.0)
    # the batch shape is kept
    sol2 = fast.solve(geom, q[:6].reshape(2, 3, 6), qd[:6].reshape(2, 3, 6), qdd[:6].reshape(2, 3, 6))
    assert sol2.tau["wls"].shape == (2, 3, 7) and sol2.G.shape == (2, 3, 6, 7)
    close(sol2.tau["minimax"].reshape(6, 7), sol.tau["minimax"][:6])


def test_distribution_kernels_and_minimax_with_limits(geom, warm, samples):
    q, qd, qdd = samples
    G = kane.force_matrix(geom, q)
    F = kane.generalized_force(geom, q, qd, qdd)
    free = Minimax().distribute(G, F)
    cond = condition_numbers(G)
    # a tight limit on branch 1 (as test_kane.test_minimax_with_limits) moves the answer
    lim = np.full(6, 5000.0)
    lim[0] = 0.9 * np.min(np.abs(free.branch_force_N[:, 0]))
    limited = Minimax(force_limits_N=lim).distribute(G, F)
    moved = 0
    for k in range(q.shape[0]):
        tau, ok, best = fast.minimax_tau_kernel(G[k], F[k], np.full(6, np.inf))
        assert ok
        close(tau, free.tau[k])
        assert abs(best - np.max(np.abs(free.branch_force_N[k]))) <= RTOL * best
        tau_l, ok, _ = fast.minimax_tau_kernel(G[k], F[k], lim)
        assert ok
        close(tau_l, limited.tau[k])
        assert abs(tau_l[0]) <= lim[0] * (1 + 1e-12)
        moved += not np.allclose(tau_l, tau)
        assert abs(fast.condition_number_kernel(G[k]) - cond[k]) <= RTOL * cond[k]
        # minimax parameter on raw data (not only through tau): same t as the reference
        a, b = free.tau[k, :6], np.linspace(-1.0, 1.0, 6) + 0.1 * k
        t_ref = float(minimax_parameter(a, b))
        t_fast, f_fast = fast.minimax_parameter_kernel(a, b)
        assert abs(t_fast - t_ref) <= RTOL * max(1.0, abs(t_ref))
        assert f_fast == np.max(np.abs(a + t_fast * b))
    assert moved > 0   # the limit is active on some samples
    sol = fast.solve(geom, q, qd, qdd, methods=("minimax",), force_limits_N=lim)
    close(sol.tau["minimax"], limited.tau)


def test_condition_number_of_singular_and_scaled_matrices():
    # diagonal G: cond is the ratio of the extreme entries; a zero row makes it infinite
    G = np.zeros((6, 7))
    G[np.arange(6), np.arange(6)] = [1.0, 2.0, 3.0, 4.0, 5.0, 50.0]
    assert abs(fast.condition_number_kernel(G) - 50.0) < 1e-12
    G[5, 5] = 0.0
    assert fast.condition_number_kernel(G) == np.inf


def _same_error(production_call, reference_call):
    """Both calls raise an InputError with the same message; returns it."""
    with pytest.raises(InputError) as got:
        production_call()
    with pytest.raises(InputError) as ref:
        reference_call()
    assert str(got.value) == str(ref.value)
    return str(got.value)


def test_bad_input_is_refused_like_the_reference(geom, warm):
    h = kinematics.home_pose(geom)
    z = np.zeros(6)
    bad = h.copy()
    bad[4] = np.nan
    assert "finite" in _same_error(lambda: fast.solve(geom, bad, z, z),
                                   lambda: kane.generalized_force(geom, bad, z, z))
    assert "qdd" in _same_error(lambda: fast.solve(geom, h, z, [0, 0, np.inf, 0, 0, 0]),
                                lambda: kane.generalized_force(geom, h, z, [0, 0, np.inf, 0, 0, 0]))
    high = h + [0, 0, 0.2, 0, 0, 0]
    msg = _same_error(lambda: fast.solve(geom, high, z, z), lambda: kinematics.inverse_kinematics(geom, high))
    assert "slider 1 height" in msg and "stroke [-0.15, 0.15]" in msg
    far = np.stack([h, h + [0.5, 0, 0, 0, 0, 0]])
    assert "cannot reach its rail at sample 1" in _same_error(
        lambda: fast.solve(geom, far, np.zeros((2, 6)), np.zeros((2, 6)), methods=("minimax",)),
        lambda: kinematics.inverse_kinematics(geom, far))
    G, F = kane.force_matrix(geom, h), kane.generalized_force(geom, h, z, z)
    for method, dist in METHODS.items():   # any G has cond >= 1: a limit of 1 refuses it
        msg = _same_error(lambda: fast.solve(geom, h, z, z, methods=(method,), condition_number_max=1.0),
                          lambda: dist(condition_number_max=1.0).distribute(G, F))
        assert "condition_number_max = 1" in msg
    msg = _same_error(lambda: fast.solve(geom, h, z, z, methods=("minimax",), force_limits_N=[1.0] * 6),
                      lambda: Minimax(force_limits_N=[1.0] * 6).distribute(G, F))
    assert "admit a distribution" in msg
    with pytest.raises(InputError, match="shape"):
        fast.solve(geom, np.zeros((2, 6)), z, z)
    with pytest.raises(InputError, match="distribution method"):
        fast.solve(geom, h, z, z, methods=("lsq",))
    # lists are accepted and give the same as arrays
    tau = fast.solve(geom, list(h), [0] * 6, [0] * 6, methods=("wls",)).tau["wls"]
    assert np.array_equal(tau, fast.solve(geom, h, z, z, methods=("wls",)).tau["wls"])


def test_plant_kernels_do_not_raise_out_of_reach(geom, warm):
    # the plant checks for itself: out of reach gives non-finite Jacobian rows, no exception
    q = kinematics.home_pose(geom) + [0.5, 0, 0, 0, 0, 0]
    terms = fast.plant_terms(geom, q, np.zeros(6))
    assert not np.all(np.isfinite(terms.J_A))


def test_fresh_process_loads_compiled_kernels_from_cache(geom, warm):
    # the module fixture compiled (and so cached) every kernel; a new interpreter must load
    # them from numba's cache without compiling, and get the same numbers.
    code = textwrap.dedent("""
        import numpy as np
        from pusupu_dynamics import fast
        from pusupu_dynamics.geometry import Geometry, home_pose
        g = Geometry.default(); q = home_pose(g); z = np.zeros(6)
        out = fast.plant_terms(g, q, z)
        tau = fast.solve(g, q, z, z, methods=("minimax",)).tau["minimax"]
        kernels = (fast.plant_terms_kernel, fast.solve_kernel)
        hits = sum(sum(k.stats.cache_hits.values()) for k in kernels)
        misses = sum(sum(k.stats.cache_misses.values()) for k in kernels)
        print(hits, misses, repr(float(out.h[2])), repr(float(tau[0])))
    """)
    run = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert run.returncode == 0, run.stderr
    hits, misses, h2, tau0 = run.stdout.split()
    assert int(hits) >= 2 and int(misses) == 0
    z = np.zeros(6)
    q = kinematics.home_pose(geom)
    assert float(h2) == fast.plant_terms(geom, q, z).h[2]
    assert float(tau0) == fast.solve(geom, q, z, z, methods=("minimax",)).tau["minimax"][0]


def test_production_code_does_not_use_the_reference():
    # The planner, the trajectory and geometry checks and the plant run on the compiled
    # kernels alone: in a fresh interpreter, planning a run and stepping the plant must not
    # import the numpy reference modules (nor make geometry import kinematics).
    code = textwrap.dedent("""
        import sys
        import numpy as np
        from pusupu_dynamics.geometry import Geometry, home_pose
        assert "pusupu_dynamics.kinematics" not in sys.modules
        from pusupu_dynamics.planner import plan_setpoints
        from pusupu_dynamics.trajectory import DouCircle
        from pusupu_plant_sim.plant import Plant
        g = Geometry.default()
        table = plan_setpoints(g, DouCircle(g), 0.01)
        plant = Plant(g, table.pose[0], 0.001, initial_branch_force_6_N=float(table.branch_force_N[0, 5]))
        plant.measure()
        plant.step(np.zeros(5), 0.0)
        print(sorted(m for m in sys.modules if m in ("pusupu_dynamics.kane", "pusupu_dynamics.kinematics")))
    """)
    run = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300)
    assert run.returncode == 0, run.stderr
    assert run.stdout.split() == ["[]"]
