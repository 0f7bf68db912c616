"""Force controllers: common interface, feedforward, saturation, anti-windup, input checks, factory."""

import inspect
import math

import numpy as np
import pytest
import yaml

from pusupu_common.validation import InputError
from pusupu_force_ctrl.base import ForceController
from pusupu_force_ctrl.factory import (CONTROLLERS, COMMON_KEYS, SECTION_KEYS, controller_parameters,
                                       load_config, make_force_controller)
from pusupu_force_ctrl.oustaloup import SosFilter

NAMES = ("pi", "fuzzy_pid", "fofpid")
DT = 1e-3
LEAD = 0.01


def _run(ctrl, n=200, seed=0):
    rng = np.random.default_rng(seed)
    ref = 300.0 + 50.0 * rng.standard_normal(n)
    meas = ref + 20.0 * rng.standard_normal(n)
    return np.array([ctrl.step(r, m) for r, m in zip(ref, meas)])


@pytest.mark.parametrize("name", NAMES)
def test_interface(name):
    c = make_force_controller(name, DT)
    assert isinstance(c, ForceController) and c.dt_s == DT
    u = c.step(100.0, 90.0)
    assert isinstance(u, float) and c.output_Nm == u and c.error_N == 10.0
    assert c.saturated is False
    with pytest.raises(AttributeError):
        c.error_N = 1.0    # read-only


@pytest.mark.parametrize("name", NAMES)
@pytest.mark.parametrize("bad", [(math.nan, 0.0), (0.0, math.nan), (math.inf, 0.0), (0.0, -math.inf)])
def test_non_finite_input_raises_before_touching_state(name, bad):
    a, b = make_force_controller(name, DT), make_force_controller(name, DT)
    ua, ub = _run(a, 50), _run(b, 50)
    internals = a.internals()
    with pytest.raises(InputError, match="force_ref_N|force_meas_N"):
        a.step(*bad)
    assert a.internals() == internals
    # the controller continues exactly as its twin that never saw the bad sample
    assert np.array_equal(_run(a, 100, seed=1), _run(b, 100, seed=1))
    assert np.array_equal(ua, ub)


@pytest.mark.parametrize("name", NAMES)
def test_static_feedforward_same_for_all(name):
    c = make_force_controller(name, DT, {"feedforward_gain": 0.8})
    for ref in (0.0, 100.0, 350.0, -200.0, 350.0):
        u = c.step(ref, ref)   # zero error: only the feedforward acts (F(0, 0) = 0, derivative of 0 = 0)
        assert u == pytest.approx(0.8 * ref * LEAD / (2 * math.pi), abs=1e-12)
    c = make_force_controller(name, DT, {"feedforward_gain": 0.0})
    assert c.step(350.0, 350.0) == 0.0


@pytest.mark.parametrize("name", NAMES)
def test_reset_repeats_the_run(name):
    c = make_force_controller(name, DT)
    first = _run(c)
    c.reset()
    assert np.array_equal(_run(c), first)


@pytest.mark.parametrize("name", NAMES)
def test_saturation_and_anti_windup(name):
    # Only the integrating path (p gain 0); a large error saturates the command. With
    # conditional integration the integral stops once the limit is reached, so when the
    # error reverses the command leaves the limit within a few ticks instead of after
    # unwinding a second of integration.
    over = {"pi": {"kp_Nm_per_N": 0.0, "ki_Nm_per_Ns": 0.05},
            "fuzzy_pid": {"k_p": 0.0, "k_i": 20.0},
            "fofpid": {"k_p": 0.0, "k_i": 20.0}}[name]
    over.update(feedforward_gain=0.0, torque_limit_Nm=1.0)
    c = make_force_controller(name, DT, over)
    held, i_terms = [], []
    for _ in range(1000):
        u = c.step(500.0, 0.0)
        held.append(c.integrator_held)
        i_terms.append(c.i_term_Nm)
    assert u == 1.0 and c.saturated and held[-1]
    # once saturated, the integrating state is held: the i term stops growing. The
    # reported term is the proposal of each tick (held state + this tick's input); for
    # the fuzzy controllers that input still drifts while D^mu / ec of a constant error
    # decays, so allow 1 % of the limit, against the many-fold growth of the free run below.
    first = held.index(True)
    assert max(i_terms[first:]) <= i_terms[first] + 0.01 * 1.0
    # without the limit (no saturation, so no holding) it would have kept growing
    free = make_force_controller(name, DT, {**over, "torque_limit_Nm": 1e6})
    for _ in range(1000):
        free.step(500.0, 0.0)
    assert free.i_term_Nm > 1.5 * i_terms[first]
    recovered = None
    for k in range(200):
        if c.step(-500.0, 0.0) < 1.0:
            recovered = k
            break
    assert recovered is not None and recovered < 5
    c2 = make_force_controller(name, DT, over)
    for _ in range(1000):
        c2.step(-5000.0, 0.0)
    assert c2.output_Nm == -1.0 and c2.saturated


def test_pi_closed_form():
    kp, ki = 1e-3, 2e-2
    c = make_force_controller("pi", DT, {"kp_Nm_per_N": kp, "ki_Nm_per_Ns": ki, "feedforward_gain": 0.5})
    ref, e = 200.0, 10.0
    for k in range(1, 50):
        u = c.step(ref, ref - e)
        assert u == pytest.approx(0.5 * ref * LEAD / (2 * math.pi) + kp * e + ki * k * DT * e, rel=1e-12)


