"""``pusupu compare`` (issue 4 item 5) on its --quick slice."""

import json
import math

import pytest

from pusupu_experiments import compare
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


# --------------------------------------------------------------------------- faults and stops (either engine)

def _fake_record(offset_N: float):
    """A tiny record whose force error is ``offset_N`` on every branch."""
    from types import SimpleNamespace
    import numpy as np
    t = np.arange(5) * 1e-3
    ref = np.full((5, 6), 100.0)
    return SimpleNamespace(t_s=t, branch_force_N=ref + offset_N, branch_force_reference_N=ref,
                           position_error_m=np.full((5, 5), 1e-4), torque_command_Nm=np.full(5, 0.5))


def _fake_runner(fault_key=None, stop_key=None):
    """Stands in for one run of the matrix: numbers from a fake record through the real
    cell_numbers, a named fault for ``fault_key``, a SIGINT at ``stop_key``."""
    import signal

    from pusupu_common.stop_signals import StopRequested
    done = []

    def run(job):
        pos, force, cond = job[:3]
        key = compare.run_key(pos, force, cond)
        if key == stop_key:
            raise StopRequested(signal.SIGINT)
        done.append(key)
        cell = compare.cell_head(pos, force, cond, job[3], "in_process")
        cell.update(compare.cell_numbers(_fake_record(1.0 + len(done))))
        cell.update({"fault": None, "wall_time_s": 0.0, "figures": []})
        if key == fault_key:
            cell["fault"] = {"kind": "died", "node": "dsp", "message": "node dsp died (exit code -9) at sim time 0.2 s"}
        return key, cell
    run.done = done
    return run


def test_a_faulted_run_is_named_in_its_tables_the_others_still_run_and_the_exit_code_is_1(
        tmp_path, monkeypatch, capsys):
    from pusupu import cli
    runner = _fake_runner(fault_key="imc-fofpid-noise")
    monkeypatch.setattr(compare, "run_one", runner)
    out = tmp_path / "cmp"
    assert cli.main(["compare", "--quick", "--jobs", "0", "--out", str(out)]) == 1
    assert set(runner.done) == EXPECTED_RUNS                    # every other run was done
    data = json.loads((out / "compare.json").read_text())
    assert data["faults"] == {"imc-fofpid-noise": "node dsp died (exit code -9) at sim time 0.2 s"}
    assert data["complete"] and data["stopped"] is None
    noisy_iv = data["tables"]["table_iv"]["noise"]
    assert "imc-fofpid-noise" in noisy_iv["not_compared"] and "node dsp died" in noisy_iv["verdict"]
    assert "E_new_N" in data["tables"]["table_iv"]["clean"]     # the other tables have their numbers
    report = (out / "report.md").read_text()
    assert "**Faults:** imc-fofpid-noise: node dsp died" in report
    section = report.split("## Table IV: imc positions, fuzzy_pid (base) vs fofpid (new), load-cell noise")[1]
    assert "| 6 | 8.00 | FAULT | - | - |" in section.split("##")[0]
    assert "node dsp died" in capsys.readouterr().err


def test_a_signal_stops_the_matrix_and_the_partial_report_names_what_is_missing(tmp_path, monkeypatch):
    import signal

    from pusupu import cli
    order = [compare.run_key(*r) for r in compare.matrix()]
    runner = _fake_runner(stop_key=order[2])
    monkeypatch.setattr(compare, "run_one", runner)
    out = tmp_path / "cmp"
    old = signal.getsignal(signal.SIGINT)
    assert cli.main(["compare", "--quick", "--jobs", "0", "--out", str(out)]) == 128 + signal.SIGINT
    assert signal.getsignal(signal.SIGINT) is old               # the handlers are given back
    assert runner.done == order[:2]
    data = json.loads((out / "compare.json").read_text())
    assert not data["complete"] and data["missing"] == order[2:]
    assert data["stopped"]["signal"] == "SIGINT" and data["stopped"]["during"] == order[2]
    report = (out / "report.md").read_text()
    assert f"**Partial report: stopped by SIGINT during {order[2]}**" in report
    assert "missing runs: " + ", ".join(order[2:]) in report
    assert f"| {order[5]} | missing (not run) |" in report


def test_graph_engine_runs_one_at_a_time(tmp_path):
    with pytest.raises(InputError, match="--jobs"):
        compare.run_compare(quick=True, out=tmp_path / "x", engine="graph", jobs=2)
    with pytest.raises(InputError, match="--engine"):
        compare.run_compare(quick=True, out=tmp_path / "y", engine="ros")


