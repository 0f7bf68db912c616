"""The report and the run-folder loader without a browser (that is test/test_report_browser.py)."""
from __future__ import annotations

import json

import numpy as np
import pytest

from pusupu import cli

from pusupu_analysis import report
from pusupu_analysis.run_record import RunRecord
from pusupu_analysis.run_signals import load_signals
from pusupu_sim.simulate import PAPER, save_signals
from pusupu_common.validation import InputError

N = 50


def _sim_run(path, seed=0):
    """A run folder as ``pusupu simulate`` leaves it: summary.json and signals.npz."""
    path.mkdir()
    rng = np.random.default_rng(seed)
    t = np.arange(N) * 1e-3
    ref = rng.normal(size=(N, 6))
    enc = ref + 1e-4 * rng.normal(size=(N, 6))
    f = 300 + 10 * rng.normal(size=(N, 6))
    nan6 = np.full((N, 6), np.nan)
    rec = RunRecord(t_s=t, slider_reference_m=ref, encoder_position_m=enc, slider_position_m=enc,
                    branch_force_N=f, branch_force_reference_N=f - 1.0, load_cell_N=f[:, 5],
                    speed_command_rad_s=np.zeros((N, 5)), torque_command_Nm=np.zeros(N), pose=nan6,
                    motor_torque_Nm=nan6, constraint_torque_Nm=np.full(N, np.nan))
    save_signals(path, rec)
    err = rec.position_error_m * 1e3
    summary = {"scenario": "unit", "kind": "robot", "engine": "in_process", "position_controller": "imc",
               "force_controller": "fofpid", "redundant": True,
               "position_error_mm": {"min": err.min(0).tolist(), "max": err.max(0).tolist(),
                                     "rms": np.sqrt((err ** 2).mean(0)).tolist()},
               "branch_force_error_N": {"mean_abs": [1.0] * 6}, "peak_branch_force_N": np.abs(f).max(0).tolist(),
               "peak_branch_force_reference_N": [1.0] * 6, "max_peak_branch_force_N": float(np.abs(f).max()),
               "paper": PAPER, "fault": None}
    (path / "summary.json").write_text(json.dumps(summary))
    return rec, summary


def test_load_signals_of_a_simulate_run(tmp_path):
    rec, _ = _sim_run(tmp_path / "run")
    sig = load_signals(tmp_path / "run")
    np.testing.assert_array_equal(sig["position_error_m"], rec.position_error_m)
    np.testing.assert_array_equal(sig["branch_force_reference_N"], rec.branch_force_reference_N)
    assert "pose" not in sig                      # all NaN: not carried, left out
    with pytest.raises(InputError, match="signals.npz"):
        load_signals(tmp_path)


def test_envelope_keeps_peaks_and_bounds_points():
    t = np.arange(100_000) * 1e-3
    y = np.sin(t)
    y[31_337] = 50.0
    y[77_001] = -40.0
    te, ye = report.envelope(t, y, 1000)
    assert len(te) <= 1000 and np.all(np.diff(te) > 0)
    assert ye.max() == 50.0 and ye.min() == -40.0
    assert report.envelope(t[:10], y[:10], 1000)[0].size == 10


def test_paper_rows_and_tables(tmp_path):
    _, s = _sim_run(tmp_path / "run")
    rows = report.paper_rows(s)
    assert rows[0][0].startswith("following error") and rows[0][2] == "-0.15 .. 0.1"
    assert rows[1][1] == f"{s['max_peak_branch_force_N']:.1f}" and "350.0" in rows[1][2]
    s["redundant"] = False
    assert "660.0" in report.paper_rows(s)[1][2]
    br = report.branch_rows(s)
    assert len(br) == 6 and br[5][1] == "" and br[0][4] == "1.00"     # branch 6: no position error


def test_report_of_two_runs_is_one_offline_file(tmp_path, capsys):
    _sim_run(tmp_path / "a", seed=1)
    _sim_run(tmp_path / "b", seed=2)
    out = tmp_path / "r.html"
    assert cli.main(["report", str(tmp_path / "a"), str(tmp_path / "b"), "--out", str(out)]) == 0
    text = out.read_text()
    assert text.count('class="plotly-graph-div') == 2 + 3 + 3
    assert text.count("Plotly.newPlot") >= 8 and "<script src" not in text
    assert "Comparison" in text and "Against the papers" in text and "position_error_mm.rms" in text


