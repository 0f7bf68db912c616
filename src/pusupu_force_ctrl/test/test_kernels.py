"""The compiled second-order-section sample against its pure-Python reference form
(the code it replaced): equal bit for bit."""

import numpy as np

from pusupu_force_ctrl.oustaloup import SosFilter


def reference_sos_peek(sos: np.ndarray, state: list, x: float):
    """Transposed direct form II per section over Python floats: (y, next state)."""
    new = list(state)
    i = 0
    for b0, b1, b2, _, a1, a2 in (tuple(float(v) for v in row) for row in sos):
        y = b0 * x + state[i]
        new[i] = b1 * x - a1 * y + state[i + 1]
        new[i + 1] = b2 * x - a2 * y
        x = y
        i += 2
    return x, new


def test_sos_peek_equals_the_python_form_bit_for_bit():
    rng = np.random.default_rng(5)
    for alpha in (0.75, -0.1):
        f = SosFilter.fractional(alpha, 1e-3)
        state = [0.0] * (2 * len(f.sos))
        for k in range(3000):
            x = float(rng.normal(0.0, 10.0 ** rng.uniform(-3, 3)))
            y_ref, next_state = reference_sos_peek(f.sos, state, x)
            assert f.peek(x) == y_ref, k
            if k % 3:            # commit two ticks in three: peek alone must not advance
                f.commit()
                state = next_state
            assert f.output == (y_ref if k % 3 else f.output)
        f.scale_state(0.5)
        state = [0.5 * v for v in state]
        assert f.peek(1.0) == reference_sos_peek(f.sos, state, 1.0)[0]
