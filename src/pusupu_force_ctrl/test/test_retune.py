"""Run-time gain changes of the force controllers (ForceController.retune): bumpless for
the gains that may change, refused with a reason for the others."""

import pytest

from pusupu_common.validation import InputError
from pusupu_force_ctrl import dsp_params
from pusupu_force_ctrl.factory import make_force_controller

DT = 1e-3
REF, MEAS = 100.0, 98.0           # a constant 2 N error: the integral grows every tick (no saturation)


def _pair(name):
    a, b = make_force_controller(name, DT), make_force_controller(name, DT)
    for _ in range(100):
        a.step(REF, MEAS)
        b.step(REF, MEAS)
    return a, b


# (controller, new gains): k_p changes are taken up by the integral part, k_i changes rescale it
CHANGES = [("pi", {"kp_Nm_per_N": 0.03, "ki_Nm_per_Ns": 1.5}),
           ("fuzzy_pid", {"k_p": 0.01, "k_i": 400.0}),
           ("fofpid", {"k_i": 20.0})]


def _current_input_weight(name):
    """How the integral part weighs this tick's own input: dt for a sum, the direct
    feedthrough of the fractional integral's filter for the FOFPID."""
    if name == "fofpid":
        return make_force_controller(name, DT).integral.peek(1.0)
    return DT


@pytest.mark.parametrize("name,gains", CHANGES)
def test_retune_is_bumpless(name, gains):
    a, b = _pair(name)
    assert not a.saturated
    ki = a.integral_gain
    ki_old = getattr(a, ki)
    a.retune(gains)
    for k, v in gains.items():
        assert getattr(a, k) == v
    naive = make_force_controller(name, DT)      # the same history, the gains just overwritten
    for _ in range(100):
        naive.step(REF, MEAS)
    for k, v in gains.items():
        setattr(naive, k, v)
    u_a, u_b, u_naive = a.step(REF, MEAS), b.step(REF, MEAS), naive.step(REF, MEAS)
    p_input = a.error_N if name == "pi" else a.du_Nm
    # bumpless: the past keeps its weight (and the P step is taken up by the integral
    # part); only this tick's own input meets the new integral gain
    expected = (getattr(a, ki) - ki_old) * _current_input_weight(name) * p_input
    assert u_a - u_b == pytest.approx(expected, rel=1e-6, abs=1e-12)
    assert abs(u_naive - u_b) > 3.0 * abs(expected) + 1e-3      # overwriting the gains jumps
    # and the new gains act from now on: the command moves away from the unchanged one
    for _ in range(200):
        u_a, u_b = a.step(REF, MEAS), b.step(REF, MEAS)
    assert abs(u_a - u_b) > 2.0 * abs(expected)


@pytest.mark.parametrize("name,gain", [("fofpid", "k_p"), ("fofpid", "lambda_order"), ("pi", "torque_limit_Nm"),
                                       ("fuzzy_pid", "k_e_per_N")])
def test_retune_refuses_what_cannot_change(name, gain):
    c = make_force_controller(name, DT)
    with pytest.raises(InputError, match=repr(gain)):
        c.retune({gain: 1.0})


def test_retune_refuses_a_zero_integral_gain():
    c, _ = _pair("pi")
    with pytest.raises(InputError, match="ki_Nm_per_Ns"):
        c.retune({"ki_Nm_per_Ns": 0.0})


def test_schema_read_only_flags_are_the_controllers_retunable_gains():
    for name in ("pi", "fuzzy_pid", "fofpid"):
        writable = {p.name for p in dsp_params.GAINS if p.name.startswith(name + ".") and not p.read_only}
        assert writable == set(dsp_params.retunable(name)), name
        for p in dsp_params.GAINS:
            if p.read_only:
                assert "fixed for a run: " in p.description, p.name     # the reason ROS shows
    assert dsp_params.refuse_change("fofpid", "fofpid.k_i", 9.0) is None
    assert "not a gain of the running controller fofpid" in dsp_params.refuse_change("fofpid", "pi.kp_Nm_per_N", 1.0)
    assert "> 0" in dsp_params.refuse_change("pi", "pi.ki_Nm_per_Ns", 0.0)
