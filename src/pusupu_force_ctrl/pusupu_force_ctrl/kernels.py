"""Compiled per-tick piece of the force controllers (numba, no ROS, no Python objects).

This is the only implementation of a second-order-section filter's sample
(``oustaloup.SosFilter.peek``); the filter keeps its coefficients and state as arrays
and calls it once per tick, so the dsp node and the in-process engine run the same
code. Scalar float64 arithmetic in the order of the pure-Python form it replaced (no
fast-math, so no fused multiply-adds): the results are that form's bit for bit; the
form is the reference in the tests. (The fuzzy surface's interpolation stays in
Python: at two inputs a compiled call costs more in argument passing than it saves.)
"""

from __future__ import annotations

from numba import njit

_jit = njit(cache=True)


@_jit
def sos_peek(coef, state, new_state, x):
    """Output of cascaded second-order sections for the input ``x``, transposed direct
    form II per section: ``coef`` (n_sections, 5) rows (b0, b1, b2, a1, a2) (a0 = 1),
    ``state`` (2 n_sections,) the committed state; the next state goes into ``new_state``."""
    for s in range(coef.shape[0]):
        b0, b1, b2, a1, a2 = coef[s, 0], coef[s, 1], coef[s, 2], coef[s, 3], coef[s, 4]
        i = 2 * s
        y = b0 * x + state[i]
        new_state[i] = b1 * x - a1 * y + state[i + 1]
        new_state[i + 1] = b2 * x - a2 * y
        x = y
    return x
