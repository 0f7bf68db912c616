"""pusupu_experiments.cluster (Dask) and ``pusupu compare --seeds``: serial, 1 and 2 local
workers give bitwise equal numbers; failures named; bad input refused; the bar appears."""

import json
import math
import operator
import socket
import subprocess
import sys
import threading
import time

import psutil
import pytest

from pusupu_experiments import cluster

from pusupu_experiments import compare
from pusupu_common.validation import InputError

from pusupu_testing.refusals import assert_process_refused, exit_code, nothing_written, refused
from pusupu_testing.commands import PUSUPU

UNREACHABLE = "tcp://127.0.0.1:9"       # the discard port: nothing listens there


@pytest.mark.parametrize("workers", [0, 2])
def test_run_jobs_keeps_job_order_and_names_a_failed_job(workers):
    """Serially and on a local Dask cluster of two worker processes (about 3 s: the fast
    tier's Dask run; compare's own jobs on Dask: the slow tests below)."""
    jobs = list(range(40))
    assert cluster.run_jobs(operator.neg, jobs, workers=workers) == [-j for j in jobs]
    arrived = []
    with pytest.raises((cluster.JobFailed, ValueError)) as info:
        cluster.run_jobs(math.sqrt, [4.0, 9.0, -1.0, 16.0], workers=workers, label=lambda j: f"sqrt({j})",
                         on_result=lambda i, r: arrived.append((i, r)))
    if workers:
        exc = info.value
        assert isinstance(exc, cluster.JobFailed) and exc.index == 2
        assert "job 3 (sqrt(-1.0)) failed on the local Dask cluster (2 worker processes): ValueError" in str(exc)
    else:                              # serially: the job's own exception, as a plain loop raises it
        assert "math domain error" in str(info.value)
        assert arrived == [(0, 2.0), (1, 3.0)]


@pytest.mark.slow                           # waits out the scheduler timeout (10 s)
def test_bad_worker_counts_and_an_unreachable_scheduler_are_refused():
    for bad in (-1, 1.5, "2"):
        with pytest.raises(InputError, match="--jobs"):
            cluster.check_workers("--jobs", bad)
    t0 = time.monotonic()
    with pytest.raises(InputError, match=r"--scheduler.*tcp://127\.0\.0\.1:9"):
        cluster.check_scheduler(UNREACHABLE)
    assert time.monotonic() - t0 < cluster.SCHEDULER_TIMEOUT_S + 20


@pytest.mark.slow
def test_serial_one_and_two_local_workers_give_bitwise_equal_numbers(tmp_path):
    results = {}
    for jobs in (0, 1, 2):
        _, results[jobs] = compare.run_compare(quick=True, out=tmp_path / f"jobs{jobs}", jobs=jobs, seeds=2)
    ref = results[0]
    assert ref["complete"] and not ref["faults"]
    noisy = [k for k in ref["runs"] if k.endswith("noise")]
    assert len(noisy) == 4 and all(ref["runs"][k]["seeds"] == [1, 2] for k in noisy)
    for jobs in (1, 2):
        for key, run in ref["runs"].items():
            other = results[jobs]["runs"][key]
            assert other["E_N"] == run["E_N"], (jobs, key)                 # == on floats: bitwise
            assert other["position_error_mm"] == run["position_error_mm"], (jobs, key)
            assert [(s["seed"], s["E_N"]) for s in other.get("per_seed", [])] == \
                [(s["seed"], s["E_N"]) for s in run.get("per_seed", [])], (jobs, key)
        assert results[jobs]["tables"] == ref["tables"]     # means, intervals, p-values, verdicts
    # the two seeds' noise differs; base and new of a noisy cell saw the same seeds
    for key in noisy:
        e1, e2 = (s["E_N"] for s in ref["runs"][key]["per_seed"])
        assert e1 != e2
    stats = ref["tables"]["table_iii"]["noise"]["statistics"]
    assert stats["seeds"] == [1, 2] and len(stats["paired_test"]) == 6


