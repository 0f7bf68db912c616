"""Round-trip time between two rclpy processes (ping/pong), per executor.

    ./with-venv python bench/bench_rtt.py [--n 2000] [--warmup 200] [--executors events single]

For each executor kind, a pong process (same executor kind) echoes the serialized
bytes it gets on /rtt/ping back on /rtt/pong; this process publishes a ping, and its
pong callback records perf_counter() - t_send and sends the next ping at once (a
callback chain, so no sleep or timer quantises the figure). Payload: a JointState with
6 joints (the plant's encoder message). Reliable QoS, depth 10. Both processes on their
own ROS domain, ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST. Prints median, p99 and max [ms].
"""

from __future__ import annotations

import argparse
import os
import signal
import subprocess
import sys
import time

import numpy as np

PING, PONG = "/rtt/ping", "/rtt/pong"


def _qos():
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    return QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)


def _executor(kind: str):
    if kind == "events":
        from rclpy.experimental.events_executor import EventsExecutor
        return EventsExecutor()
    from rclpy.executors import SingleThreadedExecutor
    return SingleThreadedExecutor()


def run_pong(kind: str) -> int:
    import rclpy
    from sensor_msgs.msg import JointState
    rclpy.init()
    node = rclpy.create_node("rtt_pong")
    pub = node.create_publisher(JointState, PONG, _qos())
    node.create_subscription(JointState, PING, lambda data: pub.publish(data), _qos(), raw=True)
    ex = _executor(kind)
    ex.add_node(node)
    try:
        while rclpy.ok():
            ex.spin_once(timeout_sec=0.1)
    except BaseException:  # noqa: BLE001 - SIGINT / context shutdown: just leave
        pass
    return 0


def run_ping(kind: str, n: int, warmup: int, timeout_s: float = 60.0) -> np.ndarray:
    import rclpy
    from rclpy.serialization import serialize_message
    from rclpy.task import Future
    from sensor_msgs.msg import JointState

    rclpy.init()
    node = rclpy.create_node("rtt_ping")
    pub = node.create_publisher(JointState, PING, _qos())
    m = JointState()
    m.name = [f"axis_{i}" for i in range(1, 7)]
    m.position, m.velocity, m.effort = [0.1] * 6, [0.2] * 6, [0.3] * 6
    payload = serialize_message(m)
    rtts: list[float] = []
    done = Future()
    state = {"t": 0.0, "k": 0}

    def send():
        state["t"] = time.perf_counter()
        pub.publish(payload)

    def on_pong(_data):
        rtts.append(time.perf_counter() - state["t"])
        state["k"] += 1
        if state["k"] >= warmup + n:
            if not done.done():
                done.set_result(True)
            return
        send()

    node.create_subscription(JointState, PONG, on_pong, _qos(), raw=True)
    ex = _executor(kind)
    ex.add_node(node)
    # wait for both directions to be matched, then start the chain
    deadline = time.monotonic() + 30
    while pub.get_subscription_count() < 1 or node.count_publishers(PONG) < 1:
        if time.monotonic() > deadline:
            raise RuntimeError("pong process not matched within 30 s")
        time.sleep(0.05)
    time.sleep(0.5)      # let the pong side's reader match our writer too
    send()      # the first ping; its pong waits in the DDS reader until we spin
    ex.spin_until_future_complete(done, timeout_sec=timeout_s)
    ok = done.done()
    node.destroy_node()
    rclpy.try_shutdown()
    if not ok:
        raise RuntimeError(f"only {len(rtts)} of {warmup + n} round trips within {timeout_s} s")
    return np.array(rtts[warmup:]) * 1e3


def _stop(p: subprocess.Popen) -> None:
    for sig, t in ((signal.SIGINT, 3.0), (signal.SIGKILL, 5.0)):
        if p.poll() is not None:
            return
        os.kill(p.pid, sig)
        try:
            p.wait(timeout=t)
        except subprocess.TimeoutExpired:
            pass


def measure(kind: str, n: int, warmup: int, respect_env: bool = True, timeout_s: float = 180.0) -> np.ndarray:
    """Round trips [ms] between two fresh processes (pong, then ping, each starting clean)
    on a reserved ROS domain; RuntimeError if the ping side fails."""
    import io

    from pusupu_bringup.supervisor import reserve_domain_id
    lease = reserve_domain_id(respect_env=respect_env)
    env = dict(os.environ, ROS_DOMAIN_ID=str(lease.domain_id), ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST")
    pong = subprocess.Popen([sys.executable, __file__, "--pong", kind], env=env, start_new_session=True)
    try:
        r = subprocess.run([sys.executable, __file__, "--ping", kind, "--n", str(n), "--warmup", str(warmup)],
                           env=env, capture_output=True, timeout=timeout_s)
        if r.returncode != 0:
            raise RuntimeError(f"ping failed: {r.stderr.decode()[-800:]}")
        return np.load(io.BytesIO(r.stdout))
    finally:
        _stop(pong)
        lease.release()


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=2000, help="measured round trips per executor")
    ap.add_argument("--warmup", type=int, default=200)
    ap.add_argument("--executors", nargs="+", default=["events", "single"], choices=["events", "single"])
    ap.add_argument("--pong", choices=["events", "single"], help=argparse.SUPPRESS)
    ap.add_argument("--ping", choices=["events", "single"], help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.pong:
        return run_pong(args.pong)
    if args.ping:
        ms = run_ping(args.ping, args.n, args.warmup)
        np.save(sys.stdout.buffer, ms)
        return 0

    print(f"rclpy ping/pong round trip, two processes, JointState(6), reliable depth 10, "
          f"n={args.n} after {args.warmup} warm-up, {os.cpu_count()} CPUs")
    print(f"{'executor':<10} {'median_ms':>10} {'p99_ms':>10} {'max_ms':>10}")
    for kind in args.executors:
        try:
            ms = measure(kind, args.n, args.warmup)
        except RuntimeError as exc:
            print(f"{kind:<10} failed: {exc}")
            continue
        print(f"{kind:<10} {np.median(ms):10.3f} {np.percentile(ms, 99):10.3f} {ms.max():10.3f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
