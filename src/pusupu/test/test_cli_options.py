"""cli_options: the options and the table shared by pusupu simulate and pusupu run."""
import argparse
import io

import pytest

from pusupu import cli_options as co
from pusupu.cli import main
from pusupu_common.validation import InputError


def parser():
    p = argparse.ArgumentParser(prog="x")
    co.add_controller_arguments(p)
    co.add_set_argument(p, "a parameter")
    return p


def test_controller_arguments_defaults_choices_and_repeated_set():
    a = parser().parse_args([])
    assert (a.scenario, a.position_controller, a.force_controller) == (co.DEFAULT_SCENARIO, "imc", "fofpid")
    assert a.load_cell_noise_std is None and a.out is None and a.set == []
    a = parser().parse_args(["--set", "pmac.x=1", "--set", "dsp.y=2", "--position-controller", "three_loop"])
    assert a.set == ["pmac.x=1", "dsp.y=2"] and a.position_controller == "three_loop"
    with pytest.raises(SystemExit) as info:
        parser().parse_args(["--force-controller", "pid"])
    assert info.value.code == 2


def test_run_and_simulate_take_the_same_shared_options(capsys):
    shared = ["--scenario", "--position-controller", "--force-controller", "--load-cell-noise-std", "--out", "--set"]
    for command in ("run", "simulate"):
        with pytest.raises(SystemExit):
            main([command, "--help"])
        text = capsys.readouterr().out
        for option in shared:
            assert f"{option} " in text, (command, option)
        assert "{three_loop,imc}" in text and "{pi,fuzzy_pid,fofpid}" in text


@pytest.mark.parametrize("value, ok", [(None, True), (0.0, True), (5.0, True), (-1.0, False), (1e9, False)])
def test_check_controller_arguments_bounds_the_noise(value, ok):
    args = argparse.Namespace(load_cell_noise_std=value)
    if ok:
        co.check_controller_arguments(args)
    else:
        with pytest.raises(InputError, match="--load-cell-noise-std"):
            co.check_controller_arguments(args)


def test_scenario_argument_resolves_a_shipped_name():
    path, kind = co.scenario_argument(argparse.Namespace(scenario="dou_circle"))
    assert path.name == "dou_circle.yaml" and kind == "robot"
    with pytest.raises(InputError, match="no_such"):
        co.scenario_argument(argparse.Namespace(scenario="no_such"))


def test_robot_table_five_position_axes_and_a_force_branch():
    summary = {"scenario": "s", "position_controller": "imc", "force_controller": "fofpid", "duration_s": 2.0,
               "real_time_factor": 11.26,
               "position_error_mm": {"min": [-0.1] * 5, "max": [0.2] * 5, "rms": [0.05] * 5},
               "branch_force_error_N": {"mean_abs": [1.0, 2.0, 3.0, 4.0, 5.0, 6.5]},
               "peak_branch_force_N": [100.0, 200.0, 300.0, 400.0, 500.0, 612.34]}
    out = io.StringIO()
    co.print_robot_table(summary, file=out)
    lines = out.getvalue().splitlines()
    assert lines[0] == "scenario s: imc + fofpid, 2.00 s simulated, real-time factor 11.3"
    assert len(lines) == 8 and lines[2].split() == ["1", "-0.100", "0.200", "0.050", "1.00", "100.0"]
    assert lines[7].split() == ["6", "(force)", "6.50", "612.3"]
