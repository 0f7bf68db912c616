"""``pusupu report`` opened in a real headless browser (Chromium from Debian's packages,
installed here with apt-get when it is missing).

How the browser is checked: ``--dump-dom`` after a virtual-time budget, i.e. the DOM
once every script ran. The page itself records script errors (window.onerror, rejected
promises, console.error) in ``<pre id="report-errors">`` and the number of drawn plots
in ``<body data-plots-rendered>``; Chromium's own log (``--enable-logging=stderr
--v=0``) must also show no console message at all. No network: every host name is
mapped to nothing (``--host-resolver-rules``), so a report that needed a CDN would fail.
A page with a planted error must be caught by the same check.
"""
from __future__ import annotations

import os
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from pusupu_testing.scenarios import write_scenario

pytestmark = pytest.mark.slow

CHROMIUM = "/usr/bin/chromium"


@pytest.fixture(scope="module")
def chromium() -> str:
    """Debian's Chromium; installed with apt-get (as root) when missing."""
    if not Path(CHROMIUM).exists():
        if os.geteuid() != 0:
            pytest.fail("chromium is missing and installing it needs root: apt-get install chromium")
        env = dict(os.environ, DEBIAN_FRONTEND="noninteractive")
        subprocess.run(["apt-get", "update"], check=True, capture_output=True, env=env, timeout=900)
        subprocess.run(["apt-get", "install", "-y", "--no-install-recommends", "chromium"], check=True,
                       capture_output=True, env=env, timeout=1800)
    return CHROMIUM


def open_in_browser(chromium: str, page: Path, tmp_path: Path) -> tuple[str, str]:
    """(DOM after the scripts ran, Chromium's log) of ``page``."""
    profile = tmp_path / f"profile-{page.stem}"
    cmd = [chromium, "--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
           "--disable-background-networking", "--disable-component-update", "--disable-sync",
           f"--user-data-dir={profile}", "--enable-logging=stderr", "--v=0",
           "--host-resolver-rules=MAP * ~NOTFOUND", "--virtual-time-budget=20000",
           "--dump-dom", page.resolve().as_uri()]
    p = subprocess.run(cmd, capture_output=True, text=True, timeout=300)
    assert p.returncode == 0, p.stderr[-2000:]
    return p.stdout, p.stderr


def problems(dom: str, log: str) -> list[str]:
    out = []
    m = re.search(r'<pre id="report-errors"[^>]*>(.*?)</pre>', dom, re.S)
    if m is None:
        out.append("no report-errors element")
    elif m.group(1).strip():
        out.append("page errors: " + m.group(1).strip())
    out += [line for line in log.splitlines() if ":CONSOLE" in line]
    return out


def rendered(dom: str) -> tuple[int, int]:
    body = re.search(r"<body([^>]*)>", dom).group(1)
    got = re.search(r'data-plots-rendered="(\d+)"', body)
    want = re.search(r'data-plots-expected="(\d+)"', body)
    return (int(got.group(1)) if got else -1), (int(want.group(1)) if want else -1)


def pusupu(*args, timeout=300):
    p = subprocess.run([sys.executable, "-m", "pusupu.cli", *map(str, args)], capture_output=True,
                       text=True, timeout=timeout, env=os.environ.copy())
    assert p.returncode == 0, p.stderr[-3000:]
    return p


def test_report_of_a_graph_run_and_a_simulate_run_renders(tmp_path, chromium, ros_env):
    from pusupu_analysis.run_signals import load_signals
    sc = write_scenario(tmp_path)
    pusupu("run", "--no-progress", "--scenario", sc, "--out", tmp_path / "graph")
    pusupu("simulate", "--scenario", sc, "--out", tmp_path / "sim")
    # one loader for both kinds of run folder: the same signals under the same names
    g, s = load_signals(tmp_path / "graph"), load_signals(tmp_path / "sim")
    np.testing.assert_allclose(g["t_s"], s["t_s"], rtol=0, atol=1e-12)   # k * dt, computed two ways
    for name in ("position_error_m", "branch_force_N", "branch_force_reference_N", "load_cell_N"):
        np.testing.assert_array_equal(g[name], s[name], err_msg=name)

    pusupu("report", tmp_path / "graph")
    single = tmp_path / "graph" / "report.html"
    pusupu("report", tmp_path / "graph", tmp_path / "sim", "--out", tmp_path / "both.html")
    # (page, plots, line traces): 5 following errors, 6 forces + 6 setpoints, 6 force errors
    for page, n_plots, n_lines in ((single, 3, 23), (tmp_path / "both.html", 2 + 3 + 3, 46)):
        text = page.read_text()
        # self-contained: no script or stylesheet from elsewhere (and the browser has no network)
        assert not re.search(r"<script[^>]+src=|<link[^>]+href=", text)
        dom, log = open_in_browser(chromium, page, tmp_path)
        assert problems(dom, log) == []
        assert rendered(dom) == (n_plots, n_plots)
        # every plot drew its traces: line paths with data (the legend adds its own)
        assert dom.count('class="plotly-graph-div') == n_plots
        lines = re.findall(r'class="js-line"[^>]* d="M[^"]{40,}', dom) + \
            re.findall(r'd="M[^"]{40,}"[^>]*class="js-line"', dom)
        assert len(lines) == n_lines
    assert "Against the papers" in text and "Comparison" in text


def test_the_check_catches_a_broken_page(tmp_path, chromium):
    page = tmp_path / "broken.html"
    page.write_text(_broken_page())
    dom, log = open_in_browser(chromium, page, tmp_path)
    found = problems(dom, log)
    assert any("planted" in p for p in found) and any("TypeError" in p for p in found)


def _broken_page() -> str:
    """The report's own error capture and two planted faults."""
    from pusupu_analysis.report import ERROR_CAPTURE_SCRIPT
    return ("<!DOCTYPE html><html><head><script>" + ERROR_CAPTURE_SCRIPT + "</script></head><body>"
            '<pre id="report-errors" hidden></pre>'
            "<script>console.error('planted'); null.x;</script></body></html>")
