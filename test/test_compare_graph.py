"""``pusupu compare --engine graph``: Tables III and IV from recorded graph runs.

The --quick matrix (eight runs of the first 0.4 s of the Dou circle) once through the
ROS 2 graph (each run a ``pusupu run`` with its bag) and once in process: every number
of every table and every run is the same, exactly (the graph computes what the
in-process engine computes, in the same order, on the same float64 values).
"""
from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from pusupu_experiments import compare

# what is allowed to differ: how it ran, not what it computed
NOT_NUMBERS = {"engine", "wall_time_s", "figures", "folder"}


def _numbers(cell: dict) -> dict:
    return {k: v for k, v in cell.items() if k not in NOT_NUMBERS}


def _table_lines(report: str) -> list[str]:
    return [line for line in report.splitlines() if line.startswith("|") or line.startswith("**Result:**")]


@pytest.mark.slow
def test_graph_compare_equals_in_process_number_for_number(tmp_path, ros_env):
    _, ref = compare.run_compare(quick=True, out=tmp_path / "in_process", jobs=2)   # jobs: numbers unchanged
    out = tmp_path / "graph"
    _, got = compare.run_compare(quick=True, out=out, engine="graph", command="pusupu compare --quick --engine graph")
    assert got["faults"] == {} and got["complete"], got["faults"]
    assert set(got["runs"]) == set(ref["runs"]) == {compare.run_key(*r) for r in compare.matrix()}
    for key, cell in got["runs"].items():
        assert cell["engine"] == "graph"
        assert cell["steps"] == ref["runs"][key]["steps"] == 401      # 0 .. 0.400 s at 1 kHz
        assert _numbers(cell) == _numbers(ref["runs"][key]), key
        # each run in its own folder, with its bag, summary and figures
        run = out / cell["folder"]
        assert (run / "bag" / "metadata.yaml").is_file() and list((run / "bag").glob("*.mcap"))
        summary = json.loads((run / "summary.json").read_text())
        assert summary["engine"] == "graph" and summary["fault"] is None
        assert summary["steps"] == {"planned": 401, "in_bag": 401}
        assert summary["force_controller"] == cell["force_controller"]
        assert summary["load_cell_noise_std_N"] == cell["load_cell_noise_std_N"]
        # the run's own summary (from the same bag) agrees with the compare's numbers
        assert summary["branch_force_error_N"]["mean_abs"] == cell["E_N"]
        for fig in cell["figures"]:
            assert (out / fig).is_file(), fig
    assert got["tables"] == ref["tables"]
    # the reports' tables are the same text
    report = (out / "report.md").read_text()
    assert "Engine: the ROS 2 graph" in report
    ref_lines = [line for line in _table_lines((tmp_path / "in_process" / "report.md").read_text())]
    # four tables of (result, header, rule, six branches), the position table's two header rows and eight runs
    assert _table_lines(report) == ref_lines and len(ref_lines) == 4 * 9 + 2 + 8


def _children(pid: int) -> list[int]:
    """The pids whose parent is ``pid`` (the graph run's node processes)."""
    out = []
    for d in Path("/proc").iterdir():
        if d.name.isdigit():
            try:
                if int((d / "stat").read_text().rsplit(")", 1)[1].split()[1]) == pid:
                    out.append(int(d.name))
            except (OSError, IndexError, ValueError):
                pass
    return out


def _gone(pid: int) -> bool:
    try:
        return Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0] == "Z"
    except OSError:
        return True


@pytest.mark.slow
def test_ctrl_c_stops_the_graph_run_and_writes_a_partial_report(tmp_path, spawn):
    out = tmp_path / "cmp"
    p = spawn([sys.executable, "-m", "pusupu.cli", "compare", "--quick", "--engine", "graph",
               "--out", str(out)], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    deadline = time.monotonic() + 120
    kids: list[int] = []
    while len(kids) < 5:            # every node of the first graph run is up
        assert p.poll() is None and time.monotonic() < deadline, "the graph run's nodes did not start"
        kids = _children(p.pid)
        time.sleep(0.1)
    os.kill(p.pid, signal.SIGINT)    # as Ctrl-C: the nodes are in their own session, the orchestrator stops them
    _, err = p.communicate(timeout=120)
    assert p.returncode == 128 + signal.SIGINT, err[-3000:]
    assert all(_gone(k) for k in kids)
    data = json.loads((out / "compare.json").read_text())
    order = [compare.run_key(*r) for r in compare.matrix()]
    during = data["stopped"]["during"]
    assert data["stopped"]["signal"] == "SIGINT" and not data["complete"]
    assert data["missing"] == order[order.index(during):] and set(data["runs"]) == set(order) - set(data["missing"])
    report = (out / "report.md").read_text()
    assert f"**Partial report: stopped by SIGINT during {during}** (its folder `{during}/`" in report
    assert "missing runs: " + ", ".join(data["missing"]) in report
    # the stopped run's own folder says it was stopped by the signal
    summary = json.loads((out / during / "summary.json").read_text())
    assert summary["fault"]["kind"] == "signal"
    assert "partial report, missing: " in err
