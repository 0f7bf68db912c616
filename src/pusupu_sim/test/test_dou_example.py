import json

import pytest

from pusupu_sim.dou_example import METHODS, run_dou_example
from pusupu_common.validation import InputError


def test_dou_example_writes_run_folder(tmp_path):
    out = tmp_path / "dou"
    summary = run_dou_example(out, dt_s=0.002)
    for name in ("summary.json", "peak_forces.txt", "branch_forces_non_redundant.png", "branch_forces_wls.png",
                 "branch_forces_minimax.png"):
        assert (out / name).is_file() and (out / name).stat().st_size > 0, name
    data = json.loads((out / "summary.json").read_text())
    assert data["peak_branch_force_N"].keys() == set(METHODS)
    per = data["per_branch_peak_N"]
    assert all(len(per[m]) == 6 for m in METHODS)
    peak = data["peak_branch_force_N"]
    for m in METHODS:
        assert peak[m] == pytest.approx(max(per[m]))
    # minimax <= wls <= non-redundant (the first by optimality, the second by redundancy on this geometry)
    assert peak["minimax"] <= peak["wls"] + 1e-9 <= peak["non_redundant"] + 1e-9
    # the calibrated default geometry: within 15 % of Dou's 660 N (sampling at 2 ms moves it < 1 N)
    assert abs(peak["non_redundant"] - 660.0) <= 0.15 * 660.0
    assert per["non_redundant"][5] == 0.0
    assert summary["peak_branch_force_N"] == peak
    assert (out / "peak_forces.txt").read_text().count("\n") >= 5


def test_dou_example_refuses_bad_geometry(tmp_path):
    with pytest.raises(InputError, match="none.yaml"):
        run_dou_example(tmp_path / "x", tmp_path / "none.yaml")
    assert not (tmp_path / "x").exists()   # refused before anything is written


def test_graph_run_folder_gets_the_numerical_example(tmp_path):
    """pusupu run on a Dou-circle scenario adds dou_example/ and its peaks to summary.json."""
    import json
    from pusupu_bringup.orchestrator import add_dou_example
    from pusupu_scenarios.scenario import load_robot_scenario
    summary = {"scenario": "dou_circle"}
    add_dou_example(tmp_path, load_robot_scenario("dou_circle"), summary)
    written = json.loads((tmp_path / "summary.json").read_text())
    peaks = written["dou_example"]["peak_branch_force_N"]
    assert set(peaks) == {"non_redundant", "wls", "minimax"}
    assert peaks["minimax"] <= peaks["wls"] <= peaks["non_redundant"]
    assert (tmp_path / "dou_example" / "peak_forces.txt").is_file()
