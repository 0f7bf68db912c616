"""``pusupu replay``: argparse over :func:`pusupu_bag_transport.replay.replay_bag`."""

from __future__ import annotations

import sys

from pusupu_bag_transport.player import CLOCK_CHOICES, MAX_ACK_TIMEOUT_S, MAX_RATE, seconds
from pusupu_bag_transport.replay import replay_bag

from pusupu_common.cli_help import help_texts


def register(sub) -> None:
    texts = help_texts("""
        Play a bag (or a run folder's bag) back onto ROS 2, as ros2 bag play does:
        every recorded topic with its recorded type, QoS and bytes, in log-time order,
        with the bag's /clock, paced by sim time x --rate. The player node
        /pusupu_replay offers the services pause, resume, toggle_paused, is_paused
        and play_next.""",
                       ["pusupu replay runs/latest",
                        "pusupu replay runs/latest --rate 0.5 --topics /pusupu/load_cell --loop",
                        "pusupu replay runs/latest --start-paused",
                        "ros2 service call /pusupu_replay/resume std_srvs/srv/Trigger"],
                       """
        Exit status: 0 played, 2 bad input (checked before anything is published),
        130 stopped with Ctrl-C.""")
    p = sub.add_parser("replay", help="play a bag back onto ROS 2 (topics, types, QoS, /clock, pacing, services)",
                       **texts)
    p.add_argument("bag", metavar="BAG_DIR|RUN_DIR", help="a bag folder, or a run folder holding bag/")
    p.add_argument("--rate", type=float, default=1.0,
                   help=f"sim seconds per wall second, 0 to {MAX_RATE:g} (default 1; 0: as fast as possible); "
                        "also the player's 'rate' parameter, settable while it plays")
    p.add_argument("--loop", action="store_true", help="play the selection again and again until stopped")
    p.add_argument("--topics", nargs="+", metavar="T", default=None, help="play only these topics")
    p.add_argument("--start-offset", type=float, default=0.0, metavar="S",
                   help="start S seconds (sim) after the bag's first message")
    p.add_argument("--duration", type=float, default=None, metavar="D",
                   help="play D seconds (sim) only (past the bag's end: to its end)")
    p.add_argument("--start-paused", action="store_true", help="start paused (resume or play_next by service)")
    p.add_argument("--clock", choices=CLOCK_CHOICES, default="auto",
                   help="/clock from the bag's recorded /clock (bag) or made by the player from the log times "
                        "(player); auto: bag when it has /clock (default)")
    p.add_argument("--wait-for-subscribers", type=int, default=0, metavar="N",
                   help="before playing, wait until every played topic has N matched subscribers, then "
                        "(unless --start-paused) publish the first message and wait until they acknowledged it")
    p.add_argument("--ack-timeout", type=float, default=10.0, metavar="S",
                   help=f"at the end, wait up to S wall seconds (at most {MAX_ACK_TIMEOUT_S:g}) for reliable "
                        "subscribers to acknowledge")
    p.add_argument("--node-name", default="pusupu_replay", help="the player node's name (default pusupu_replay)")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.set_defaults(func=main)


def _say(line: str) -> None:
    print(f"pusupu replay: {line}", file=sys.stderr)


def main(args) -> int:
    result = replay_bag(args.bag, rate=args.rate, loop=args.loop, topics=args.topics,
                        start_offset_s=args.start_offset, duration_s=args.duration, start_paused=args.start_paused,
                        clock=args.clock, wait_for_subscribers=args.wait_for_subscribers,
                        ack_timeout_s=args.ack_timeout, node_name=args.node_name, progress=not args.no_progress,
                        notify=_say)
    if result.unacknowledged:
        _say("not every message acknowledged within --ack-timeout on " + ", ".join(result.unacknowledged))
    if result.stopped_by is not None:
        print(file=sys.stderr)                      # below the progress bar
        _say(f"stopped by signal after {result.published} messages")
    elif result.error is not None:
        last = (f", the last at log time {seconds(result.last_log_time_ns)} s"
                if result.last_log_time_ns is not None else "")
        _say(f"stopped after {result.published} messages{last}: {result.error}")
    else:
        print(f"pusupu replay: {result.published} messages played from {result.path} in {result.play_s:.3f} s")
    return result.exit_code