class _FakeDrive:
    """Stands in for pusupu_bringup.driver.drive (no processes): the dsp of ``fault_key``'s
    run dies; ``stop_key``'s run is stopped by SIGINT (exit code 128 + 2, as the driver's)."""
    fault_key = stop_key = None
    made: list = []

    def __call__(self, options):
        from pathlib import Path
        from pusupu_bringup.driver import GraphOutcome
        key = compare.run_key(options.position_controller, options.force_controller,
                              "noise" if options.load_cell_noise_std_N else "clean")
        _FakeDrive.made.append(options)
        run_dir = Path(options.out)
        run_dir.mkdir()
        fault, code = None, 0
        if key == self.stop_key:
            fault, code = {"kind": "signal", "node": None, "message": "stopped by SIGINT at sim time 0.1 s"}, 130
        elif key == self.fault_key:
            fault, code = {"kind": "died", "node": "dsp", "message": "node dsp died (exit code -11) at sim time 0.2 s"}, 1
        return GraphOutcome(run_dir=run_dir, summary={"fault": fault, "figures": ["branch_forces.png"]},
                            exit_code=code, fault=fault, dt_ns=1_000_000)


def test_graph_engine_glue_fault_and_stop(tmp_path, monkeypatch):
    """The graph path of compare without processes: every run goes through the one graph
    driver, the quick cut reaches it (duration_s), without Dou's example, in the run's own
    subfolder; a faulted run is the run's fault (no numbers read), a stopped one ends the
    matrix with the rest missing."""
    from pusupu_bringup import driver
    monkeypatch.setattr(driver, "drive", _FakeDrive())
    order = [compare.run_key(*r) for r in compare.matrix()]
    monkeypatch.setattr(_FakeDrive, "fault_key", order[0])
    monkeypatch.setattr(_FakeDrive, "stop_key", order[1])
    monkeypatch.setattr(_FakeDrive, "made", [])
    _, result = compare.run_compare(quick=True, out=tmp_path / "g", engine="graph")
    assert [o.duration_s for o in _FakeDrive.made] == [compare.QUICK_DURATION_S] * 2
    assert [o.dou_example for o in _FakeDrive.made] == [False] * 2
    assert [o.out for o in _FakeDrive.made] == [str(tmp_path / "g" / k) for k in order[:2]]
    assert result["faults"] == {order[0]: "node dsp died (exit code -11) at sim time 0.2 s"}
    assert "E_N" not in result["runs"][order[0]]
    assert result["runs"][order[0]]["figures"] == [f"{order[0]}/branch_forces.png"]
    assert result["stopped"]["during"] == order[1] and result["stopped"]["folder"] == order[1]
    assert result["missing"] == order[1:]


def test_seeds_through_the_command_per_seed_numbers_intervals_tests_and_a_seed_named_in_a_fault(
        tmp_path, monkeypatch):
    from pusupu_analysis import metrics as analysis
    from pusupu import cli

    runner = _fake_runner()
    seen = []

    def run(job):
        seen.append((compare.run_key(*job[:3]), job[6], job[7]))
        key, cell = runner(job)
        cell["seed"] = job[6]
        if key == "imc-fofpid-noise" and job[6] == 2:
            cell["fault"] = {"kind": "died", "node": "dsp", "message": "node dsp died"}
        return key, cell
    monkeypatch.setattr(compare, "run_one", run)
    out = tmp_path / "cmp"
    assert cli.main(["compare", "--quick", "--jobs", "0", "--seeds", "3", "--out", str(out)]) == 1
    # noisy cells: seeds 1, 2, 3 (figures for the first only); noise-free cells: once
    for key in EXPECTED_RUNS:
        expected = [(key, s, s == 1) for s in ((1, 2, 3) if key.endswith("noise") else (1,))]
        assert [x for x in seen if x[0] == key] == expected
    data = json.loads((out / "compare.json").read_text())
    assert data["n_seeds"] == 3 and data["seeds"] == [1, 2, 3]
    run = data["runs"]["three_loop-pi-noise"]
    per_seed = [s["E_N"][5] for s in run["per_seed"]]
    assert len(per_seed) == 3 and len(set(per_seed)) == 3
    ci = analysis.mean_confidence_interval(per_seed)
    assert run["E_N"][5] == ci["mean"] and run["E_N_ci95"][5] == ci
    stats = data["tables"]["table_iii"]["noise"]["statistics"]
    base = [s["E_N"][5] for s in data["runs"]["three_loop-pi-noise"]["per_seed"]]
    new = [s["E_N"][5] for s in data["runs"]["three_loop-fuzzy_pid-noise"]["per_seed"]]
    assert stats["paired_test"][5] == analysis.paired_test(base, new)
    assert "per_seed" not in data["runs"]["three_loop-pi-clean"]
    assert data["faults"] == {"imc-fofpid-noise": "seed 2: node dsp died"}
    report = (out / "report.md").read_text()
    assert "| branch | E pi [N] (95 % CI) | E fuzzy_pid [N] (95 % CI) |" in report
    assert "No noise: one run per controller" in report
    assert "**Faults:** imc-fofpid-noise: seed 2: node dsp died" in report