@pytest.mark.parametrize("args, words", [
    (["missing"], "run folder"),
    (["empty"], "summary.json"),
    (["a", "--max-points", "3"], "--max-points"),
    (["a", "--out", "nowhere/r.html"], "--out"),
])
def test_bad_input_exits_2_and_writes_nothing(tmp_path, capsys, monkeypatch, args, words):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "empty").mkdir()
    _sim_run(tmp_path / "a")
    before = sorted(p.name for p in tmp_path.rglob("*"))
    assert cli.main(["report", *args]) == 2
    assert words in capsys.readouterr().err
    assert sorted(p.name for p in tmp_path.rglob("*")) == before


def test_report_of_a_dou_folder_without_signals(tmp_path):
    """``pusupu dou`` writes a summary only, with peaks by method (dicts, not lists)."""
    from pusupu_sim.dou_example import PAPER_PEAKS_N
    d = tmp_path / "dou"
    d.mkdir()
    (d / "summary.json").write_text(json.dumps({
        "kind": "dou_example", "peak_branch_force_N": {"non_redundant": 660.0, "wls": 329.7},
        "per_branch_peak_N": {"non_redundant": [510.0, 260.0, 660.0, 253.0, 511.0, 0.0], "wls": [329.7] * 6},
        "paper_peak_branch_force_N": PAPER_PEAKS_N}))
    rows = report.paper_rows(json.loads((d / "summary.json").read_text()))
    assert rows[0][1:3] == ("660.0", "660 (numerical), 700 (measured)")
    text = report.render(report.load_runs([d]))
    assert "Peak |F_qi| per branch" in text and "no signals" in text and "dou_example" in text


def test_a_run_whose_bag_has_no_signals_still_gets_its_tables(tmp_path):
    d = tmp_path / "faulted"
    (d / "bag").mkdir(parents=True)                       # stopped before anything was recorded
    (d / "summary.json").write_text(json.dumps({"engine": "graph", "scenario": "x", "control_rate_hz": 1000,
                                                "fault": {"kind": "no_bag", "message": "no bag was written"}}))
    with pytest.raises(InputError):
        load_signals(d)
    text = report.render(report.load_runs([d]))
    assert "no signals in this run folder" in text and "no bag was written" in text
    assert 'class="plotly-graph-div' not in text


@pytest.mark.parametrize("case, content, words", [
    ("a_list", b"[1, 2]", ["top level", "'list'", "JSON object"]),
    ("not_utf8", b'{"scenario": "\xff\xfe"}', ["UTF-8", "byte 14"]),
    ("deep", b'{"a": ' + b"[" * 100_000 + b"]" * 100_000 + b"}", ["nesting depth"]),
    ("deep_40", b'{"a": ' + b"[" * 40 + b"]" * 40 + b"}", ["nesting depth"]),
    ("paper_5", {"paper": 5}, ["'paper' = 5", "an object"]),
    ("paper_pair", {"paper": dict(PAPER, position_error_mm={"imc": "x"})}, ["'paper.position_error_mm.imc' = 'x'"]),
    ("paper_source", {"paper": dict(PAPER, peak_branch_force_N={"source": 5})}, ["'paper.peak_branch_force_N.source'"]),
    ("three_E", {"branch_force_error_N": {"mean_abs": [1.0] * 3}}, ["'branch_force_error_N.mean_abs'", "6 numbers"]),
    ("peak_text", {"max_peak_branch_force_N": "big"}, ["'max_peak_branch_force_N' = 'big'"]),
    ("controller_list", {"position_controller": ["imc"]}, ["'position_controller'"]),
    ("dou_peaks", {"kind": "dou_example", "peak_branch_force_N": {"wls": "x"}}, ["'peak_branch_force_N'"]),
])
def test_a_bad_summary_exits_2_naming_file_and_key(tmp_path, capsys, case, content, words):
    """What the report reads of summary.json is checked before anything is written: a
    traceback before (a list, not UTF-8, 10^5 levels, a bad paper value)."""
    _, summary = _sim_run(tmp_path / "run")
    path = tmp_path / "run" / "summary.json"
    path.write_bytes(content if isinstance(content, bytes) else json.dumps(dict(summary, **content)).encode())
    out = tmp_path / "report.html"
    assert cli.main(["report", str(tmp_path / "run"), "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert "Traceback" not in err
    for w in [str(path), *words]:
        assert w in err, (w, err)
    assert not out.exists()
