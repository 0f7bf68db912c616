"""``pusupu compare`` (issue 4 item 5) on its --quick slice."""

import json
import math

import pytest

from pusupu_bringup import compare
from pusupu_common.validation import InputError

EXPECTED_RUNS = {
    "three_loop-pi-clean", "three_loop-fuzzy_pid-clean", "three_loop-pi-noise", "three_loop-fuzzy_pid-noise",
    "imc-fuzzy_pid-clean", "imc-fofpid-clean", "imc-fuzzy_pid-noise", "imc-fofpid-noise",
}


def _finite_numbers(value):
    if isinstance(value, dict):
        for v in value.values():
            yield from _finite_numbers(v)
    elif isinstance(value, list):
        for v in value:
            yield from _finite_numbers(v)
    elif isinstance(value, (int, float)) and not isinstance(value, bool):
        yield value


def test_matrix_is_the_eight_runs_of_tables_iii_and_iv():
    keys = {compare.run_key(*r) for r in compare.matrix()}
    assert keys == EXPECTED_RUNS


@pytest.mark.slow
def test_quick_compare_writes_report_and_json(tmp_path):
    out = tmp_path / "cmp"
    run_dir, result = compare.run_compare(quick=True, out=out)
    assert run_dir == out.absolute()
    data = json.loads((out / "compare.json").read_text())
    assert set(data["runs"]) == EXPECTED_RUNS
    for key, run in data["runs"].items():
        assert len(run["E_N"]) == 6
        assert all(math.isfinite(x) for x in _finite_numbers(run)), key
        for fig in run["figures"]:
            assert (out / fig).is_file(), fig
    # the noisy runs had noise, the clean ones none
    assert {r["load_cell_noise_std_N"] for k, r in data["runs"].items() if k.endswith("noise")} == {5.0}
    assert {r["load_cell_noise_std_N"] for k, r in data["runs"].items() if k.endswith("clean")} == {0.0}
    for table in ("table_iii", "table_iv"):
        for cond in ("clean", "noise"):
            c = data["tables"][table][cond]
            assert all(math.isfinite(x) for x in _finite_numbers(c))
            # eq. 31 and the signed improvement agree in magnitude
            for imp, signed in zip(c["I_imp"], c["signed_improvement"]):
                assert imp == pytest.approx(abs(signed), rel=1e-12)
    report = (out / "report.md").read_text()
    assert "Table III" in report and "Table IV" in report
    assert "66.28" in report and "86.83" in report          # the paper's numbers are printed
    for key in EXPECTED_RUNS:
        assert f"({key}_branch_forces.png)" in report


def test_compare_refuses_bad_noise(tmp_path):
    with pytest.raises(InputError, match="noise-std"):
        compare.run_compare(noise_std_N=float("nan"), quick=True, out=tmp_path / "x")
    with pytest.raises(InputError, match="noise-std"):
        compare.run_compare(noise_std_N=0.0, quick=True, out=tmp_path / "y")


def test_verdict_states_the_direction_from_the_numbers():
    base = [10.0, 10.0, 10.0, 10.0, 10.0, 20.0]
    better = compare.verdict("pi", "fuzzy_pid", base, [5.0, 5.0, 5.0, 5.0, 5.0, 5.0])
    assert better.startswith("fuzzy_pid has a smaller force error than pi on all six branches")
    assert "75.0 % better" in better                       # (20 - 5) / 20
    worse = compare.verdict("pi", "fuzzy_pid", base, [20.0, 20.0, 20.0, 20.0, 20.0, 30.0])
    assert "larger force error than pi on all six branches" in worse and "50.0 % worse" in worse
    mixed = compare.verdict("pi", "fuzzy_pid", base, [5.0, 20.0, 5.0, 20.0, 5.0, 25.0])
    assert "on 3 of 6 branches (1, 3, 5)" in mixed and "25.0 % worse" in mixed
