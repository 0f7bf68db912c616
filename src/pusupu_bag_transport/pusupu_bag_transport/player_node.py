"""The player node of ``pusupu replay`` (the core is :mod:`pusupu_bag_transport.player`).

A plain rclpy node (``/pusupu_replay`` by default), like rosbag2's ``/rosbag2_player``:
one publisher per played topic with the recorded type and QoS, publishing the recorded
bytes unchanged (``Publisher.publish(bytes)``), and

* services, all ``std_srvs/srv/Trigger`` (no request data; ``success`` says whether it
  did something, ``message`` what and the player's state after it). rosbag2's own
  ``rosbag2_interfaces`` are not on PyPI; Trigger is the standard type with a reply:
  ``~/pause``, ``~/resume``, ``~/toggle_paused``, ``~/is_paused`` (success = paused),
  ``~/play_next`` (paused only: publishes the next message at once; message = its topic
  and log time in seconds, ``/pusupu/load_cell 2.100000000 s``);
* the rate as the node parameter ``rate`` (a double >= 0, checked by its descriptor's
  range), so it is set with the standard ``rcl_interfaces/srv/SetParameters`` service
  (``ros2 param set /pusupu_replay rate 2.0``): no standard service type carries one float,
  and a parameter is what ROS tools already know how to set, list and describe.

The play loop runs in the main thread; the executor (services, parameters) in a second
one. They share one condition variable: a state change wakes the loop at once.
"""

from __future__ import annotations

import signal
import sys
import threading
import time
from typing import Callable

import rclpy
from rcl_interfaces.msg import FloatingPointRange, ParameterDescriptor
from rclpy.duration import Duration
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.qos import ReliabilityPolicy
from rclpy.signals import SignalHandlerOptions
from rosgraph_msgs.msg import Clock
from std_srvs.srv import Trigger
from tqdm import tqdm

from pusupu_common.contract import Qos
from pusupu_common.stop_signals import StopRequested, raise_on_signals
from pusupu_ros.qos import profile

import pusupu_bag as bagmod

from pusupu_bag_transport.player import (CLOCK_TOPIC, CLOCK_TYPE, MAX_RATE, BagInfo, PlaybackClock, ReplayResult,
                                         Selection, iter_messages, qos_from_offers, seconds)


def _qos_profile(q: dict):
    """The rclpy profile of a :func:`qos_from_offers` QoS (through the one adapter)."""
    return profile(Qos(q["reliability"], q["durability"], q["history"], q["depth"]),
                   deadline_ns=q.get("deadline_ns"), lifespan_ns=q.get("lifespan_ns"))