@pytest.mark.slow
def test_one_seed_keeps_the_numbers_of_a_single_run_and_the_bar_appears(tmp_path):
    """``pusupu compare --quick`` (default: one seed, one local Dask worker) as a user runs it:
    each cell's E is the E of run_in_process on the scenario as shipped (load_cell.seed 1)."""
    from pusupu_sim.engine import run_in_process
    from pusupu_scenarios.scenario import load_robot_scenario

    out = tmp_path / "cmp"
    proc = subprocess.run([PUSUPU, "compare", "--quick", "--out", str(out)], capture_output=True, text=True,
                          timeout=600)
    assert proc.returncode == 0, proc.stderr
    assert "compare runs" in proc.stderr and "8/8" in proc.stderr          # the tqdm bar over the tasks
    data = json.loads((out / "compare.json").read_text())
    assert data["n_seeds"] == 1 and data["seeds"] == [1]
    scenario = load_robot_scenario(compare.SCENARIO)
    assert scenario.load_cell_seed == compare.FIRST_SEED
    for pos, force, cond in (("three_loop", "pi", "noise"), ("imc", "fofpid", "clean")):
        rec = run_in_process(scenario, pos, force, load_cell_noise_std_N=5.0 if cond == "noise" else 0.0,
                             duration_s=compare.QUICK_DURATION_S)
        run = data["runs"][compare.run_key(pos, force, cond)]
        assert run["E_N"] == compare.cell_numbers(rec)["E_N"]
        assert "per_seed" not in run
    report = (out / "report.md").read_text()
    assert "95 % CI" not in report and "| branch | E pi [N] | E fuzzy_pid [N] |" in report


@pytest.mark.slow
def test_the_noise_free_run_does_not_depend_on_the_seed_and_the_noisy_one_does():
    from pusupu_sim.engine import run_in_process
    from pusupu_scenarios.scenario import load_robot_scenario

    scenario = load_robot_scenario(compare.SCENARIO)
    e = {(noise, seed): compare.cell_numbers(run_in_process(
        scenario.with_load_cell_seed(seed), "imc", "fuzzy_pid", load_cell_noise_std_N=noise,
        duration_s=0.05))["E_N"] for noise in (0.0, 5.0) for seed in (1, 2)}
    assert e[(0.0, 1)] == e[(0.0, 2)]
    assert e[(5.0, 1)] != e[(5.0, 2)]


@pytest.mark.parametrize("argv, quantity", [
    (["--seeds", "0"], "--seeds"), (["--seeds", "-1"], "--seeds"), (["--jobs", "-1"], "--jobs"),
    (["--engine", "graph", "--seeds", "3"], "--seeds"),
    (["--jobs", "1000000"], f"0 .. {cluster.max_workers()}"),
    (["--seeds", "10000000"], f"1 .. {compare.MAX_SEEDS}"),
    (["--noise-std", "1e300"], "(0.0, 1000.0]"),
    (["--scheduler", "tls://127.0.0.1:8786"], "plain TCP"),
    (["--scheduler", "ucx://127.0.0.1:8786"], "plain TCP"),
])
def test_bad_counts_exit_2_naming_the_option_and_write_nothing(tmp_path, runs_root, capsys, argv, quantity):
    """Refused before anything runs: checked in process (``cli.main``), and the first case
    also through the console script (the process boundary adds nothing else)."""
    from pusupu import cli
    out = tmp_path / "cmp"
    argv = ["compare", "--quick", "--out", str(out)] + argv
    refused(capsys, exit_code(cli.main, argv), quantity)
    if quantity == "--seeds" and argv[-1] == "0":
        proc = subprocess.run([PUSUPU] + argv, capture_output=True, text=True, timeout=120)
        assert_process_refused(proc, quantity)
    nothing_written(runs_root, out)


@pytest.mark.slow                           # waits out the scheduler timeout (10 s)
@pytest.mark.parametrize("command", [
    [PUSUPU, "compare", "--quick"],
    [sys.executable, "-m", "pusupu_experiments.tuning", "--budget", "2", "--explore", "0", "--duration", "0.05"],
])
def test_an_unreachable_scheduler_exits_2_naming_it_and_writes_nothing(tmp_path, command):
    out = tmp_path / "out"
    t0 = time.monotonic()
    proc = subprocess.run(command + ["--out", str(out), "--scheduler", UNREACHABLE], capture_output=True,
                          text=True, timeout=120)
    assert proc.returncode == 2, proc.stderr
    assert "--scheduler" in proc.stderr and UNREACHABLE in proc.stderr
    assert time.monotonic() - t0 < 100
    assert not out.exists()