def test_fuzzy_pid_eq26_structure():
    p = dict(k_e_per_N=0.01, k_ec=1e-3, k_u_Nm=0.4, k_p=0.3, k_i=5.0, feedforward_gain=0.0)
    c = make_force_controller("fuzzy_pid", DT, p)
    e = 30.0
    du = p["k_u_Nm"] * c.surface(p["k_e_per_N"] * e, 0.0)
    assert du > 0
    for k in range(1, 30):   # constant error: ec = 0 (first tick: no previous error)
        u = c.step(e, 0.0)
        assert u == pytest.approx(p["k_p"] * du + p["k_i"] * k * DT * du, rel=1e-12)
    # ramp error: ec = slope
    c.reset()
    slope = 2000.0
    for k in range(5):
        c.step(e + slope * k * DT, 0.0)
    assert c.ec_N_s == pytest.approx(slope, rel=1e-9)
    assert c.du_Nm == pytest.approx(p["k_u_Nm"] * c.surface(p["k_e_per_N"] * (e + 4 * slope * DT),
                                                             p["k_ec"] * slope), rel=1e-12)


def test_fofpid_wiring_matches_separate_operators():
    p = controller_parameters("fofpid", {"feedforward_gain": 0.0, "torque_limit_Nm": 100.0})
    c = make_force_controller("fofpid", DT, p)
    d_op = SosFilter.fractional(p["mu_order"], DT, tuple(p["band_rad_s"]), p["n"], p["b"], p["d"])
    i_op = SosFilter.fractional(-p["lambda_order"], DT, tuple(p["band_rad_s"]), p["n"], p["b"], p["d"])
    rng = np.random.default_rng(5)
    for e in 40.0 * rng.standard_normal(300):
        u = c.step(e, 0.0)
        ec = d_op.step(e)
        du = p["k_u_Nm"] * c.surface(p["k_e_per_N"] * e, p["k_ec"] * ec)
        assert c.ec == pytest.approx(ec, rel=1e-12, abs=1e-12)
        assert u == pytest.approx(p["k_p"] * du + p["k_i"] * i_op.step(du), rel=1e-9, abs=1e-12)
    assert not c.saturated


@pytest.mark.parametrize("method", ["oustaloup", "grunwald_letnikov"])
def test_fofpid_alternative_operators_run(method):
    c = make_force_controller("fofpid", DT, {"method": method, "gl_memory_samples": 500})
    u = _run(c, 300)
    assert np.all(np.isfinite(u))


def test_configurable_period():
    c = make_force_controller("fofpid", 442.7e-6)
    assert c.dt_s == 442.7e-6 and np.all(np.isfinite(_run(c)))


# ---- bad parameters, factory and YAML -------------------------------------------------------

@pytest.mark.parametrize("name,over,quantity", [
    ("pi", {"kp_Nm_per_N": math.nan}, "kp_Nm_per_N"),
    ("pi", {"torque_limit_Nm": 0.0}, "torque_limit_Nm"),
    ("fuzzy_pid", {"k_e_per_N": math.inf}, "k_e_per_N"),
    ("fuzzy_pid", {"k_u_Nm": math.nan}, "k_u_Nm"),
    ("fuzzy_pid", {"k_ec": -1.0}, "k_ec"),
    ("fofpid", {"k_i": math.nan}, "k_i"),
    ("fofpid", {"lambda_order": 0.0}, "lambda_order"),
    ("fofpid", {"lambda_order": 1.2}, "lambda_order"),
    ("fofpid", {"mu_order": math.nan}, "mu_order"),
    ("fofpid", {"method": "tustin"}, "method"),
    ("fofpid", {"band_rad_s": [100.0, 0.01]}, "band_rad_s"),
    ("fofpid", {"n": 0}, "filter order N"),
    ("fofpid", {"b": math.nan}, "improved Oustaloup b"),
])
def test_bad_parameters(name, over, quantity):
    with pytest.raises(InputError, match=quantity.replace("(", r"\(")):
        make_force_controller(name, DT, over)


def test_factory_refuses_unknown_name_and_key():
    with pytest.raises(InputError, match="force controller"):
        make_force_controller("pid", DT)
    with pytest.raises(InputError, match="override key 'kp'") as info:
        make_force_controller("pi", DT, {"kp": 1.0})
    assert "kp_Nm_per_N" in str(info.value)
    with pytest.raises(InputError, match="override key 'fuzzy_grid_points'"):
        make_force_controller("pi", DT, {"fuzzy_grid_points": 31})   # the PI has no fuzzy surface
    with pytest.raises(InputError, match="dt_s"):
        make_force_controller("pi", -1e-3)


def test_yaml_keys_are_constructor_arguments():
    data = load_config()
    for name, cls in CONTROLLERS.items():
        args = set(inspect.signature(cls).parameters) - {"dt_s"}
        assert set(controller_parameters(name)) == args
        assert set(data[name]) == set(SECTION_KEYS[name])
    assert set(data["common"]) == set(COMMON_KEYS)


@pytest.mark.parametrize("edit,match", [
    (lambda d: d["pi"].update(kd=1.0), "kd"),
    (lambda d: d["fofpid"].pop("mu_order"), "mu_order"),
    (lambda d: d.update(pid={}), "pid"),
])
def test_yaml_unknown_or_missing_key_refused(tmp_path, edit, match):
    data = load_config()
    edit(data)
    path = tmp_path / "fc.yaml"
    path.write_text(yaml.safe_dump(data))
    with pytest.raises(InputError, match=match):
        make_force_controller("pi", DT, config_path=path)
