"""``--scheduler ADDRESS``: ``pusupu compare`` and the tuning on an existing Dask cluster (a
``dask scheduler`` and a ``dask worker`` started here as separate processes, killed by
pid) give the numbers of a serial run, bit for bit."""

import json
import queue
import re
import subprocess
import sys
import threading
from pathlib import Path

import pytest

from pusupu_experiments import compare

BIN = Path(sys.executable).parent
ADDRESS = re.compile(r"Scheduler at:\s+(tcp://\S+)")


def _lines(stream, q):
    for line in stream:
        q.put(line)
    q.put(None)


def _start_scheduler(spawn, timeout_s=120.0) -> str:
    """``dask scheduler`` on a free port; its address from the line it logs on stderr."""
    proc = spawn([str(BIN / "dask"), "scheduler", "--host", "127.0.0.1", "--port", "0", "--no-dashboard"],
                 stderr=subprocess.PIPE, stdout=subprocess.DEVNULL, text=True)
    q: queue.Queue = queue.Queue()
    threading.Thread(target=_lines, args=(proc.stderr, q), daemon=True).start()
    seen = []
    while True:
        line = q.get(timeout=timeout_s)
        if line is None:
            raise AssertionError("dask scheduler ended before it said its address:\n" + "".join(seen))
        seen.append(line)
        if m := ADDRESS.search(line):
            return m.group(1)


@pytest.mark.slow
def test_compare_and_tuning_on_an_existing_scheduler_equal_the_serial_runs(tmp_path, spawn):
    from distributed import Client

    address = _start_scheduler(spawn)
    spawn([str(BIN / "dask"), "worker", address, "--nworkers", "1", "--nthreads", "1", "--no-dashboard"],
          stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    with Client(address, timeout="60s") as client:
        client.wait_for_workers(1, timeout=120)

    out = tmp_path / "on_scheduler"
    proc = subprocess.run([str(BIN / "pusupu"), "compare", "--quick", "--seeds", "2", "--scheduler", address,
                           "--out", str(out)], capture_output=True, text=True, timeout=900)
    assert proc.returncode == 0, proc.stderr
    remote = json.loads((out / "compare.json").read_text())
    _, serial = compare.run_compare(quick=True, out=tmp_path / "serial", jobs=0, seeds=2)
    for key, run in serial["runs"].items():
        assert remote["runs"][key]["E_N"] == run["E_N"], key
        assert [s["E_N"] for s in remote["runs"][key].get("per_seed", [])] == \
            [s["E_N"] for s in run.get("per_seed", [])], key
    assert remote["tables"] == json.loads(json.dumps(serial["tables"]))

    # the tuning: two controllers as two tasks on that worker, against a serial tuning
    results = {}
    for name, extra in (("remote", ["--scheduler", address]), ("serial", ["--jobs", "0"])):
        proc = subprocess.run([sys.executable, "-m", "pusupu_experiments.tuning", "--controllers", "pi", "fofpid",
                               "--budget", "2", "--explore", "1", "--duration", "0.05",
                               "--out", str(tmp_path / f"tuning_{name}")] + extra,
                              capture_output=True, text=True, timeout=900)
        assert proc.returncode == 0, proc.stderr
        data = json.loads((tmp_path / f"tuning_{name}" / "tuning.json").read_text())
        results[name] = [(r["controller"], r["best_gains"], [t["J_N"] for t in r["log"]]) for r in data["results"]]
    assert results["remote"] == results["serial"]
    assert [r[0] for r in results["remote"]] == ["pi", "fofpid"]


@pytest.mark.slow
def test_ctrl_c_cancels_the_dask_runs_closes_the_local_cluster_and_writes_a_partial_report(tmp_path, spawn):
    import os
    import signal

    import psutil

    out = tmp_path / "cmp"
    proc = spawn([str(BIN / "pusupu"), "compare", "--quick", "--seeds", "6", "--jobs", "2", "--out", str(out)],
                 stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    chunks: queue.Queue = queue.Queue()

    def read():
        while data := os.read(proc.stderr.fileno(), 4096):
            chunks.put(data.decode(errors="replace"))
        chunks.put(None)
    threading.Thread(target=read, daemon=True).start()
    seen = ""
    while not re.search(r"\b[1-9]\d*/28\b", seen):       # the bar: at least one of the 28 runs done
        chunk = chunks.get(timeout=600)
        assert chunk is not None, "pusupu compare ended before its first run:\n" + seen
        seen += chunk
    children = psutil.Process(proc.pid).children(recursive=True)
    assert len(children) >= 2                            # the workers (and their nannies)
    os.kill(proc.pid, signal.SIGINT)
    assert proc.wait(timeout=120) == 128 + signal.SIGINT
    gone, alive = psutil.wait_procs(children, timeout=60)
    assert not alive, [p.pid for p in alive]
    data = json.loads((out / "compare.json").read_text())
    assert data["stopped"]["signal"] == "SIGINT" and not data["complete"] and data["missing"]
    assert "**Partial report: stopped by SIGINT" in (out / "report.md").read_text()
