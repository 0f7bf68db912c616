"""A run whose parameters changed while it ran cannot pass for a clean one: the summary's
flags (from the bag, as ``pusupu run`` and ``pusupu analyze`` make them), the warnings
``pusupu run`` prints, the report's note, and ``pusupu run``'s exit code. The bag is
written from an in-process run (pusupu_testing.inprocess_bag) with the ParameterEvents a node
sends, so when each change came is known exactly: one during the run, one at its last
step (accepted, never used)."""
from __future__ import annotations

import json
import os
import subprocess

import pytest

from pusupu_testing.inprocess_bag import run_folder_around, tour_scenario, write_run_bag
from pusupu_testing.commands import PUSUPU

from pusupu_bringup import orchestrator  # noqa: E402

from pusupu_analysis import report  # noqa: E402



@pytest.mark.slow
def test_changes_during_the_run_and_after_its_last_step_are_flagged(tmp_path):
    sc = tour_scenario(tmp_path, 1.0)
    made = write_run_bag(sc, tmp_path / "bag", parameter_events=[
        ("plant", 100, {"load_cell_noise_std_N": 1000.0}), ("dsp", -1, {"fofpid.k_i": 1e6})])
    last = made["steps"] - 1
    run = run_folder_around(tmp_path / "bag", sc, tmp_path / "run")
    out = tmp_path / "analyzed"
    r = subprocess.run([PUSUPU, "analyze", str(run), "--out", str(out), "--no-figures"], capture_output=True,
                       text=True, timeout=300, env=dict(os.environ, PUSUPU_RUNS=str(tmp_path / "runs")))
    assert r.returncode == 0, r.stderr[-3000:]
    s = json.loads((out / "summary.json").read_text())
    dt_s = 1.0 / s["control_rate_hz"]
    assert s["parameters_changed_during_run"] is True
    noise, k_i = s["parameter_changes"]
    assert (noise["node"], noise["parameter"], noise["to"], noise["took_effect"]) == (
        "plant", "load_cell_noise_std_N", 1000.0, True)
    assert (k_i["node"], k_i["parameter"], k_i["to"], k_i["took_effect"]) == ("dsp", "fofpid.k_i", 1e6, False)
    assert k_i["sim_time_s"] == pytest.approx(last * dt_s)
    assert s["parameter_changes_without_effect"] == [k_i]
    # what pusupu run prints of it
    warnings = orchestrator.parameter_change_warnings(s)
    assert len(warnings) == 2
    assert "the parameters changed while the run ran (2 changes" in warnings[0]
    assert "plant.load_cell_noise_std_N -1.0 -> 1000.0" in warnings[0] and "--lock-parameters" in warnings[0]
    assert warnings[1].startswith("dsp.fofpid.k_i") and "after the run's last step: no step used it" in warnings[1]
    # and the report says it at the top of the run
    page = report.render([{"label": "run", "dir": run, "summary": s, "signals": {}, "no_signals": "none"}])
    assert page.count('class="warning"') == 2 and "data-parameters-changed" in page
    assert "plant.load_cell_noise_std_N: -1 -&gt; 1000" in page and "no step used them: dsp.fofpid.k_i" in page


def test_a_run_without_changes_has_no_warning():
    s = {"parameters_changed_during_run": False, "parameter_changes": [], "parameter_changes_without_effect": []}
    assert orchestrator.parameter_change_warnings(s) == [] and report.parameter_change_notes(s) == []
