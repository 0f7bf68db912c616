"""The ROS 2 graph's costs and its real-time behaviour, in one run on this machine.

    ./with-venv python bench/bench_graph.py [--scenario dou_circle] [--n 1000] [--repeat 5]
        [--no-observer] [--no-realtime] [--no-search] [--search-range 1000 4000] [--search-steps 6]
        [--set NODE.PARAM=VALUE ...] [--chain-priority P [P ...]] [--rt-repeat 3] [--tour-s 60]

Prints, in this order:

1. the rclpy round trip between two processes (bench_rtt.py's ping/pong on the
   EventsExecutor the nodes use): median and p99 [ms];
2. the lockstep graph (``pusupu run``'s GraphRun: five processes) on the scenario,
   ``--repeat`` runs: per run the real-time factor (sim time / wall time from the plant's
   activation to its last step) and the CPU per step of each process (/proc, during that
   window), then the median over the runs; published == recorded on every topic;
3. the same with an observer: one more rclpy process (SingleThreadedExecutor, reliable
   keep-last 10, deserializing every message, as ``ros2 topic echo`` does) subscribed at
   full rate to ``/pusupu/joint_states`` and ``/pusupu/load_cell``, runs alternating
   with the plain ones, back to back, and the share of the samples it got;
   2 and 3 at each ``--chain-priority`` (default: graph.yaml's real-time 50, and 0 = normal
   scheduling, the lockstep default), alternating, so the lever is measured back to back;
4. real time (``--realtime``: the plant's servo loop on absolute wall-clock ticks, the
   critical chain SCHED_FIFO) at 1 kHz (``--rt-repeat`` runs, and their median) and at
   the PMAC's 2.259 kHz: late ticks (a command not in by its tick's deadline), lateness
   against each tick's own deadline (median, p99, max) and the accumulated lag, fault or
   none, branch-force error E against a lockstep run's at the same rate, CPU per step
   (summary.json's ``cpu_us_per_step``); then ``--rt-repeat`` runs of
   a ``--tour-s`` tour at 1 kHz (``tuning_waypoints``' poses repeated, as the tests'
   ``tour_scenario`` makes it; 0: none), E against one lockstep run of it;
5. the highest control rate whose real-time run has <= 0.1 % late ticks and no fault
   (bisection over ``--search-range`` in ``--search-steps`` runs, one per rate: a rate's
   late ticks vary from run to run, so the answer is that of this run of the bench).

The machines are shared: the load average is printed at the start and the end; compare
figures measured back to back, and CPU per step rather than wall-clock rates.
"""

from __future__ import annotations

import argparse
import os
import signal
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np
import yaml

import bench_rtt  # the round-trip code, reused rather than copied (python puts bench/ first on sys.path)

from pusupu_common import contract  # noqa: E402

OBSERVED = (contract.TOPIC_JOINT_STATES, contract.TOPIC_LOAD_CELL)
PMAC_RATE_HZ = 1e6 / 442.7          # the PMAC's servo period, 442.7 us


# --------------------------------------------------------------------------- the observer

def run_observer() -> int:
    """Child mode: subscribe like ``ros2 topic echo`` and count until SIGINT."""
    import rclpy
    from geometry_msgs.msg import WrenchStamped
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from sensor_msgs.msg import JointState
    rclpy.init()
    node = rclpy.create_node("bench_observer")
    counts = {t: 0 for t in OBSERVED}

    def cb(topic):
        def on(msg):
            counts[topic] += 1
        return on
    qos = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)
    node.create_subscription(JointState, OBSERVED[0], cb(OBSERVED[0]), qos)
    node.create_subscription(WrenchStamped, OBSERVED[1], cb(OBSERVED[1]), qos)
    try:
        rclpy.spin(node)
    except (KeyboardInterrupt, Exception):  # noqa: BLE001 - shut down by SIGINT
        pass
    print(" ".join(f"{t}={n}" for t, n in counts.items()), flush=True)
    return 0


def start_observer() -> subprocess.Popen:
    return subprocess.Popen([sys.executable, __file__, "--observer"], stdout=subprocess.PIPE, text=True,
                            env=os.environ.copy(), start_new_session=True)


