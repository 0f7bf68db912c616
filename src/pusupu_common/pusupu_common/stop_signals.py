"""Stopping a run by signal, without ROS: Ctrl-C, kill and a closed terminal
(:data:`STOP_SIGNALS`) raise :class:`StopRequested` in the main thread
(:func:`raise_on_signals`), so a ``try/finally`` stops what the process started in
order: the orchestrator's children (:mod:`pusupu_bringup.supervisor`), the replay's
player node (:mod:`pusupu_bag_transport.player_node`), a comparison's runs."""

from __future__ import annotations

import signal
from typing import Iterable


class StopRequested(Exception):
    """Raised in the main thread by :func:`raise_on_signals`."""

    def __init__(self, signum: int):
        self.signum = signum
        super().__init__(f"stopped by signal {signal.Signals(signum).name}")


#: the signals that stop a run in order: Ctrl-C, kill, and a closed terminal
STOP_SIGNALS = (signal.SIGINT, signal.SIGTERM, signal.SIGHUP)


def raise_on_signals(signals: Iterable[int] = STOP_SIGNALS) -> None:
    """Make SIGINT/SIGTERM/SIGHUP raise :class:`StopRequested` in the main thread, so the
    orchestrator's ``try/finally`` runs ``Supervisor.stop()`` (children are in their own
    sessions and get their signals from there, recorder last, so the bag is closed)."""
    def handler(signum, frame):
        raise StopRequested(signum)
    for s in signals:
        signal.signal(s, handler)
