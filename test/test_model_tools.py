"""The model checks in ``tools/`` whose figures docs/design.md §7.3 and §7.6 quote, run
as the docs tell a user to run them; their printed figures against the documented ones."""
from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


def run_tool(name: str, *args) -> str:
    r = subprocess.run([sys.executable, f"tools/{name}", *args], cwd=ROOT, capture_output=True, text=True,
                       timeout=600)
    assert r.returncode == 0, r.stderr[-3000:]
    return r.stdout


@pytest.mark.slow          # two full-length simulations in a child process
def test_load_cell_offset_is_the_documented_within_period_artefact():
    """§7.3: with the filter's lag removed, the cell reads a median +0.43 N above the
    recorded branch force at 1 kHz, 5-95 % within [+0.00, +0.54] N, and about 3.5 times
    less at 2 kHz (the within-period kinematics shrink with the period). 0.02 N: the
    docs' rounding plus room for a last-digit change of the controllers' arithmetic."""
    out = run_tool("load_cell_offset.py", "--rates", "1000,2000")
    rows = re.findall(r"cell - filter\(F6\) median ([+-][0-9.]+) N, 5-95 % \[([+-][0-9.]+), ([+-][0-9.]+)\] N", out)
    (m1, lo1, hi1), (m2, _, _) = [tuple(map(float, r)) for r in rows]
    assert abs(m1 - 0.43) <= 0.02 and abs(lo1 - 0.00) <= 0.02 and abs(hi1 - 0.54) <= 0.02, out
    assert abs(m2 - 0.12) <= 0.02 and m2 < m1 / 3, out


def test_friction_reversal_work_is_the_documented_size():
    """§7.6 and the README: at 1.05 T_S from 0.1 rad/s friction does +2.95e-8 J in one
    sub-step; the largest over the sweep is 1.5e-7 J; every run dissipates in total."""
    out = run_tool("friction_reversal_work.py")
    case = re.search(r"^\s+1\.05\s+0\.10\s+([0-9.e+-]+)\s+\d+\s+stick", out, re.M)
    assert case and abs(float(case.group(1)) - 2.95e-8) <= 0.01e-8, out
    worst = re.search(r"largest positive work in one sub-step: ([0-9.e+-]+) J", out)
    assert worst and abs(float(worst.group(1)) - 1.5e-7) <= 0.05e-7, out
    totals = [float(line.split()[-2]) for line in out.splitlines() if re.match(r"^\s+\d\.\d\d\s", line)]
    assert len(totals) == 20 and max(totals) < 0.0, out
