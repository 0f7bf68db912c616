import dataclasses

import numpy as np
import pytest

from pusupu_dynamics import kinematics
from pusupu_dynamics.geometry import Geometry
from pusupu_plant_sim.plant import Plant, default_plant_config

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
    cell = LoadCell(LoadCellParams(noise_std_N=5.0, bias_N=2.0, bits=0, seed=7))
    x = np.array([cell.read(100.0) for _ in range(20000)])
    # 20000 samples: standard error of the mean 5/sqrt(20000) = 0.035 N
    assert x.mean() == pytest.approx(102.0, abs=0.15)
    assert x.std() == pytest.approx(5.0, rel=0.03)
    cell.reset()
    assert cell.read(100.0) == x[0]


def test_load_cell_noise_drawn_in_blocks_is_the_stream_of_single_draws():
    """Across block boundaries and after a reset: reading k uses the k-th standard normal
    of the seeded generator, as one draw per sample gives it."""
    cell = LoadCell(LoadCellParams(noise_std_N=1.0, bits=0, seed=11))
    n = 2 * NORMALS_PER_DRAW + 5
    single = np.random.default_rng(11)
    expected = [100.0 + single.standard_normal() for _ in range(n)]
    assert [cell.read(100.0) for _ in range(n)] == expected
    cell.reset()
    assert cell.read(100.0) == expected[0]


def test_load_cell_quantum_is_the_range_over_the_bits():
    """One quantum is 2 range_N / 2^bits: the shipped 16 bits over +-2.5 kN give
    5000 / 65536 N exactly (a binary fraction), and readings are whole quanta."""
    shipped = default_plant_config().load_cell
    assert (shipped.range_N, shipped.bits) == (2500.0, 16)
    assert shipped.resolution_N == 5000.0 / 65536 == 0.0762939453125
    cell = LoadCell(dataclasses.replace(shipped, noise_std_N=0.0, bias_drift_N_s=0.0))
    q = 5000.0 / 65536
    for force in (0.0, 100.0, -313.37, 1234.5678):
        assert cell.read(force) == round(force / q) * q
    assert LoadCellParams(range_N=1.0, bits=2).resolution_N == 0.5
    assert LoadCell(LoadCellParams(range_N=1.0, bits=2)).read(0.26) == 0.5
    assert LoadCellParams(bits=0).resolution_N == 0.0


def test_load_cell_clips_at_its_range_and_counts_it():
    """A force beyond +-range_N reads +-range_N (also with noise and bias pushing it
    there) and every such reading is counted; within the range nothing is."""
    cell = LoadCell(LoadCellParams(range_N=2500.0, bits=16))
    assert [cell.read(f) for f in (2400.0, -2499.9, 2500.0)] == [round(f / (5000 / 65536)) * (5000 / 65536)
                                                                 for f in (2400.0, -2499.9, 2500.0)]
    assert cell.clipped_readings == 0
    assert cell.read(2600.0) == 2500.0 and cell.read(-1.0e4) == -2500.0
    assert cell.clipped_readings == 2
    biased = LoadCell(LoadCellParams(range_N=2500.0, bits=0, bias_N=200.0))
    assert biased.read(2400.0) == 2500.0 and biased.clipped_readings == 1
    cell.reset()
    assert cell.clipped_readings == 0


def test_plant_counts_load_cell_readings_beyond_the_range():
    """At the plant: branch 6 held at 2.6 kN (below the 3 kN internal-force limit) reads
    +2.5 kN, flagged by the cell's counter once per measurement."""
    g = Geometry.default()
    cfg = default_plant_config()
    plant = Plant(g, kinematics.home_pose(g), 0.001, cfg, initial_branch_force_6_N=2600.0)
    m = plant.measure()
    assert m.branch_force_N[5] == pytest.approx(2600.0, abs=1e-6)
    assert m.load_cell_N == 2500.0 and plant.load_cell.clipped_readings == 1
    plant.measure()
    assert plant.load_cell.clipped_readings == 2


def test_load_cell_bad_input():
    cell = LoadCell(LoadCellParams(noise_std_N=0.0))
    with pytest.raises(InputError, match="noise_std_N"):
        LoadCellParams(noise_std_N=-1.0)
    with pytest.raises(InputError, match="noise_std_N"):
        cell.set_noise_std(float("nan"))
    with pytest.raises(InputError, match="counts_per_rev"):
        EncoderParams(counts_per_rev=0)
    for key, value in (("range_N", 0.0), ("range_N", float("inf")), ("bits", 1.5), ("bits", -1), ("bits", 33)):
        with pytest.raises(InputError, match=key):
            LoadCellParams(**{key: value})


@pytest.mark.parametrize("cell, key, allowed", [
    ({"bits": 33}, "bits", "0 .. 32"),
    ({"bits": 12.5}, "bits", "whole"),
    ({"range_N": 0.0}, "range_N", "(0.0, 100000.0]"),
    ({"range_N": float("nan")}, "range_N", "finite"),
    ({"bits": 5}, "quantum 2 range_N / 2^bits", "at most 100 N"),
    ({"resolution_N": 0.01}, "resolution_N", "range_N"),
])
def test_bad_load_cell_conversion_in_a_scenario_is_refused(cell, key, allowed):
    from pusupu_plant_sim.scenario_spec import plant_config_from_scenario
    with pytest.raises(InputError) as err:
        plant_config_from_scenario({"load_cell": cell}, "my.yaml")
    text = str(err.value)
    assert "my.yaml" in text and key in text and allowed in text, text


def test_a_scenario_sets_the_conversion_and_the_quantum_follows():
    from pusupu_plant_sim.scenario_spec import plant_config_from_scenario
    cell = plant_config_from_scenario({"load_cell": {"bits": 20, "range_N": 1000.0}}, "my.yaml").load_cell
    assert (cell.bits, cell.range_N, cell.resolution_N) == (20, 1000.0, 2000.0 / 2 ** 20)