def stop_observer(p: subprocess.Popen) -> str:
    os.kill(p.pid, signal.SIGINT)
    try:
        out, _ = p.communicate(timeout=20)
    except subprocess.TimeoutExpired:
        os.kill(p.pid, signal.SIGKILL)
        out, _ = p.communicate(timeout=5)
    return out.strip()


# --------------------------------------------------------------------------- graph runs

def scenario_data(scenario: str) -> dict:
    from pusupu_scenarios.scenario_files import resolve
    return yaml.safe_load(Path(resolve(scenario)).read_text())


def scenario_at_rate(scenario: str, rate_hz: float, tmp: Path) -> str:
    data = scenario_data(scenario)
    data["control_rate_hz"] = float(rate_hz)
    path = tmp / f"scenario_{rate_hz:.0f}hz.yaml"
    path.write_text(yaml.safe_dump(data))
    return str(path)


def graph_run(scenario: str, out: Path, realtime: bool, sets: list[str], chain_priority: int) -> dict:
    from pusupu_bringup.graph_params import parse_sets
    from pusupu_bringup.orchestrator import GraphRun
    run = GraphRun(scenario, "imc", "fofpid", realtime=realtime, cfg={"chain_priority": chain_priority},
                   overrides=parse_sets(sets), progress=False)
    run.prepare(out)
    run.execute()
    s = run.finish() or {}
    s["_fault"] = run.fault
    return s


def e_mean(s: dict) -> float:
    e = (s.get("branch_force_error_N") or {}).get("mean_abs")
    return float(np.mean(e)) if e else float("nan")


def print_lockstep(s: dict, label: str, seen: str | None = None) -> dict:
    """One lockstep run's line; ``seen``: the observer's counts ("topic=n ..."), if one watched."""
    cpu = dict(s["cpu_us_per_step"])      # summary.json's, per process and the nodes' sum
    total = cpu.pop("nodes")
    share = None
    if seen is not None:
        counts = [int(kv.rpartition("=")[2]) for kv in seen.split()]
        share = min(counts) / max(s["steps"]["in_bag"], 1) if counts else 0.0
        label = f"{label} + observer ({seen}: {share:.1%} of the samples)"
    counts_ok = all(c["published"] == c["recorded"] for c in s["topics"].values())
    sched = sorted(set((s.get("scheduling") or {}).values()), key=str)
    print(f"  {label} [{', '.join(map(str, sched))}]: RTF {s['real_time_factor']:.3f}, {s['steps']['in_bag']} steps; "
          "CPU per step [us]: "
          + ", ".join(f"{k} {v:.0f}" for k, v in cpu.items()) + f"; nodes' sum {total:.0f}; "
          f"published == recorded: {counts_ok}; E mean {e_mean(s):.2f} N")
    return {"rtf": s["real_time_factor"], "cpu": total, "per_node": cpu, "e": e_mean(s), "ok": counts_ok,
            "observed": share}


def late_fraction(s: dict) -> float:
    t = s.get("timing") or {}
    ticks, late = t.get("ticks"), t.get("late_ticks")
    return (late / ticks) if ticks else float("nan")


def print_realtime(s: dict, label: str, e_lockstep: float | None) -> dict:
    """One real-time run's line; E against ``e_lockstep`` (a lockstep run's at the same rate), if given."""
    t = s.get("timing") or {}
    fault = s["_fault"]
    frac = late_fraction(s)
    versus = "" if e_lockstep is None else f" ({e_mean(s) / e_lockstep - 1:+.1%} vs lockstep)"
    cpu = (s.get("cpu_us_per_step") or {}).get("nodes")
    print(f"  {label}: {t.get('ticks')} ticks, late {t.get('late_ticks')} ({frac:.3%}; pmac {t.get('late_pmac')}, "
          f"dsp {t.get('late_dsp')}, at most {t.get('max_consecutive_late')} in a row); lateness vs each tick's "
          f"deadline median {t.get('lateness_median_us')} us, p99 {t.get('lateness_p99_us')} us, max "
          f"{t.get('lateness_max_us')} us; lag at the end {t.get('lag_s')} s (max {t.get('lag_max_s')} s); "
          f"E mean {e_mean(s):.2f} N{versus}; CPU per step, nodes' sum {cpu if cpu is None else round(cpu)} us; "
          f"fault: {fault['message'] if fault else 'none'}")
    return {"late": frac, "fault": fault, "e": e_mean(s)}


