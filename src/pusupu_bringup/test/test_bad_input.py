"""Bad input ends as a clear InputError (exit 2), never a traceback or a wrong run, for
every command that reads it: ``pusupu simulate``, ``pusupu run`` (refused before any
process starts), ``python -m pusupu_experiments.tuning``, ``python -m
pusupu_sim.single_axis`` and ``pusupu dou --geometry``. Nothing is written: neither
``--out`` nor a folder under ``runs/``."""

from __future__ import annotations

import errno
import os

import pytest
import yaml

from pusupu import cli

from pusupu_sim import single_axis

from pusupu_experiments import tuning
from pusupu_scenarios.scenario_files import scenario_dir
from pusupu_common.validation import InputError
from pusupu_testing.refusals import nothing_written, refused
from pusupu_testing.scenarios import MOVE

DOU = yaml.safe_load((scenario_dir() / "dou_circle.yaml").read_text())
WEN = yaml.safe_load((scenario_dir() / "wen_axis_load_step.yaml").read_text())


def robot(**changes) -> dict:
    data = dict(DOU, settle_s=0.05, trajectory=dict(MOVE))
    data.update(changes)
    return data


def torque_step(**entry) -> dict:
    return {"load_torque_steps": [dict({"axis": 1, "time_s": 0.1, "torque_Nm": 1.0}, **entry)]}


def dumped(data) -> str:
    return yaml.safe_dump(data, sort_keys=False)


# "billion laughs": 9 levels of lists of 9 aliases of the level before (4e8 values in
# 500 bytes); PyYAML shares the nodes, a walk over the values or a repr of them does not
LAUGHS = "".join(f"z{i}: &l{i} [" + ", ".join([f"*l{i - 1}" if i else "lol"] * 9) + "]\n" for i in range(9))


# (id, text of the scenario file, what the message must name)
ROBOT_CASES = [
    ("binary", b"\x89PNG\r\n\x1a\n\x00\x00\x00\rIHDR\xff\xfe", "UTF-8"),
    ("deep_nesting", "a: " + "[" * 20000 + "]" * 20000 + "\n", "nesting depth"),
    ("diameter_1e300", dumped(dict(DOU, trajectory=dict(DOU["trajectory"], diameter_m=1e300))), "diameter_m"),
    ("mean_speed_1e-12", dumped(dict(DOU, trajectory=dict(DOU["trajectory"], mean_speed_m_s=1e-12))),
     "trajectory duration"),
    ("times_1e9", dumped(robot(trajectory=dict(MOVE, times_s=[0.0, 1e9]))), "trajectory duration"),
    ("settle_1e5", dumped(robot(settle_s=1e5)), "settle_s"),
    ("disturbance_before_0", dumped(robot(disturbances=torque_step(time_s=-1.0))), "time_s"),
    ("disturbance_after_end", dumped(robot(disturbances=torque_step(time_s=1.0))), "time_s"),
    ("inertia_change_after_end", dumped(robot(disturbances={"inertia_changes": [
        {"axis": 2, "time_s": 5.0, "inertia_kg_m2": 0.006}]})), "time_s"),
    ("torque_1e30", dumped(robot(disturbances=torque_step(torque_Nm=1e30))), "torque_Nm"),
    ("inertia_1e30", dumped(robot(disturbances={"inertia_changes": [
        {"axis": 2, "time_s": 0.0, "inertia_kg_m2": 1e30}]})), "inertia_kg_m2"),
    ("bias_1e30", dumped(robot(load_cell={"bias_N": 1e30})), "bias_N"),
    ("noise_1e30", dumped(robot(load_cell={"noise_std_N": 1e30})), "noise_std_N"),
    ("duplicate_top_key", dumped(robot()) + "settle_s: 0.1\n", "given twice"),
    ("duplicate_nested_key", dumped(robot()).replace("  type: waypoints\n", "  type: waypoints\n  type: dou_circle\n"),
     "given twice"),
    ("alias_bomb_unknown_key", dumped(robot()) + LAUGHS + "aa: *l8\n", "anchors and aliases"),
    ("alias_bomb_known_key", LAUGHS + dumped(robot(trajectory=dict(MOVE, times_s="ALIAS"))).replace("'ALIAS'", "*l8"),
     "anchors and aliases"),
    ("bool_time", dumped(robot(trajectory=dict(MOVE, times_s=[0, True]))), "true/false"),
    ("bool_pose", dumped(robot(trajectory=dict(MOVE, poses=[MOVE["poses"][0], [True, 0, 0.3, 0, 0, 0]]))),
     "true/false"),
    ("50mm_in_1us", dumped(robot(trajectory={"type": "waypoints", "times_s": [0.0, 1e-6],
                                             "poses": [[0.0, 0.0, 0.30, 0, 0, 0], [0.05, 0.0, 0.30, 0, 0, 0]]})),
     "segment 1"),
    ("fast_middle_segment", dumped(robot(trajectory={"type": "waypoints", "times_s": [0.0, 0.5, 0.5000001, 1.0],
                                                     "poses": [[0.0, 0.0, 0.30, 0, 0, 0], [0.0, 0.0, 0.30, 0, 0, 0],
                                                               [0.0, 0.0, 0.31, 0, 0, 0], [0.0, 0.0, 0.31, 0, 0, 0]]})),
     "segment 2"),
]


