"""Bad input gets a clear InputError (quantity, value, what is allowed) before any result."""

import numpy as np
import pytest
import yaml

from pusupu_common.validation import InputError
from pusupu_dynamics.distribution import Minimax, NonRedundant, WeightedLeastSquares
from pusupu_dynamics.geometry import Geometry
from pusupu_dynamics.inverse_dynamics import inverse_dynamics
from pusupu_dynamics.kane import force_matrix, generalized_force
from pusupu_dynamics.kinematics import home_pose, inverse_kinematics
from pusupu_dynamics.trajectory import WaypointTrajectory


def test_pose_outside_stroke(geom):
    q = home_pose(geom) + [0, 0, 0.2, 0, 0, 0]
    with pytest.raises(InputError, match=r"slider 1 height.*stroke \[-0.15, 0.15\]"):
        inverse_kinematics(geom, q)


def test_link_cannot_reach(geom):
    q = np.stack([home_pose(geom), home_pose(geom) + [0.5, 0, 0, 0, 0, 0]])
    with pytest.raises(InputError, match=r"cannot reach its rail at sample 1"):
        inverse_kinematics(geom, q)


def test_near_singular_G_refused(geom):
    G = np.stack([force_matrix(geom, home_pose(geom))] * 2)
    G[1, 4] = G[1, 3] * (1 + 1e-9)          # moment rows alpha and beta made parallel
    F = np.zeros((2, 6))
    for dist in (WeightedLeastSquares(), Minimax(), NonRedundant()):
        with pytest.raises(InputError, match=r"condition number.*at sample \(1,\).*condition_number_max = 1000"):
            dist.distribute(G, F)


def test_trajectory_check_names_time_and_branch(geom):
    h = home_pose(geom)
    traj = WaypointTrajectory([0.0, 1.0], [h, h + [0, 0, 0.2, 0, 0, 0]])
    with pytest.raises(InputError, match=r"slider \d height.*t = 0\.\d+ s"):
        traj.check(geom, dt_s=0.01)


def test_nan_and_inf(geom):
    q = home_pose(geom)
    q[4] = np.nan
    with pytest.raises(InputError, match="finite"):
        inverse_kinematics(geom, q)
    G = force_matrix(geom, home_pose(geom))
    G[0, 0] = np.inf
    with pytest.raises(InputError, match="G .*finite"):
        WeightedLeastSquares().distribute(G, np.zeros(6))


def test_wrong_shapes(geom):
    with pytest.raises(InputError, match=r"shape \(\.\.\., 6\)"):
        inverse_kinematics(geom, np.zeros(5))
    with pytest.raises(InputError, match="qd .*shape"):
        generalized_force(geom, home_pose(geom), np.zeros((2, 6)), np.zeros(6))
    with pytest.raises(InputError, match=r"F' .*shape"):
        Minimax().distribute(force_matrix(geom, home_pose(geom)), np.zeros((3, 6)))
    with pytest.raises(InputError, match="distribution method"):
        inverse_dynamics(geom, home_pose(geom), np.zeros(6), np.zeros(6), methods=("lsq",))


def test_infeasible_force_limits(geom):
    q = home_pose(geom)
    G, F = force_matrix(geom, q), generalized_force(geom, q, np.zeros(6), np.zeros(6))
    with pytest.raises(InputError, match=r"force_limits_N.*smallest possible largest branch force"):
        Minimax(force_limits_N=[50.0] * 6).distribute(G, F)


def _write(tmp_path, data):
    p = tmp_path / "geom.yaml"
    p.write_text(yaml.safe_dump(data))
    return p


@pytest.mark.parametrize("change, pattern", [
    ({"link_length_m": -0.45}, r"link_length_m = -0.45.*> 0"),
    ({"joint_angles_deg": [0, 60, 120, 180, 240]}, r"joint_angles_deg.*6 angles"),
    ({"rail_angles_deg": [0, 0, 120, 180, 240, 300]}, r"rail_angles_deg.*distinct"),
    ({"slider_max_m": -0.2}, r"slider_max_m.*> slider_min_m"),
    ({"home_height_m": 0.9}, r"home_height_m.*(reaches|overlap)"),
    ({"gravity_m_s2": "strong"}, r"gravity_m_s2 = 'strong'.*finite real number"),
    ({"link_lenght_m": 0.45}, r"key 'link_lenght_m'.*known keys"),
])
def test_invalid_geometry_yaml(tmp_path, geom, change, pattern):
    data = geom.to_dict()
    data.update(change)
    path = _write(tmp_path, data)
    with pytest.raises(InputError, match=pattern) as info:
        Geometry.from_yaml(path)
    assert str(path) in str(info.value)


def test_incomplete_geometry_yaml(tmp_path, geom):
    data = geom.to_dict()
    del data["link_mass_kg"]
    path = _write(tmp_path, data)
    with pytest.raises(InputError, match=r"key 'link_mass_kg' = 'missing'.*required") as info:
        Geometry.from_yaml(path)
    assert str(path) in str(info.value)


