"""``pusupu replay``'s entry, :func:`replay_bag`: every check of the core
(:mod:`pusupu_bag_transport.player`, without ROS) before anything is published, then the
player node (:mod:`pusupu_bag_transport.player_node`), which is where ROS is loaded."""

from __future__ import annotations

from pathlib import Path
from typing import Callable

from pusupu_common.validation import InputError, in_range

import pusupu_bag as bagmod

from pusupu_bag_transport.player import (CLOCK_TOPIC, CLOCK_TYPE, MAX_ACK_TIMEOUT_S, ReplayResult, check_node_name,
                                         check_rate, check_selection, open_bag, select)


def replay_bag(bag: str | Path, rate: float = 1.0, loop: bool = False, topics: list[str] | None = None,
               start_offset_s: float = 0.0, duration_s: float | None = None, start_paused: bool = False,
               clock: str = "auto", wait_for_subscribers: int = 0, ack_timeout_s: float = 10.0,
               node_name: str = "pusupu_replay", progress: bool = True,
               notify: Callable[[str], None] | None = None) -> ReplayResult:
    """Play ``bag`` (a bag folder, or a run folder holding ``bag/``) onto ROS 2 (``pusupu replay``).

    ``rate``: sim seconds per wall second, 0 to :data:`~pusupu_bag_transport.player.MAX_RATE` (0: as fast as
    possible); ``loop``: again and again until stopped; ``topics``: only these (None:
    every recorded topic); ``start_offset_s`` / ``duration_s``: the window [s of sim time]
    after the bag's first message; ``start_paused``: wait for the resume or play_next
    service; ``clock``: one of :data:`~pusupu_bag_transport.player.CLOCK_CHOICES` (``bag``: the recorded /clock;
    ``player``: made from the log times; ``auto``: bag when it has /clock);
    ``wait_for_subscribers``: before playing, wait for this many matched subscribers per
    topic; ``ack_timeout_s``: at the end, the wait for reliable subscribers' acknowledgements
    [s], at most :data:`~pusupu_bag_transport.player.MAX_ACK_TIMEOUT_S`; ``node_name``: the player node's name;
    ``progress``: a progress bar on stderr; ``notify``: called with the lines a user waits
    on while it plays (waiting for subscribers, paused); nothing else is printed.

    Every check runs before anything is published (InputError). Returns the
    :class:`~pusupu_bag_transport.player.ReplayResult` (``exit_code`` 0 played, 1 a file
    could not be read any more, 128 + N stopped by signal N)."""
    rate = check_rate(rate)
    if isinstance(wait_for_subscribers, bool) or not isinstance(wait_for_subscribers, int) \
            or wait_for_subscribers < 0:
        raise InputError("--wait-for-subscribers", wait_for_subscribers, "an integer >= 0")
    ack_timeout_s = in_range("--ack-timeout [s]", ack_timeout_s, 0.0, MAX_ACK_TIMEOUT_S)
    node_name = check_node_name(node_name)
    info = open_bag(bag)
    sel = select(info, topics, start_offset_s, duration_s, clock)
    check_selection(info, sel)
    # ROS only now: every check above runs (and refuses) without it
    for t in sel.topics + ([CLOCK_TOPIC] if sel.clock == "player" else []):
        type_name = info.topics[t].type if t in info.topics else CLOCK_TYPE
        bagmod.message_definition(type_name)  # its .msg is installed (share/<pkg>/msg/): a ROS type, and
        bagmod.message_class(type_name)       # only then imported, before anything starts
    # every check above ran without ROS: bad input is refused before it loads
    # lazy: the player node loads rclpy and the message packages, 0.13 s (-X importtime, median of 3)
    from pusupu_bag_transport.player_node import play
    return play(info, sel, rate=rate, loop=loop, start_paused=start_paused,
                wait_for_subscribers=wait_for_subscribers, ack_timeout_s=ack_timeout_s,
                node_name=node_name, progress=progress, notify=notify)