def write(tmp_path, text, name="bad.yaml"):
    path = tmp_path / name
    if isinstance(text, bytes):
        path.write_bytes(text)
    else:
        path.write_text(text)
    return path


@pytest.mark.parametrize("command", ["simulate", "run", "tuning"])
@pytest.mark.parametrize("case, text, name", ROBOT_CASES, ids=[c[0] for c in ROBOT_CASES])
def test_bad_robot_scenario_exits_2_and_writes_nothing(tmp_path, runs_root, capsys, command, case, text, name):
    path = write(tmp_path, text)
    out = tmp_path / "out"
    if command == "tuning":
        code = tuning.main(["--scenario", str(path), "--controllers", "pi", "--budget", "2", "--explore", "0",
                            "--duration", "0.05", "--out", str(out)])
    else:
        argv = [command, "--scenario", str(path), "--out", str(out)]
        code = cli.main(argv + (["--no-progress"] if command == "run" else []))
    refused(capsys, code, name, str(path))
    nothing_written(runs_root, out)


def test_duration_bound_names_the_documented_maximum(tmp_path, runs_root, capsys):
    from pusupu_common.timebase import MAX_RUN_DURATION_S
    path = write(tmp_path, dumped(robot(settle_s=MAX_RUN_DURATION_S)))
    err = refused(capsys, cli.main(["simulate", "--scenario", str(path)]), "run duration")
    assert f"{MAX_RUN_DURATION_S}" in err
    # at the highest control rate the step bound comes first
    path = write(tmp_path, dumped(robot(control_rate_hz=20000, settle_s=100.0)))
    refused(capsys, cli.main(["simulate", "--scenario", str(path)]), "control steps")


def test_the_drive_limits_are_named(tmp_path, runs_root, capsys):
    path = write(tmp_path, {c[0]: c[1] for c in ROBOT_CASES}["50mm_in_1us"])
    err = refused(capsys, cli.main(["simulate", "--scenario", str(path)]), "segment 1 (t = 0 .. 1e-06 s)")
    assert "at most" in err and "drive.* parameters" in err and ("speed" in err or "acceleration" in err)


def test_binary_geometry_file_is_refused(tmp_path, runs_root, capsys):
    geo = write(tmp_path, b"\x00\x01\x02\xff\xfe\xfd" * 100, "geometry.yaml")
    path = write(tmp_path, dumped(robot(geometry="geometry.yaml")))
    refused(capsys, cli.main(["simulate", "--scenario", str(path), "--out", str(tmp_path / "o")]), str(geo))
    nothing_written(runs_root, tmp_path / "o")
    refused(capsys, cli.main(["dou", "--geometry", str(geo), "--out", str(tmp_path / "o")]), str(geo))
    nothing_written(runs_root, tmp_path / "o")


# (id, mutation of a single-axis scenario, what the message must name)
SINGLE_AXIS_CASES = [
    ("binary", None, "UTF-8"),
    ("duplicate_key", "duplicate", "given twice"),
    ("bool_duration", lambda d: d.update(duration_s=True), "duration_s"),
    ("step_before_0", lambda d: d["disturbance"].update(load_step_time_s=-1.0), "load_step_time_s"),
    ("torque_1e30", lambda d: d["disturbance"].update(load_torque_Nm=1e30), "load_torque_Nm"),
    ("duration_1e9", lambda d: d.update(duration_s=1e9), "duration_s"),
]


def single_axis_text(mutate):
    if mutate is None:
        return b"\xff\xfe\x00binary"
    if mutate == "duplicate":
        return dumped(WEN) + "duration_s: 3.0\n"
    data = yaml.safe_load(dumped(WEN))
    mutate(data)
    return dumped(data)


@pytest.mark.parametrize("command", ["simulate", "single_axis"])
@pytest.mark.parametrize("case, mutate, name", SINGLE_AXIS_CASES, ids=[c[0] for c in SINGLE_AXIS_CASES])
def test_bad_single_axis_scenario_exits_2(tmp_path, runs_root, capsys, command, case, mutate, name):
    path = write(tmp_path, single_axis_text(mutate))
    out = tmp_path / "out"
    if command == "simulate":
        code = cli.main(["simulate", "--scenario", str(path), "--out", str(out)])
    else:
        code = single_axis.main(["--scenarios", str(path)])
    refused(capsys, code, name, str(path))
    nothing_written(runs_root, out)


def test_single_axis_dt_bounded(runs_root, capsys):
    refused(capsys, single_axis.main(["--scenarios", "wen_axis_nominal", "--dt", "1e-9"]), "control steps")