class Player:
    """Publishers, services and the play loop of one replay."""

    def __init__(self, info: BagInfo, sel: Selection, rate: float, loop: bool, start_paused: bool,
                 node_name: str = "pusupu_replay"):
        self.info, self.sel, self.loop = info, sel, loop
        self.cond = threading.Condition()
        self.paused = bool(start_paused)
        self.done = False
        self.clock = PlaybackClock(rate)
        self.last_ns: int | None = None       # log time of the last message published
        self.last_clock_ns: int | None = None
        self.head = None                      # the next message (log time, topic, data)
        self._it = None
        self.published = 0
        self.node = Node(node_name, parameter_overrides=[])
        desc = ParameterDescriptor(
            description="playback rate: sim seconds per wall second (0: as fast as possible)",
            floating_point_range=[FloatingPointRange(from_value=0.0, to_value=MAX_RATE, step=0.0)])
        self.node.declare_parameter("rate", float(rate), desc)
        self.node.add_post_set_parameters_callback(self._on_parameters)
        self.pubs = {}
        for t in sel.topics:
            ti = info.topics[t]
            self.pubs[t] = self.node.create_publisher(bagmod.message_class(ti.type), t, _qos_profile(qos_from_offers(
                ti.offered_qos_profiles, lossless=True, message_count=ti.message_count)))
        self.clock_pub = None
        if sel.clock == "player":
            self._clock_msg = Clock
            offers = info.topics[CLOCK_TOPIC].offered_qos_profiles if CLOCK_TOPIC in info.topics else []
            q = qos_from_offers(offers, lossless=True) if offers else {"history": "keep_last", "depth": 100,
                                                         "reliability": "reliable", "durability": "volatile"}
            self.clock_pub = self.node.create_publisher(bagmod.message_class(CLOCK_TYPE), CLOCK_TOPIC, _qos_profile(q))
        for name, cb in (("pause", self._srv_pause), ("resume", self._srv_resume),
                         ("toggle_paused", self._srv_toggle), ("is_paused", self._srv_is_paused),
                         ("play_next", self._srv_play_next)):
            self.node.create_service(Trigger, f"~/{name}", cb)

    # -- state shared with the service thread
    def _state(self) -> str:
        return "paused" if self.paused else "playing"

    def _position_ns(self) -> int:
        """Where the playback is in sim time: between the last message played and the
        next one due (when playing and paced), else at the last one played."""
        last = self.last_ns if self.last_ns is not None else self.sel.begin_ns
        if self.paused or self.clock.rate == 0:
            return last
        nxt = self.head[0] if self.head is not None else last
        return max(last, min(self.clock.sim_now_ns(), nxt))

    def _on_parameters(self, params) -> None:
        for p in params:
            if p.name == "rate":
                with self.cond:
                    self.clock.set_rate(float(p.value), self._position_ns())
                    self.cond.notify_all()

    def _srv_pause(self, req, resp):
        with self.cond:
            resp.success = not self.paused
            self.paused = True
            resp.message = self._state()
            self.cond.notify_all()
        return resp

    def _srv_resume(self, req, resp):
        with self.cond:
            resp.success = self.paused
            if self.paused:
                self.paused = False
                self.clock.resume(self._position_ns())
            resp.message = self._state()
            self.cond.notify_all()
        return resp

    def _srv_toggle(self, req, resp):
        with self.cond:
            was = self.paused
        return self._srv_resume(req, resp) if was else self._srv_pause(req, resp)

    def _srv_is_paused(self, req, resp):
        with self.cond:
            resp.success = self.paused
            resp.message = self._state()
        return resp

    def _srv_play_next(self, req, resp):
        with self.cond:
            if not self.paused:
                resp.success, resp.message = False, "not paused: play_next works while paused"
            elif not self._advance():
                resp.success, resp.message = False, "nothing left to play"
            else:
                t, topic, _ = self.head
                self._publish_head()
                resp.success, resp.message = True, f"{topic} {seconds(t)} s"
            self.cond.notify_all()
        return resp

    # -- playing (called with self.cond held)
    def _advance(self) -> bool:
        """Make ``self.head`` the next message; False when the selection is over (and not
        looping)."""
        if self.head is not None:
            return True
        while True:
            if self._it is None:
                self._it = iter_messages(self.info, self.sel)
            try:
                self.head = next(self._it)
                return True
            except StopIteration:
                self._it = None
                if not self.loop or self.last_ns is None:   # an empty window never loops
                    self.done = True
                    return False
                self.last_ns = self.last_clock_ns = None   # a new pass: time jumps back
                self.clock.start(self.sel.begin_ns)

    def _publish_head(self) -> None:
        t, topic, data = self.head
        self.head = None
        if self.clock_pub is not None and (self.last_clock_ns is None or t > self.last_clock_ns):
            msg = self._clock_msg()
            msg.clock.sec, msg.clock.nanosec = divmod(t, 1_000_000_000)
            self.clock_pub.publish(msg)
            self.last_clock_ns = t
        self.pubs[topic].publish(data)
        self.last_ns = t
        self.published += 1

    def wait_for_subscribers(self, n: int, notify: Callable[[str], None]) -> None:
        pubs = list(self.pubs.items()) + ([(CLOCK_TOPIC, self.clock_pub)] if self.clock_pub else [])
        told = False
        with self.cond:
            while True:
                missing = [t for t, p in pubs if p.get_subscription_count() < n]
                if not missing:
                    return
                if not told:
                    notify(f"waiting for {n} subscriber(s) on " + ", ".join(missing))
                    told = True
                self.cond.wait(0.05)      # discovery has no event here to wait on: poll

    def prime(self, timeout_s: float) -> None:
        """Publish the first message and wait until every reliable subscriber acknowledged
        it. A subscriber counted by ``get_subscription_count`` is matched on the
        publisher's side; its own side may match later, and what it then gets first of
        the other topics could overtake this message. Once it acknowledged, it has it:
        a recorder, say, has its first /clock before any other message."""
        with self.cond:
            if not self._advance():
                return
            topic = self.head[1]
            self._publish_head()
        for p in (self.pubs[topic], self.clock_pub):
            if p is not None:
                p.wait_for_all_acked(Duration(seconds=timeout_s))

    def run(self, progress: bool) -> None:
        bar = None
        span_ns = ((self.sel.end_ns if self.sel.end_ns is not None else self.info.end_ns + 1)
                   - self.sel.begin_ns)
        if progress:
            bar = tqdm(total=round(span_ns * 1e-9, 3), unit="s", desc="replay", file=sys.stderr,
                       bar_format="{desc}: {n:.3f}/{total:.3f} s |{bar}| {postfix}")
        last_ui = 0.0
        with self.cond:
            # from the window's start, or from the message prime() published
            self.clock.start(self.sel.begin_ns if self.last_ns is None else self.last_ns)
            while True:
                if not self._advance():
                    break
                if self.paused:
                    self.cond.wait(0.5)
                    continue
                due = self.clock.wall_at(self.head[0])
                now = time.monotonic()
                if due is not None and due > now:
                    self.cond.wait(due - now)       # woken early by pause / rate / play_next
                    continue
                self._publish_head()
                if bar is not None and now - last_ui > 0.2:
                    last_ui = now
                    bar.n = round((self.last_ns - self.sel.begin_ns) * 1e-9, 3)
                    bar.set_postfix_str(f"{self.published} messages, {self._state()}, rate {self.clock.rate:g}",
                                        refresh=False)
                    bar.refresh()
        if bar is not None:
            if self.last_ns is not None:
                bar.n = round((self.last_ns - self.sel.begin_ns) * 1e-9, 3)
            bar.set_postfix_str(f"{self.published} messages", refresh=False)
            bar.close()

    def wait_acked(self, timeout_s: float) -> list[str]:
        """Topics whose reliable subscribers had not acknowledged everything in time."""
        late = []
        end = time.monotonic() + timeout_s
        pubs = list(self.pubs.items()) + ([(CLOCK_TOPIC, self.clock_pub)] if self.clock_pub else [])
        for t, p in pubs:
            if p.qos_profile.reliability != ReliabilityPolicy.RELIABLE:
                continue
            left = max(0.0, end - time.monotonic())
            if not p.wait_for_all_acked(Duration(seconds=left)):
                late.append(t)
        return late


