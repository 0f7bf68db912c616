"""ROS build conformance: the workspace builds with colcon in the venv, and
the generated messages import and round-trip through rclpy.serialization."""

import os
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
VENV = Path(sys.prefix)
PACKAGES = ["pusupu_msgs", "pusupu_common", "pusupu_dynamics", "pusupu_position_ctrl",
            "pusupu_force_ctrl", "pusupu_plant_sim", "pusupu_bringup"]


def test_messages_round_trip():
    from rclpy.serialization import deserialize_message, serialize_message
    from pusupu_msgs.msg import AxisCommand, ControllerState, ForceDistribution

    dist = ForceDistribution()
    dist.step = 42
    dist.method = ForceDistribution.METHOD_MINIMAX
    dist.branch_force = [1.0, -2.0, 3.5, 4.0, 5.0, -6.25]
    dist.constraint_torque = 0.75
    dist.condition_number = 12.5
    dist.header.stamp.sec = 3
    back = deserialize_message(serialize_message(dist), ForceDistribution)
    assert back == dist and list(back.branch_force) == [1.0, -2.0, 3.5, 4.0, 5.0, -6.25]

    cmd = AxisCommand(step=7, mode=AxisCommand.MODE_SPEED, axis_names=["axis_1", "axis_2"],
                      command=[0.5, -0.25])
    assert deserialize_message(serialize_message(cmd), AxisCommand) == cmd
    state = ControllerState(controller="imc", axis_names=["axis_1"], reference=[0.1],
                            measured=[0.09], error=[0.01], output=[3.0], saturated=True)
    assert deserialize_message(serialize_message(state), ControllerState) == state


@pytest.mark.slow
def test_colcon_build_workspace(tmp_path):
    env = dict(os.environ)
    env["AMENT_PREFIX_PATH"] = str(VENV)
    env["CMAKE_PREFIX_PATH"] = str(VENV)
    env["PATH"] = f"{VENV / 'bin'}{os.pathsep}{env.get('PATH', '')}"
    env.pop("PYTHONPATH", None)
    cmd = [str(VENV / "bin" / "colcon"), "--log-base", str(tmp_path / "log"), "build",
           "--base-paths", str(ROOT / "src"), "--build-base", str(tmp_path / "build"),
           "--install-base", str(tmp_path / "install"), "--parallel-workers", "2",
           "--cmake-args", f"-DPython3_EXECUTABLE={sys.executable}", "-DBUILD_TESTING=OFF"]
    result = subprocess.run(cmd, cwd=tmp_path, env=env, capture_output=True, text=True, timeout=600)
    assert result.returncode == 0, result.stdout[-4000:] + result.stderr[-4000:]
    assert f"Summary: {len(PACKAGES)} packages finished" in result.stdout
    install = tmp_path / "install"
    for name in PACKAGES:
        assert (install / name / "share" / name / "package.xml").is_file(), name
        assert (install / name / "share" / "ament_index" / "resource_index" / "packages" / name).is_file()
    # The colcon-built messages, not the venv's, must import and round-trip.
    site = next((install / "pusupu_msgs" / "lib").glob("python3.*/site-packages"))
    probe = textwrap.dedent("""
        import pusupu_msgs, sys
        from pusupu_msgs.msg import ForceDistribution
        from rclpy.serialization import serialize_message, deserialize_message
        assert pusupu_msgs.__file__.startswith(sys.argv[1]), pusupu_msgs.__file__
        m = ForceDistribution(step=5, residual=1e-9)
        assert deserialize_message(serialize_message(m), ForceDistribution) == m
        print("ok")
    """)
    env_run = dict(env)
    env_run["PYTHONPATH"] = str(site)
    env_run["LD_LIBRARY_PATH"] = f"{install / 'pusupu_msgs' / 'lib'}{os.pathsep}{env.get('LD_LIBRARY_PATH', '')}"
    out = subprocess.run([sys.executable, "-c", probe, str(site)], env=env_run, capture_output=True,
                         text=True, timeout=120)
    assert out.returncode == 0 and out.stdout.strip().endswith("ok"), out.stderr[-3000:]


def test_colcon_install_ships_the_scenarios_and_configs():
    """A non-editable install must carry every shipped YAML (package_data and share/)."""
    import ast
    for pkg_dir in (ROOT / "src").iterdir():
        setup = pkg_dir / "setup.py"
        if not setup.exists():
            continue
        text = setup.read_text()
        module = pkg_dir / pkg_dir.name
        for yaml_file in module.rglob("*.yaml"):
            sub = yaml_file.parent.relative_to(module).as_posix()
            assert f"'{sub}/*.yaml'" in text, f"{yaml_file} not in {setup}'s package_data"
        ast.parse(text)