def late_median_line(name: str, rs: list[dict]) -> None:
    late = np.array([r["late"] for r in rs])
    faults = sum(r["fault"] is not None for r in rs)
    print(f"  {name}: late ticks median {np.median(late):.3%} [{late.min():.3%}, {late.max():.3%}] over "
          f"{len(rs)} runs; {faults} with a fault")


def median_line(name: str, rs: list[dict]) -> None:
    rtf = np.array([r["rtf"] for r in rs])
    cpu = np.array([r["cpu"] for r in rs])
    nodes = sorted({k for r in rs for k in r["per_node"]})
    per = ", ".join(f"{k} {np.median([r['per_node'].get(k, np.nan) for r in rs]):.0f}" for k in nodes)
    print(f"  {name}: RTF median {np.median(rtf):.3f} [{rtf.min():.3f}, {rtf.max():.3f}] over {len(rs)} runs; "
          f"CPU per step, nodes' sum, median {np.median(cpu):.0f} us [{cpu.min():.0f}, {cpu.max():.0f}]; "
          f"per node (median): {per}")


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--observer", action="store_true", help=argparse.SUPPRESS)
    ap.add_argument("--scenario", default="dou_circle")
    ap.add_argument("--n", type=int, default=1000, help="measured round trips")
    ap.add_argument("--warmup", type=int, default=200)
    ap.add_argument("--repeat", type=int, default=5, help="lockstep runs (and as many with the observer)")
    ap.add_argument("--no-observer", action="store_true")
    ap.add_argument("--no-realtime", action="store_true")
    ap.add_argument("--no-search", action="store_true")
    ap.add_argument("--search-range", type=float, nargs=2, default=[1000.0, 4000.0], metavar=("LO", "HI"),
                    help="rates [Hz]: LO is tried first, then the middle of what passed and what failed")
    ap.add_argument("--search-steps", type=int, default=6, help="real-time runs of the bisection (one per rate)")
    ap.add_argument("--set", action="append", default=[], metavar="NODE.PARAM=VALUE")
    ap.add_argument("--chain-priority", type=int, nargs="+", default=None, metavar="P",
                    help="lockstep runs at each of these SCHED_FIFO priorities of plant, pmac and dsp, "
                         "alternating back to back (0: normal scheduling; default: graph.yaml's real-time one and 0); "
                         "the real-time runs use the first")
    ap.add_argument("--rt-repeat", type=int, default=3, help="real-time runs at 1 kHz, on the scenario and the tour")
    ap.add_argument("--tour-s", type=float, default=60.0, help="sim time of the real-time tour [s] (0: no tour)")
    args = ap.parse_args()
    if args.observer:
        return run_observer()
    if args.repeat < 1:
        ap.error(f"--repeat {args.repeat}: must be >= 1")
    from pusupu_bringup.graph_startup import graph_defaults
    priorities = args.chain_priority or [graph_defaults()["realtime_chain_priority"], 0]

    from pusupu_bringup.supervisor import reserve_domain_id
    print(f"machine: {os.cpu_count()} CPUs, load average {os.getloadavg()[0]:.2f} at start")
    ms = bench_rtt.measure("events", args.n, args.warmup, respect_env=False, timeout_s=300.0)
    med, p99 = float(np.median(ms)), float(np.percentile(ms, 99))
    print(f"rclpy round trip, 2 processes, EventsExecutor, n={args.n}: median {med:.3f} ms, p99 {p99:.3f} ms")

    lease = reserve_domain_id(respect_env=False)     # the observer must be on the graph's domain
    os.environ["ROS_DOMAIN_ID"] = str(lease.domain_id)
    os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    plain = {p: [] for p in priorities}
    observed = {p: [] for p in priorities}
    rt_priority = priorities[0]
    with tempfile.TemporaryDirectory() as tmp_:
        tmp = Path(tmp_)
        try:
            print(f"lockstep graph on {args.scenario} (imc + fofpid), {args.repeat} runs per chain priority "
                  f"({', '.join(map(str, priorities))}; 0: normal scheduling)"
                  + ("" if args.no_observer else ", alternating with runs watched by an observer") + ":")
            for i in range(args.repeat):
                for prio in priorities:
                    plain[prio].append(print_lockstep(
                        graph_run(args.scenario, tmp / f"ls{i}_{prio}", False, args.set, prio),
                        f"run {i + 1}, priority {prio}"))
                    if not args.no_observer:
                        obs = start_observer()
                        s = graph_run(args.scenario, tmp / f"obs{i}_{prio}", False, args.set, prio)
                        got = stop_observer(obs)
                        observed[prio].append(print_lockstep(s, f"run {i + 1}, priority {prio}", got))
            print("summary:")
            for prio in priorities:
                median_line(f"lockstep, chain priority {prio}", plain[prio])
                if observed[prio]:
                    median_line(f"lockstep + observer, chain priority {prio}", observed[prio])
                    share = [r["observed"] for r in observed[prio]]
                    print(f"    the observer's share of the samples: {min(share):.1%} to {max(share):.1%}")
            # E of lockstep runs per control rate [Hz] (the rate changes E): a real-time run
            # is compared with the one at its rate, where there is one
            e_lockstep = {float(scenario_data(args.scenario)["control_rate_hz"]):
                          float(np.median([r["e"] for r in plain[rt_priority]]))}
            if not args.no_realtime:
                print(f"real time (--realtime, chain priority {rt_priority}):")
                for rate, repeat in ((1000.0, args.rt_repeat), (PMAC_RATE_HZ, 1)):
                    sc = scenario_at_rate(args.scenario, rate, tmp)
                    if rate not in e_lockstep:
                        e_lockstep[rate] = e_mean(graph_run(sc, tmp / f"ls{rate:.0f}", False, args.set, rt_priority))
                    rs = [print_realtime(graph_run(sc, tmp / f"rt{rate:.0f}_{i}", True, args.set, rt_priority),
                                         f"{rate:.1f} Hz, run {i + 1}", e_lockstep[rate]) for i in range(repeat)]
                    late_median_line(f"{args.scenario} at {rate:.1f} Hz", rs)
                if args.tour_s > 0:
                    from pusupu_testing.inprocess_bag import tour_scenario
                    tour = str(tour_scenario(tmp, args.tour_s))
                    e_tour = e_mean(graph_run(tour, tmp / "tour_lockstep", False, args.set, rt_priority))
                    print(f"  a {args.tour_s:.0f} s tour at 1 kHz (E in lockstep {e_tour:.2f} N):")
                    rs = [print_realtime(graph_run(tour, tmp / f"tour{i}", True, args.set, rt_priority),
                                         f"tour, run {i + 1}", e_tour) for i in range(args.rt_repeat)]
                    late_median_line(f"the {args.tour_s:.0f} s tour at 1000.0 Hz", rs)
            if not args.no_search:
                lo, hi = args.search_range
                print(f"highest rate with <= 0.1 % late ticks and no fault, bisection in [{lo:.0f}, {hi:.0f}] Hz:")
                best, rate = None, lo
                for _ in range(args.search_steps):
                    s = graph_run(scenario_at_rate(args.scenario, rate, tmp), tmp / f"search{rate:.0f}", True, args.set,
                                  rt_priority)
                    r = print_realtime(s, f"{rate:.0f} Hz", e_lockstep.get(rate))
                    if r["fault"] is None and r["late"] <= 0.001:
                        best, lo = rate, rate
                    else:
                        hi = rate
                    if best is None:
                        break            # not even the lowest rate holds
                    rate = (lo + hi) / 2
                print(f"  highest sustainable rate found: {f'{best:.0f} Hz' if best else 'none in the range'} "
                      f"(the PMAC's servo rate: {PMAC_RATE_HZ:.0f} Hz)")
        finally:
            lease.release()
    print(f"load average {os.getloadavg()[0]:.2f} at end")
    return 0


if __name__ == "__main__":
    sys.exit(main())
