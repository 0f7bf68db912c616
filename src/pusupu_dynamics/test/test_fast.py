"""The single-sample numba kernels (pusupu_dynamics.fast) against the vectorized reference.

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
from pusupu_dynamics.distribution import Minimax, condition_numbers, minimax_parameter
from pusupu_dynamics.inverse_dynamics import inverse_dynamics

RTOL = 1e-9
N_STATES = 60


@pytest.fixture(scope="module")
def pg(geom):
    """Packed geometry, with every kernel compiled (or loaded from the cache) once per module."""
    p = fast.pack(geom)
    q = kinematics.home_pose(geom)
    z = np.zeros(6)
    fast.plant_terms(p, q, z)
    for f in (fast.slider_heights, fast.slider_jacobian, fast.force_matrix, fast.mass_matrix):
        f(p, q)
    fast.bias_force(p, q, z)
    fast.generalized_force(p, q, z, z)
    for m in ("wls", "non_redundant", "minimax"):
        fast.single_pose_inverse_dynamics(p, q, z, z, m)
    return p


@pytest.fixture(scope="module")
def samples(geom, states):
    return states(geom, N_STATES, seed=20)


def close(fast_value, ref_value):
    ref_value = np.asarray(ref_value)
    scale = np.max(np.abs(ref_value))
    assert scale > 0.0
    err = np.max(np.abs(np.asarray(fast_value) - ref_value))
    assert err <= RTOL * scale, f"error {err:.3g} against scale {scale:.3g}"


def test_pack_layout(geom, pg):
    assert pg.data.dtype == np.float64 and pg.data.ndim == 1 and not pg.data.flags.writeable
    assert np.array_equal(pg.rail_xy_m, geom.rail_xy_m)
    assert np.array_equal(pg.joint_local_m, geom.joint_local_m)
    assert np.array_equal(pg.upu_local_m, geom.upu_local_m)
    assert np.array_equal(pg.platform_inertia_body_kgm2, geom.platform_inertia_body_kgm2)
    assert pg.geometry is geom


def test_mechanism_kernels_match_reference(geom, pg, samples):
    q, qd, qdd = samples
    ref = {"s": kinematics.inverse_kinematics(geom, q), "J": kinematics.slider_jacobian(geom, q),
           "G": kane.force_matrix(geom, q), "M": kane.mass_matrix(geom, q), "h": kane.bias_force(geom, q, qd),
           "F": kane.generalized_force(geom, q, qd, qdd)}
    wrench = np.array([30.0, -20.0, 50.0, 4.0, -6.0, 2.5])
    # (the reference needs the wrench per sample: a single (6,) wrench does not broadcast over a batch)
    F_w = kane.generalized_force(geom, q, qd, qdd, external_wrench=np.tile(wrench, (q.shape[0], 1)))
    for k in range(q.shape[0]):
        close(fast.slider_heights(pg, q[k]), ref["s"][k])
        close(fast.slider_jacobian(pg, q[k]), ref["J"][k])
        close(fast.force_matrix(pg, q[k]), ref["G"][k])
        close(fast.mass_matrix(pg, q[k]), ref["M"][k])
        close(fast.bias_force(pg, q[k], qd[k]), ref["h"][k])
        close(fast.generalized_force(pg, q[k], qd[k], qdd[k]), ref["F"][k])
        close(fast.generalized_force(pg, q[k], qd[k], qdd[k], wrench), F_w[k])
        s, J, M, h, G = fast.plant_terms(pg, q[k], qd[k])
        for got, key in ((s, "s"), (J, "J"), (M, "M"), (h, "h"), (G, "G")):
            close(got, ref[key][k])
        assert np.array_equal(M, M.T)
    # the comparison is not vacuous: the velocity/acceleration terms are far above the tolerance
    assert np.min(np.max(np.abs(ref["F"] - kane.bias_force(geom, q, np.zeros_like(qd))), axis=-1)) > 1.0


def test_single_pose_inverse_dynamics_matches_reference(geom, pg, samples):
    q, qd, qdd = samples
    ref = inverse_dynamics(geom, q, qd, qdd)
    for method, d in ref.distributions.items():
        for k in range(q.shape[0]):
            tau, cond = fast.single_pose_inverse_dynamics(pg, q[k], qd[k], qdd[k], method)
            close(tau, d.tau[k])
            assert abs(cond - d.condition_number[k]) <= RTOL * d.condition_number[k]
    assert np.all(ref.distributions["non_redundant"].tau[:, 5] == 0.0)


def test_distribution_kernels_and_minimax_with_limits(geom, pg, samples):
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
        tau, ok = fast.minimax_tau_kernel(G[k], F[k], np.full(6, np.inf))
        assert ok
        close(tau, free.tau[k])
        tau_l, ok = fast.minimax_tau_kernel(G[k], F[k], lim)
        assert ok
        close(tau_l, limited.tau[k])
        assert abs(tau_l[0]) <= lim[0] * (1 + 1e-12)
        moved += not np.allclose(tau_l, tau)
        tau_s, cond_s = fast.single_pose_inverse_dynamics(pg, q[k], qd[k], qdd[k], "minimax", force_limits_N=lim)
        close(tau_s, limited.tau[k])
        close(fast.wls_tau_kernel(G[k], F[k]), inverse_dynamics(geom, q[k], qd[k], qdd[k], methods=("wls",))
              .distributions["wls"].tau)
        assert abs(fast.condition_number_kernel(G[k]) - cond[k]) <= RTOL * cond[k]
        # minimax parameter on raw data (not only through tau): same t as the reference
        a, b = free.tau[k, :6], np.linspace(-1.0, 1.0, 6) + 0.1 * k
        t_ref = float(minimax_parameter(a, b))
        t_fast = fast.minimax_parameter_kernel(a, b)
        assert abs(t_fast - t_ref) <= RTOL * max(1.0, abs(t_ref))
    assert moved > 0   # the limit is active on some samples


def test_condition_number_of_singular_and_scaled_matrices():
    # diagonal G: cond is the ratio of the extreme entries; a zero row makes it infinite
    G = np.zeros((6, 7))
    G[np.arange(6), np.arange(6)] = [1.0, 2.0, 3.0, 4.0, 5.0, 50.0]
    assert abs(fast.condition_number_kernel(G) - 50.0) < 1e-12
    G[5, 5] = 0.0
    assert fast.condition_number_kernel(G) == np.inf


def test_bad_input_is_refused_like_the_reference(geom, pg):
    h = kinematics.home_pose(geom)
    z = np.zeros(6)
    bad = h.copy()
    bad[4] = np.nan
    with pytest.raises(InputError, match="finite"):
        fast.single_pose_inverse_dynamics(pg, bad, z, z)
    with pytest.raises(InputError, match="qdd.*finite"):
        fast.single_pose_inverse_dynamics(pg, h, z, [0, 0, np.inf, 0, 0, 0])
    with pytest.raises(InputError, match=r"slider 1 height.*stroke \[-0.15, 0.15\]"):
        fast.single_pose_inverse_dynamics(pg, h + [0, 0, 0.2, 0, 0, 0], z, z)
    with pytest.raises(InputError, match="cannot reach its rail"):
        fast.single_pose_inverse_dynamics(pg, h + [0.5, 0, 0, 0, 0, 0], z, z, "minimax")
    for method in ("wls", "minimax", "non_redundant"):   # any G has cond >= 1: a limit of 1 refuses it
        with pytest.raises(InputError, match="condition number.*condition_number_max = 1"):
            fast.single_pose_inverse_dynamics(pg, h, z, z, method, condition_number_max=1.0)
    with pytest.raises(InputError, match="force_limits_N.*admit a distribution"):
        fast.single_pose_inverse_dynamics(pg, h, z, z, "minimax", force_limits_N=[1.0] * 6)
    with pytest.raises(InputError, match="shape"):
        fast.single_pose_inverse_dynamics(pg, np.zeros((2, 6)), z, z)
    with pytest.raises(InputError, match="distribution method"):
        fast.single_pose_inverse_dynamics(pg, h, z, z, "lsq")
    # lists are accepted and give the same as arrays
    tau, _ = fast.single_pose_inverse_dynamics(pg, list(h), [0] * 6, [0] * 6, "wls")
    assert np.array_equal(tau, fast.single_pose_inverse_dynamics(pg, h, z, z, "wls")[0])


def test_plant_kernels_do_not_raise_out_of_reach(geom, pg):
    # the plant checks for itself: out of reach gives non-finite Jacobian rows, no exception
    q = kinematics.home_pose(geom) + [0.5, 0, 0, 0, 0, 0]
    s, J, M, h, G = fast.plant_terms(pg, q, np.zeros(6))
    assert not np.all(np.isfinite(J))


def test_fresh_process_loads_compiled_kernels_from_cache(pg):
    # the module fixture compiled (and so cached) every kernel; a new interpreter must load
    # them from numba's cache without compiling, and get the same numbers.
    code = textwrap.dedent("""
        import numpy as np
        from pusupu_dynamics import fast, kinematics
        from pusupu_dynamics.geometry import Geometry
        g = Geometry.default(); pg = fast.pack(g); q = kinematics.home_pose(g); z = np.zeros(6)
        out = fast.plant_terms(pg, q, z)
        tau, cond = fast.single_pose_inverse_dynamics(pg, q, z, z, "minimax")
        hits = sum(fast.plant_terms_kernel.stats.cache_hits.values()) + sum(
            fast.single_pose_kernel.stats.cache_hits.values())
        misses = sum(fast.plant_terms_kernel.stats.cache_misses.values()) + sum(
            fast.single_pose_kernel.stats.cache_misses.values())
        print(hits, misses, repr(float(out[3][2])), repr(float(tau[0])))
    """)
    run = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert run.returncode == 0, run.stderr
    hits, misses, h2, tau0 = run.stdout.split()
    assert int(hits) == 2 and int(misses) == 0
    z = np.zeros(6)
    q = kinematics.home_pose(pg.geometry)
    assert float(h2) == fast.plant_terms(pg, q, z)[3][2]
    assert float(tau0) == fast.single_pose_inverse_dynamics(pg, q, z, z, "minimax")[0][0]


def test_batch_inverse_dynamics_matches_reference():
    """The compiled batch loop equals the vectorised reference (1e-9 relative)."""
    import numpy as np
    from pusupu_dynamics import fast
    from pusupu_dynamics.geometry import Geometry
    from pusupu_dynamics.inverse_dynamics import run_trajectory
    from pusupu_dynamics.trajectory import DouCircle
    g = Geometry.default()
    ref = run_trajectory(g, DouCircle(g), dt_s=0.01)
    pg = fast.pack(g)
    for method in ("wls", "non_redundant", "minimax"):
        tau, cond = fast.batch_inverse_dynamics(pg, ref.q, ref.qd, ref.qdd, method)
        want = ref.distributions[method]
        scale = np.abs(want.tau).max()
        assert np.max(np.abs(tau - want.tau)) <= 1e-9 * scale, method
        assert np.allclose(cond, want.condition_number, rtol=1e-9)
    bad = ref.q.copy()
    bad[3, 0] = np.nan
    import pytest
    from pusupu_common.validation import InputError
    with pytest.raises(InputError):
        fast.batch_inverse_dynamics(pg, bad, ref.qd, ref.qdd, "wls")
