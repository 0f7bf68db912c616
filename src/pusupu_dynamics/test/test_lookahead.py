"""The planner's look-ahead rule (pusupu_dynamics.lookahead), over simulated runs."""

from __future__ import annotations

import pytest

from pusupu_dynamics.lookahead import block_end, stream_end


def simulate(n_steps: int, lookahead: int, block: int, clock_every: int):
    """The planner's streaming over a run, as planner_node does it (the end clamped to the
    run's last step): per clock, (clock step, first step not sent after it, burst)."""
    last = n_steps - 1
    nxt = min(stream_end(0, 0, lookahead, block), last) + 1          # at activation
    out = []
    for k in range(0, n_steps, clock_every):
        end = stream_end(k, nxt, lookahead, block)
        burst = 0
        if end is not None and nxt <= last:
            new = min(end, last) + 1
            burst, nxt = new - nxt, new
        out.append((k, nxt, burst))
    return out


def test_block_end():
    assert [block_end(s, 50) for s in (0, 49, 50, 99, 100)] == [49, 49, 99, 99, 149]
    assert block_end(7, 10) == 9


@pytest.mark.parametrize("lookahead", [10, 20, 49, 50, 51, 137, 500])
@pytest.mark.parametrize("block", [10, 13, 50, 64])
@pytest.mark.parametrize("clock_every", [1, 7, 10])
def test_whole_blocks_stay_a_lookahead_ahead(lookahead, block, clock_every):
    n = 5327                                    # dou_circle's steps at 1 kHz
    for k, nxt, burst in simulate(n, lookahead, block, clock_every):
        assert nxt % block == 0 or nxt == n, (k, nxt)      # only whole blocks (and the last) out
        assert burst <= block + clock_every - 1, (k, burst)
        # every step until the next clock has its setpoint in a block already out, at
        # least L - C + 1 steps ahead (or the run's end)
        for s in range(k, min(k + clock_every, n)):
            assert nxt - 1 - s >= min(lookahead - clock_every + 1, n - 1 - s), (k, s, nxt)