def play(info: BagInfo, sel: Selection, rate: float = 1.0, loop: bool = False, start_paused: bool = False,
         wait_for_subscribers: int = 0, ack_timeout_s: float = 10.0, node_name: str = "pusupu_replay",
         progress: bool = True, notify: Callable[[str], None] | None = None) -> ReplayResult:
    """Play, then wait for acknowledgements: the :class:`ReplayResult` (exit code 0 when
    done, 128 + N when stopped by signal N, 1 when a file could not be read any more: it
    changed after the checks). ``notify`` gets the lines a user waits on (waiting for
    subscribers, paused); nothing else is printed but the progress bar."""
    notify = notify or (lambda line: None)
    raise_on_signals()
    rclpy.init(signal_handler_options=SignalHandlerOptions.NO)
    player = None
    executor = SingleThreadedExecutor()
    spinner = None
    result = ReplayResult(0, 0, info.path)
    try:
        player = Player(info, sel, rate, loop, start_paused, node_name)
        executor.add_node(player.node)
        if wait_for_subscribers:
            player.wait_for_subscribers(wait_for_subscribers, notify)
            if not start_paused:
                player.prime(ack_timeout_s)
        # services answer only from here on: a play_next or resume sent while the player
        # still waited for its subscribers is held until they matched
        spinner = threading.Thread(target=executor.spin, name="replay-executor", daemon=True)
        spinner.start()
        if start_paused:
            notify(f"paused; call /{node_name.lstrip('/')}/resume or play_next")
        t_play = time.monotonic()
        player.run(progress)
        result.play_s = time.monotonic() - t_play
        result.unacknowledged = player.wait_acked(ack_timeout_s)
    except StopRequested as stop:
        result.exit_code, result.stopped_by = 128 + int(stop.signum), int(stop.signum)
    except bagmod.BagDamagedError as exc:            # checked before playing: the file changed while playing
        result.exit_code, result.error = 1, str(exc)
    finally:
        signal.signal(signal.SIGINT, signal.SIG_IGN)       # a second Ctrl-C must not cut the clean-up
        executor.shutdown(timeout_sec=2.0)
        if spinner is not None:
            spinner.join()          # the spin thread must be out of rcl before shutdown
        if player is not None:
            player.node.destroy_node()
        if rclpy.ok():
            rclpy.shutdown()
        signal.signal(signal.SIGINT, signal.default_int_handler)
    if player is not None:
        result.published, result.last_log_time_ns = player.published, player.last_ns
    return result
