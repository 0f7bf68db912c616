"""The wait for an in-loop writer's readers before a node's first message."""
from __future__ import annotations

import time

from pusupu_common import contract
from pusupu_ros.matching import expected_readers, wait_for_readers


class _Publisher:
    """A publisher whose matched-subscription count reaches ``n`` after ``delay_s``."""

    def __init__(self, n: int, delay_s: float):
        self.n, self.ready_at = n, time.monotonic() + delay_s

    def get_subscription_count(self) -> int:
        return self.n if time.monotonic() >= self.ready_at else 0


class _Node:
    def __init__(self):
        self.warnings: list[str] = []

    def get_logger(self):
        return self

    def warning(self, text: str) -> None:
        self.warnings.append(text)


def test_expected_readers_are_the_contracts_subscribers():
    assert expected_readers(contract.TOPIC_SETPOINTS) == 3          # pmac, dsp, recorder
    assert expected_readers(contract.TOPIC_JOINT_STATES) == 1       # pmac
    assert expected_readers(contract.TOPIC_PMAC_COMMAND) == 1       # plant


def test_waits_until_every_writer_matched_its_readers():
    node = _Node()
    t0 = time.monotonic()
    short = wait_for_readers(node, {contract.TOPIC_SETPOINTS: _Publisher(3, 0.2),
                                    contract.TOPIC_JOINT_STATES: _Publisher(1, 0.0)}, timeout_s=30.0)
    assert short == [] and node.warnings == []
    assert time.monotonic() - t0 >= 0.2                           # it did wait for the late one


def test_too_few_readers_is_said_and_the_node_goes_on():
    node = _Node()
    short = wait_for_readers(node, {contract.TOPIC_SETPOINTS: _Publisher(2, 0.0),
                                    contract.TOPIC_JOINT_STATES: _Publisher(1, 0.0)}, timeout_s=0.05)
    assert short == [contract.TOPIC_SETPOINTS]
    assert len(node.warnings) == 1 and f"{contract.TOPIC_SETPOINTS} (3 expected)" in node.warnings[0]
