"""The pusupu command: every subcommand is wired and documented, bad input exits 2."""

import subprocess
import sys

import pytest

from pusupu.cli import build_parser, main

SUBCOMMANDS = ("run", "simulate", "dou", "compare")


def test_every_subcommand_has_help(capsys):
    parser = build_parser()
    help_text = parser.format_help()
    for name in SUBCOMMANDS:
        assert name in help_text
        with pytest.raises(SystemExit) as info:
            main([name, "--help"])
        assert info.value.code == 0
        assert "usage: pusupu " + name in capsys.readouterr().out


def test_the_command_table_names_what_each_module_registers(capsys):
    """commands.SUBCOMMANDS (command -> module): each command's parser built alone knows
    that command (its help) and refuses the others; the whole parser knows them all."""
    from pusupu.commands import SUBCOMMANDS
    assert all(name in build_parser().format_help() for name in SUBCOMMANDS)
    names = list(SUBCOMMANDS)
    for i, name in enumerate(names):
        parser = build_parser(name)
        with pytest.raises(SystemExit) as info:
            parser.parse_args([name, "--help"])
        assert info.value.code == 0 and "usage: pusupu " + name in capsys.readouterr().out
        other = names[(i + 1) % len(names)]
        with pytest.raises(SystemExit) as info:
            parser.parse_args([other, "--help"])
        assert info.value.code == 2 and "invalid choice" in capsys.readouterr().err


def test_bad_scenario_exits_2_with_a_reason(tmp_path, capsys):
    assert main(["simulate", "--scenario", "no_such_scenario", "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert "no_such_scenario" in err and "dou_circle" in err
    assert not (tmp_path / "o").exists()


def test_console_script_is_installed():
    """The ``pusupu`` script beside this venv's python runs the CLI (``python -m pusupu.cli``
    ran here before: it passed with no script installed)."""
    from pathlib import Path
    script = Path(sys.executable).with_name("pusupu")
    assert script.is_file(), script
    out = subprocess.run([str(script), "--help"], capture_output=True, text=True, timeout=120)
    assert out.returncode == 0 and out.stdout.startswith("usage: pusupu ") and "simulate" in out.stdout, out.stderr


def test_force_torque_clamp_within_drive_six():
    """The DSP's torque clamp must be one drive 6 can deliver (current limit x K_e)."""
    from pusupu_force_ctrl.factory import controller_parameters
    from pusupu_plant_sim.drive import load_drive_config
    params, modes = load_drive_config()
    drive_max = params.current_limit_A * params.torque_constant_Nm_A
    for name in ("pi", "fuzzy_pid", "fofpid"):
        assert 0 < controller_parameters(name)["torque_limit_Nm"] <= drive_max