def test_yaml_round_trip(tmp_path, geom):
    assert Geometry.from_yaml(_write(tmp_path, geom.to_dict())).to_dict() == geom.to_dict()


def test_slider_rates_beyond_the_drive_are_refused_naming_segment_and_limit(geom):
    from pusupu_dynamics.trajectory import DouCircle, WaypointTrajectory
    rest = [0.0, 0.0, 0.30, 0.0, 0.0, 0.0]
    moved = [0.05, 0.0, 0.30, 0.0, 0.0, 0.0]
    # 50 mm in 1 us, and the same jump hidden between two control samples of a slow tour
    for times, poses, seg in (([0.0, 1e-6], [rest, moved], "segment 1"),
                              ([0.0, 0.4, 0.4000005, 1.0], [rest, rest, moved, moved], "segment 2")):
        with pytest.raises(InputError, match=seg) as info:
            WaypointTrajectory(times, poses).check_slider_rates(geom, 0.5, 1.3)
        assert "at most" in str(info.value)
    # speed-limited: a 0.5 s move of 50 mm needs ~0.2 m/s at the sliders
    slow = WaypointTrajectory([0.0, 0.5], [rest, moved])
    with pytest.raises(InputError, match=r"speed \[m/s\].*at most 0.05 m/s"):
        slow.check_slider_rates(geom, 0.05, 100.0)
    with pytest.raises(InputError, match=r"acceleration \[m/s\^2\].*at most 0.1 m/s\^2"):
        slow.check_slider_rates(geom, 10.0, 0.1)
    slow.check_slider_rates(geom, 0.5, 10.0)
    DouCircle(geom).check_slider_rates(geom, 0.5, 1.3)       # Dou's circle is well inside


def test_sample_count_is_bounded(geom):
    from pusupu_common.timebase import MAX_RUN_STEPS
    from pusupu_dynamics.trajectory import DouCircle
    with pytest.raises(InputError, match=str(MAX_RUN_STEPS)):
        DouCircle(geom).times(1e-9)
    with pytest.raises(InputError, match="samples"):
        DouCircle(geom, mean_speed_m_s=1e-12, accel_m_s2=1.0).times(1e-3)


def _refusal(check) -> str:
    with pytest.raises(InputError) as info:
        check()
    return str(info.value)


# chunks of one sample: a boundary after every sample, on a coarser grid (3001 one-sample
# chunks took ~5 s; 751 find the same first violation)
@pytest.mark.parametrize("chunk, dt_s", [(1, 0.004), (7, 0.001), (250, 0.001)])
def test_checks_in_chunks_refuse_as_one_batch(geom, monkeypatch, chunk, dt_s):
    """The trajectory checks run over chunks of samples (trajectory.CHECK_CHUNK_SAMPLES):
    the first violation, its time and branch, are those of one batch over every sample,
    wherever the chunk boundaries fall."""
    from pusupu_dynamics import trajectory
    h = home_pose(geom)
    # stroke: leaves it late in the tour; rate: a jump after many quiet samples
    far = WaypointTrajectory([0.0, 2.0, 3.0], [h, h, h + [0, 0, 0.2, 0, 0, 0]])
    rest, moved = [0.0, 0.0, 0.30, 0.0, 0.0, 0.0], [0.05, 0.0, 0.30, 0.0, 0.0, 0.0]
    jump = WaypointTrajectory([0.0, 2.0, 2.05, 3.0], [rest, rest, moved, moved])
    cases = (lambda: far.check(geom, dt_s=dt_s), lambda: jump.check_slider_rates(geom, 0.5, 1.3, dt_s=dt_s))
    monkeypatch.setattr(trajectory, "CHECK_CHUNK_SAMPLES", 10**9)
    whole = [_refusal(c) for c in cases]
    monkeypatch.setattr(trajectory, "CHECK_CHUNK_SAMPLES", chunk)
    assert [_refusal(c) for c in cases] == whole
    assert "t = 2." in whole[0] or "t = 3." in whole[0], whole[0]


def test_checking_a_long_trajectory_needs_bounded_memory(geom):
    """A 20 s tour at 1 kHz checked in one batch allocates about 140 MB (7.7 kB a sample;
    60 s took 460 MB); in chunks the peak is that of one chunk, whatever the length (20 s:
    43 MB, under the bound of 61 MB that one batch exceeds)."""
    import tracemalloc

    from pusupu_dynamics import trajectory
    rest, moved = [0.0, 0.0, 0.30, 0.0, 0.0, 0.0], [0.02, 0.01, 0.30, 0.0, 0.0, 0.0]
    times = [float(i) for i in range(21)]
    tour = WaypointTrajectory(times, [rest if i % 2 == 0 else moved for i in range(21)])
    tracemalloc.start()
    try:
        tour.check(geom, dt_s=0.001)
        tour.check_slider_rates(geom, 0.5, 1.3, dt_s=0.001)
        _, peak = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
    grid = 20_001 * 6 * 8 * 4          # the tour's own samples: t, q, qd, qdd
    assert peak < grid + trajectory.CHECK_CHUNK_SAMPLES * 12_000, peak / 2**20
