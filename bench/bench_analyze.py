"""``pusupu analyze`` on a 10-minute run's bag: wall time and peak memory.

    ./with-venv python bench/bench_analyze.py [--duration 600] [--bag DIR] [--repeat 3]

The bag: a real ``pusupu run`` of 600 s takes about 10 minutes of a busy machine, so it
is written instead, with the project's recorder writer (``BagWriter``), from an
in-process run (``run_in_process``) of the same scenario and length: the topics, the
message layouts (each lockstep topic in its publisher's CDR template, padded as the
record blocks carry them) and the message counts a graph run records
(``src/pusupu_testing/pusupu_testing/inprocess_bag.py`` says exactly what). The scenario:
``tuning_waypoints``' tour repeated for ``--duration`` seconds. ``--bag DIR`` keeps the
bag in DIR (written once, reused when it is there).

Both inputs ``pusupu analyze`` takes are measured: the bag folder alone, and a run folder
around it (``config/`` and ``params.yaml`` as ``GraphRun.prepare`` writes them for the
tour, the bag linked in as ``bag/``), which adds the scenario, the gains and the parameters.

Each measurement is one ``pusupu analyze BAG --out NEW`` in a fresh child process, as a
user runs it (the interpreter's start-up and imports included): wall time measured by
this process (and, inside the child, the imports apart from the analysis), peak
memory the child's ``VmHWM`` (peak resident set, what the kernel counts), at the end
and after the imports. With and without ``--figures``; medians over ``--repeat`` runs. Goal (issue "Replay, analysis and scripting"): <= 30 s and <= 500 MB.

``--readers``: then one pass over every message of the bag, in a fresh child process
each, through the mcap library's public readers (``make_reader(...).iter_messages()``,
which seeks with the summary, and the linear ``NonSeekingReader``; the messages' bytes
only, not decoded: the least the public API costs) and through
the package's scanner (``pusupu_bag.fast_mcap_reader.scan_mcap``, chunk batches), and
``read_columns`` as ``pusupu analyze`` calls it: the figures the fast path is kept for.
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]


def peak_rss_MB() -> float:
    """This process's peak resident set [MB]: ``VmHWM`` of /proc/self/status, which a new
    program starts afresh (``getrusage``'s ``ru_maxrss`` keeps the high-water mark of the
    parent the child was forked from, here one that planned the 10-minute tour)."""
    with open("/proc/self/status") as f:
        for line in f:
            if line.startswith("VmHWM:"):
                return int(line.split()[1]) / 1024
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024


def child(argv: list[str]) -> int:
    """Run ``pusupu analyze ARGV`` here, as the ``pusupu`` console script does
    (``cli.main``); print as JSON the peak resident memory, the time the analyze path's
    imports took (numpy, mcap, rclpy for the CDR templates; matplotlib comes with the
    figures, in the analysis time: the same for any bag) and the time of the analysis itself."""
    t0 = time.perf_counter()
    from pusupu_analysis import analyze, results  # noqa: F401
    from pusupu import cli  # noqa: F401
    t1 = time.perf_counter()
    imports_rss = peak_rss_MB()
    code = cli.main(["analyze", *argv])
    t2 = time.perf_counter()
    print(json.dumps({"code": code, "maxrss_MB": peak_rss_MB(),
                      "imports_s": t1 - t0, "analysis_s": t2 - t1, "imports_MB": imports_rss}))
    return 0


def read_child(how: str, bag: str) -> int:
    """One pass over the bag's messages, ``how``: ``library`` (mcap's public reader),
    ``linear`` (its NonSeekingReader), ``scan`` (the scanner's batches) or ``columns`` (the analysis' read); prints JSON."""
    import pusupu_bag
    from mcap.reader import NonSeekingReader, make_reader
    from pusupu_analysis import results
    t0 = time.perf_counter()
    n = 0
    if how == "columns":
        n = sum(results.read_run_bag(Path(bag), with_pose=True).bag.counts.values())
    for f in (pusupu_bag.mcap_files(bag) if how != "columns" else []):
        if how in ("library", "linear"):
            with open(f, "rb") as stream:
                reader = make_reader(stream) if how == "library" else NonSeekingReader(stream, validate_crcs=True)
                for _, _, message in reader.iter_messages(log_time_order=False):
                    n += 1
        else:
            n += sum(len(b) for b in pusupu_bag.scan_mcap(f, batches=True) if isinstance(b, pusupu_bag.MessageBatch))
    print(json.dumps({"messages": n, "s": time.perf_counter() - t0, "maxrss_MB": peak_rss_MB()}))
    return 0


def measure_read(how: str, bag: Path) -> dict:
    r = subprocess.run([sys.executable, __file__, "--read-child", how, str(bag)], capture_output=True, text=True)
    if r.returncode != 0:
        raise SystemExit(f"reading with {how} failed: {r.stderr[-2000:]}")
    return json.loads(r.stdout.strip().splitlines()[-1])


def measure(bag: Path, figures: bool) -> dict:
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "out"
        argv = [str(bag), "--out", str(out), "--figures" if figures else "--no-figures"]
        t0 = time.perf_counter()
        r = subprocess.run([sys.executable, __file__, "--child", *argv], capture_output=True, text=True)
        wall = time.perf_counter() - t0
        if r.returncode != 0:
            raise SystemExit(f"pusupu analyze failed: {r.stderr[-2000:]}")
        got = json.loads(r.stdout.strip().splitlines()[-1])
        if got["code"] != 0:
            raise SystemExit(f"pusupu analyze exited {got['code']}: {r.stderr[-2000:]}")
        steps = json.loads((out / "summary.json").read_text())["steps"]["in_bag"]
    return {"wall_s": wall, "maxrss_MB": got["maxrss_MB"], "steps": steps, "imports_s": got["imports_s"],
            "analysis_s": got["analysis_s"], "imports_MB": got["imports_MB"]}


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--duration", type=float, default=600.0, help="sim time of the run [s] (default 600)")
    ap.add_argument("--bag", default=None, help="keep the bag in this folder (reused when it is there)")
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--readers", action="store_true", help="also time one pass with the library's readers and the scanner")
    ap.add_argument("--no-analyze", action="store_true", help="skip the pusupu analyze measurements")
    args = ap.parse_args()
    from pusupu_testing.inprocess_bag import run_folder_around, tour_scenario, write_run_bag
    tmp = tempfile.TemporaryDirectory()
    bag = Path(args.bag) if args.bag else Path(tmp.name) / "bag"
    folder = bag.parent                  # the tour's YAML beside the bag
    if not (bag / "metadata.yaml").is_file():
        t0 = time.perf_counter()
        info = write_run_bag(tour_scenario(folder, args.duration), bag)
        print(f"bag written in {time.perf_counter() - t0:.0f} s: {info['steps']} steps, {info['messages']} messages")
    size = sum(f.stat().st_size for f in bag.iterdir()) / 2**20
    meta = __import__("yaml").safe_load((bag / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    print(f"bag {bag}: {size:.0f} MB, {meta['message_count']} messages; load average "
          f"{os.getloadavg()[0]:.1f} (2 cores)")
    scenario = folder / "tour.yaml"
    inputs = [("bag folder", bag)]
    if scenario.is_file():
        inputs.append(("run folder", run_folder_around(bag, scenario, Path(tmp.name) / "run", link=True)))
    else:
        print(f"no {scenario} beside the bag: the run-folder form is not measured")
    for (form, path), figures in [(i, f) for i in inputs for f in (False, True)] if not args.no_analyze else []:
        runs = [measure(path, figures) for _ in range(args.repeat)]
        wall = [r["wall_s"] for r in runs]
        rss = [r["maxrss_MB"] for r in runs]
        imports = statistics.median(r["imports_s"] for r in runs)
        analysis = [r["analysis_s"] for r in runs]
        option = "--figures   " if figures else "--no-figures"
        print(f"pusupu analyze {form} {option}: process wall median {statistics.median(wall):.1f} s "
              f"[{min(wall):.1f}, {max(wall):.1f}] (imports {imports:.1f} s, analysis "
              f"{statistics.median(analysis):.1f} s [{min(analysis):.1f}, {max(analysis):.1f}]), peak RSS median "
              f"{statistics.median(rss):.0f} MB [{min(rss):.0f}, {max(rss):.0f}] (after the imports "
              f"{statistics.median(r['imports_MB'] for r in runs):.0f} MB), {runs[0]['steps']} steps "
              f"(goal <= 30 s, <= 500 MB)")
    if args.readers:
        for how, what in (("library", "mcap.reader.make_reader(...).iter_messages() (public API, bytes only)"),
                          ("linear", "mcap.reader.NonSeekingReader(validate_crcs=True).iter_messages() (bytes only)"),
                          ("scan", "pusupu_bag.fast_mcap_reader.scan_mcap(batches=True)"),
                          ("columns", "results.read_run_bag (read_columns, what analyze reads)")):
            runs = [measure_read(how, bag) for _ in range(args.repeat)]
            sec = [r["s"] for r in runs]
            print(f"one pass, {what}: median {statistics.median(sec):.1f} s [{min(sec):.1f}, {max(sec):.1f}], "
                  f"{runs[0]['messages']} messages, {1e6 * statistics.median(sec) / max(runs[0]['messages'], 1):.2f} "
                  f"us per message, peak RSS {statistics.median(r['maxrss_MB'] for r in runs):.0f} MB")
    return 0


if __name__ == "__main__":
    if len(sys.argv) > 1 and sys.argv[1] == "--child":
        sys.exit(child(sys.argv[2:]))
    if len(sys.argv) > 1 and sys.argv[1] == "--read-child":
        sys.exit(read_child(sys.argv[2], sys.argv[3]))
    sys.exit(main())
