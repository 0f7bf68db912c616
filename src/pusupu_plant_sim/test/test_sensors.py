import numpy as np
import pytest

from pusupu_common.validation import InputError
from pusupu_plant_sim.sensors import NORMALS_PER_DRAW, EncoderParams, LoadCell, LoadCellParams, encoder_reading_m


def test_encoder_quantises_to_counts():
    p = EncoderParams(counts_per_rev=1000, lead_m=0.01)
    assert p.resolution_m == pytest.approx(1e-5)
    out = encoder_reading_m(np.array([0.0, 1.4e-5, 1.6e-5, -2.6e-5]), p)
    assert out == pytest.approx([0.0, 1e-5, 2e-5, -3e-5])


def test_encoder_reading_rounds_as_numpy_rounds_bit_for_bit():
    """The compiled rounding (the plant's measurement runs it) against np.round, the form
    it replaced: halves to even, and the scalar lead as well as one lead per axis."""
    p = EncoderParams()
    res = p.resolution_m
    rng = np.random.default_rng(2)
    nut = np.concatenate([rng.normal(0.0, 0.5, 20000), (np.arange(-500, 500) + 0.5) * res])
    assert np.array_equal(encoder_reading_m(nut, p), np.round(nut / res) * res)
    leads = np.array([0.01, 0.02, 0.005])
    nut3 = rng.normal(0.0, 0.5, (4, 3))
    per_axis = leads / p.counts_per_rev
    assert np.array_equal(encoder_reading_m(nut3, p, leads), np.round(nut3 / per_axis) * per_axis)


def test_load_cell_noise_statistics_and_seed():
    cell = LoadCell(LoadCellParams(noise_std_N=5.0, bias_N=2.0, resolution_N=0.0, seed=7))
    x = np.array([cell.read(100.0) for _ in range(20000)])
    # 20000 samples: standard error of the mean 5/sqrt(20000) = 0.035 N
    assert x.mean() == pytest.approx(102.0, abs=0.15)
    assert x.std() == pytest.approx(5.0, rel=0.03)
    cell.reset()
    assert cell.read(100.0) == x[0]


def test_load_cell_noise_drawn_in_blocks_is_the_stream_of_single_draws():
    """Across block boundaries and after a reset: reading k uses the k-th standard normal
    of the seeded generator, as one draw per sample gives it."""
    cell = LoadCell(LoadCellParams(noise_std_N=1.0, resolution_N=0.0, seed=11))
    n = 2 * NORMALS_PER_DRAW + 5
    single = np.random.default_rng(11)
    expected = [100.0 + single.standard_normal() for _ in range(n)]
    assert [cell.read(100.0) for _ in range(n)] == expected
    cell.reset()
    assert cell.read(100.0) == expected[0]


def test_load_cell_resolution_and_bad_input():
    cell = LoadCell(LoadCellParams(noise_std_N=0.0, resolution_N=0.5))
    assert cell.read(10.26) == pytest.approx(10.5)
    with pytest.raises(InputError, match="noise_std_N"):
        LoadCellParams(noise_std_N=-1.0)
    with pytest.raises(InputError, match="noise_std_N"):
        cell.set_noise_std(float("nan"))
    with pytest.raises(InputError, match="counts_per_rev"):
        EncoderParams(counts_per_rev=0)
