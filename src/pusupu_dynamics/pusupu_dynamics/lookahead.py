"""The planner's look-ahead rule: which setpoints to send on hearing ``/clock`` (no ROS imports).

The controllers take their setpoints from the planner's setpoint blocks only, and a
block goes out when its last step has been streamed. So the rule streams whole blocks:
on hearing the clock of step k, when the first step not yet sent is within
``lookahead_steps`` L of k, it streams up to the end of the block holding step k + L.
After every clock the steps through k + L are then in blocks that have gone out, so a
controller at step s (the latest clock k > s - C, with the clock every C steps) has at
least L - C + 1 steps of setpoints ahead, and a burst is at most B + C - 1 steps (B the
block's steps). Streaming to k + L + B without rounding, as before, left the block of
some steps (250, 550, ... at L = B = 50, C = 10) to go out only on that step's own clock:
in lockstep the controllers then waited for the planner (29-34 times per ``dou_circle``
run).
"""

from __future__ import annotations


def block_end(step: int, block_steps: int) -> int:
    """The last step of the block (blocks start at multiples of ``block_steps``) holding ``step``."""
    return (step // block_steps + 1) * block_steps - 1


def stream_end(clock_step: int, next_step: int, lookahead_steps: int, block_steps: int) -> int | None:
    """The last step to stream on hearing the clock of ``clock_step``, when ``next_step``
    is the first step not yet streamed; None when enough is out already. At activation
    the planner calls it with ``clock_step`` 0 and ``next_step`` 0."""
    if next_step > clock_step + lookahead_steps:
        return None
    return block_end(clock_step + lookahead_steps, block_steps)