@pytest.mark.parametrize("where", ["file", "under_file", "proc", "sys"])
@pytest.mark.parametrize("command", ["simulate", "simulate_single_axis", "run", "dou", "compare", "tuning"])
def test_out_that_cannot_be_a_new_folder_exits_2(tmp_path, runs_root, capsys, where, command):
    a_file = tmp_path / "a_file"
    a_file.write_text("keep me\n")
    out = {"file": a_file, "under_file": a_file / "sub", "proc": "/proc/pusupu-test-out",
           "sys": "/sys/pusupu-test-out"}[where]
    code = out_command(command, str(out), tmp_path)
    refused(capsys, code, "--out", str(out))
    assert a_file.read_text() == "keep me\n"
    nothing_written(runs_root)


def out_command(command, out, tmp_path):
    if command == "tuning":
        path = write(tmp_path, dumped(robot()), "ok.yaml")
        return tuning.main(["--scenario", str(path), "--controllers", "pi", "--budget", "2", "--explore", "0",
                            "--duration", "0.05", "--out", out])
    if command == "simulate_single_axis":
        return cli.main(["simulate", "--scenario", "wen_axis_nominal", "--out", out])
    if command in ("simulate", "run"):
        path = write(tmp_path, dumped(robot()), "ok.yaml")
        return cli.main([command, "--scenario", str(path), "--out", out]
                        + (["--no-progress"] if command == "run" else []))
    return cli.main([command, "--out", out] + (["--quick"] if command == "compare" else []))


def test_out_on_a_read_only_filesystem_exits_2(tmp_path, runs_root, capsys, monkeypatch):
    """A read-only mount (EROFS from mkdir and from creating a file), simulated: the test
    cannot mount one."""
    import pathlib

    def read_only(*args, **kwargs):
        raise OSError(errno.EROFS, os.strerror(errno.EROFS))

    monkeypatch.setattr(pathlib.Path, "mkdir", read_only)
    monkeypatch.setattr(os, "open", read_only)
    out = tmp_path / "ro" / "out"
    refused(capsys, cli.main(["simulate", "--scenario", "wen_axis_nominal", "--out", str(out)]),
            "--out", "Read-only file system")
    refused(capsys, cli.main(["simulate", "--scenario", "wen_axis_nominal"]), "runs folder", "Read-only")


def test_existing_empty_read_only_folder_is_refused(tmp_path, runs_root, capsys, monkeypatch):
    out = tmp_path / "empty"
    out.mkdir()

    def read_only(*args, **kwargs):
        raise OSError(errno.EROFS, os.strerror(errno.EROFS))

    monkeypatch.setattr(os, "open", read_only)
    refused(capsys, cli.main(["simulate", "--scenario", "wen_axis_nominal", "--out", str(out)]),
            "--out", "Read-only file system")
    assert not any(out.iterdir())


@pytest.mark.parametrize("command", ["simulate", "run"])
def test_set_value_with_an_alias_bomb_exits_2(runs_root, capsys, command):
    bomb, inner = "&i [" + ", ".join(["lol"] * 9) + "]", "i"      # one flow value, 8 levels of 9
    for anchor in "hgfedcb":
        bomb, inner = f"&{anchor} [{bomb}" + f", *{inner}" * 8 + "]", anchor
    argv = [command, "--set", f"dsp.fofpid.k_p={bomb}"] + (["--no-progress"] if command == "run" else [])
    refused(capsys, cli.main(argv), "anchors and aliases", "--set dsp.fofpid.k_p", "fofpid.k_p")
    nothing_written(runs_root)


def test_bag_metadata_with_an_alias_bomb_is_refused(tmp_path, capsys):
    """A bag's metadata.yaml is read with the same strict loader (bag readers and replay)."""
    from pusupu_bag import metadata as bag
    from pusupu_bag_transport import player as replay
    d = tmp_path / "bag"
    d.mkdir()
    (d / "metadata.yaml").write_text(LAUGHS + "rosbag2_bagfile_information:\n  version: 9\n"
                                     "  relative_file_paths: [a.mcap]\n  topics_with_message_count: *l8\n")
    for read in (bag.read_metadata, replay.open_bag):
        with pytest.raises(InputError, match="anchors and aliases") as info:
            read(d)
        assert str(d / "metadata.yaml") in str(info.value)
    refused(capsys, cli.main(["replay", str(d)]), "anchors and aliases", str(d / "metadata.yaml"))


def test_noise_option_bounded_and_refused_for_a_single_axis(runs_root, capsys):
    refused(capsys, cli.main(["simulate", "--load-cell-noise-std", "1e30"]), "--load-cell-noise-std")
    refused(capsys, cli.main(["run", "--load-cell-noise-std", "1e30", "--no-progress"]), "--load-cell-noise-std")
    refused(capsys, cli.main(["simulate", "--scenario", "wen_axis_nominal", "--load-cell-noise-std", "1"]),
            "--load-cell-noise-std", "single-axis")