def test_resources_are_bounded_by_documented_constants(tmp_path, capsys):
    """--jobs at most 4 per usable CPU, --seeds at most compare.MAX_SEEDS (sensitivity's
    bound too), --noise-std at most the plant node's range (--load-cell-noise-std's)."""
    from pusupu import cli
    from pusupu_experiments import sensitivity
    from pusupu.cli_options import noise_std_limit_N
    from pusupu_plant_sim.plant_params import SCHEMA
    assert cluster.max_workers() >= cluster.WORKERS_PER_CPU == 4
    assert cluster.check_workers("--jobs", cluster.max_workers()) == cluster.max_workers()
    with pytest.raises(InputError, match="0 .. "):
        cluster.check_workers("--jobs", cluster.max_workers() + 1)
    assert compare.noise_seeds(compare.MAX_SEEDS)[-1] == compare.FIRST_SEED + compare.MAX_SEEDS - 1
    with pytest.raises(InputError, match="--seeds"):
        compare.noise_seeds(compare.MAX_SEEDS + 1)
    assert sensitivity.MAX_SEEDS == compare.MAX_SEEDS
    assert noise_std_limit_N() == SCHEMA["load_cell_noise_std_N"].range[1] == 1000.0
    out = tmp_path / "never"
    for argv in (["sensitivity", "--quick", "--jobs", "1000000"], ["compare", "--quick", "--noise-std", "1000.5"]):
        assert cli.main(argv + ["--out", str(out)]) == 2
        assert "is not allowed" in capsys.readouterr().err and not out.exists()


@pytest.mark.parametrize("address", ["tls://127.0.0.1:8786", "ucx://127.0.0.1:8786", "ws://127.0.0.1:8786",
                                     "inproc://x", "http://127.0.0.1:8786", "tcp://127.0.0.1:99999", "tcp://:8786",
                                     "tcp://127.0.0.1", "", 5])
def test_a_scheduler_address_other_than_plain_tcp_is_refused_at_once(address):
    with pytest.raises(InputError, match="plain TCP") as info:
        cluster.check_scheduler(address)
    assert repr(address) in str(info.value)
    assert cluster.scheduler_address("127.0.0.1:8786") == "tcp://127.0.0.1:8786"


def tcp_listeners(procs) -> set:
    out = set()
    for p in procs:
        try:
            out |= {(p.pid, c.laddr) for c in p.net_connections(kind="tcp") if c.status == psutil.CONN_LISTEN}
        except psutil.NoSuchProcess:
            pass
    return out


@pytest.mark.slow
def test_a_local_cluster_listens_on_localhost_only():
    """The LocalCluster run_jobs makes (scheduler and dashboard in this process, a nanny and
    a worker per worker process) binds 127.0.0.1 only, looked at while it runs."""
    me = psutil.Process()
    before = tcp_listeners([me])
    seen: list[set] = []

    def look(i, result):
        seen.append(tcp_listeners([me, *me.children(recursive=True)]) - before)

    assert cluster.run_jobs(operator.neg, [1, 2], workers=2, on_result=look) == [-1, -2]
    listeners = seen[0]
    # the scheduler, its dashboard, and per worker process a nanny and a worker (each a port)
    assert len(listeners) >= 6, listeners
    assert {addr.ip for _, addr in listeners} == {"127.0.0.1"}, listeners


@pytest.fixture
def mute_server():
    """A TCP server on 127.0.0.1 that accepts every connection and never sends a byte."""
    server = socket.socket()
    server.bind(("127.0.0.1", 0))
    server.listen(16)
    held = []

    def serve():
        while True:
            try:
                held.append(server.accept()[0])
            except OSError:            # closed below
                return

    threading.Thread(target=serve, daemon=True).start()
    try:
        yield f"tcp://127.0.0.1:{server.getsockname()[1]}"
    finally:
        server.close()
        for c in held:
            c.close()


@pytest.mark.slow                           # waits out the scheduler timeout (10 s)
def test_a_scheduler_that_accepts_and_never_answers_exits_2(tmp_path, mute_server):
    """distributed's own connect waits for the handshake without a timeout (minutes); the
    whole exchange is bounded by SCHEDULER_TIMEOUT_S. The subprocess timeout only guards
    against hanging."""
    out = tmp_path / "out"
    t0 = time.monotonic()
    proc = subprocess.run([PUSUPU, "compare", "--quick", "--out", str(out), "--scheduler", mute_server],
                          capture_output=True, text=True, timeout=300)
    assert proc.returncode == 2, proc.stderr
    assert mute_server in proc.stderr and f"answering within {cluster.SCHEDULER_TIMEOUT_S:g} s" in proc.stderr
    assert "Traceback" not in proc.stderr and not out.exists()
    assert time.monotonic() - t0 < cluster.SCHEDULER_TIMEOUT_S + 90      # start-up on a busy machine
