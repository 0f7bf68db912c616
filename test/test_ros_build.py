"""ROS build conformance: the workspace builds with colcon in the venv, every
node is an executable of the colcon install that starts as `ros2 run` starts it,
`colcon test` runs each package's own tests, and the generated messages import
and round-trip through rclpy.serialization."""

import os
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

from pusupu_testing.ros_install import EXECUTABLES, PACKAGES, start_plant_and_check, which

ROOT = Path(__file__).resolve().parent.parent
VENV = Path(sys.prefix)


def colcon_env() -> dict:
    """What a ROS user has before sourcing a workspace: the underlay (here the venv)."""
    env = dict(os.environ)
    env["AMENT_PREFIX_PATH"] = str(VENV)
    env["CMAKE_PREFIX_PATH"] = str(VENV)
    env["PATH"] = f"{VENV / 'bin'}{os.pathsep}{env.get('PATH', '')}"
    env.pop("PYTHONPATH", None)
    return env


def colcon(verb: list[str], tmp_path: Path, env: dict, timeout_s: float = 600) -> str:
    """Run colcon VERB with its log, build and install bases under ``tmp_path``."""
    cmd = [str(VENV / "bin" / "colcon"), "--log-base", str(tmp_path / "log"), *verb]
    result = subprocess.run(cmd, cwd=tmp_path, env=env, capture_output=True, text=True, timeout=timeout_s)
    assert result.returncode == 0, result.stdout[-4000:] + result.stderr[-4000:]
    return result.stdout


def sourced_env(install: Path, env: dict) -> dict:
    """The environment after `source install/setup.bash`, as a ROS user runs nodes."""
    out = subprocess.run(["bash", "-c", 'source "$1/setup.bash" && env -0', "bash", str(install)],
                         env=env, capture_output=True, timeout=120)
    assert out.returncode == 0, out.stderr[-3000:]
    return dict(item.split("=", 1) for item in out.stdout.decode().split("\0") if "=" in item)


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
def test_colcon_build_workspace(tmp_path, ros_env, spawn):
    env = colcon_env()
    stdout = colcon(["build", "--base-paths", str(ROOT / "src"), "--build-base", str(tmp_path / "build"),
                     "--install-base", str(tmp_path / "install"), "--parallel-workers", "2",
                     "--cmake-args", f"-DPython3_EXECUTABLE={sys.executable}", "-DBUILD_TESTING=OFF"],
                    tmp_path, env)
    assert f"Summary: {len(PACKAGES)} packages finished" in stdout
    install = tmp_path / "install"
    for name in PACKAGES:
        assert (install / name / "share" / name / "package.xml").is_file(), name
        assert (install / name / "share" / "ament_index" / "resource_index" / "packages" / name).is_file()
    # Every node an executable of the workspace, found as `ros2 run` finds it, and the
    # plant started that way on the sourced workspace.
    ws_env = sourced_env(install, env)
    for package, name in EXECUTABLES:
        assert which(package, name, ws_env) == install / package / "lib" / package / name
    start_plant_and_check(spawn, ros_env, ws_env, tmp_path)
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


@pytest.mark.slow
def test_colcon_test_runs_each_packages_own_tests(tmp_path):
    """`colcon test` on built packages runs their src/<pkg>/test (it ran 0 tests when
    setup.py did not name pytest) and `colcon test-result` counts them."""
    env = colcon_env()
    chosen = ["pusupu_common", "pusupu_force_ctrl"]   # small, no messages build needed
    bases = ["--base-paths", *(str(ROOT / "src" / p) for p in chosen), "--build-base", str(tmp_path / "build"),
             "--install-base", str(tmp_path / "install")]
    colcon(["build", *bases], tmp_path, env)
    colcon(["test", *bases, "--packages-select", *chosen], tmp_path, env)
    out = subprocess.run([str(VENV / "bin" / "colcon"), "test-result", "--test-result-base", str(tmp_path / "build"),
                          "--all", "--verbose"], env=env, capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stdout[-3000:] + out.stderr[-3000:]   # nonzero on any failure
    import re
    counts = dict(re.findall(r"build/(\w+)/pytest\.xml: (\d+) tests, 0 errors, 0 failures", out.stdout))
    assert set(counts) == set(chosen), out.stdout
    for name in chosen:   # exactly the tests pytest collects in the package's own test folder
        collected = subprocess.run([sys.executable, "-m", "pytest", "--collect-only", "-q", "-p", "no:cacheprovider",
                                    str(ROOT / "src" / name / "test")], capture_output=True, text=True, timeout=300)
        n = re.search(r"(\d+) tests? collected", collected.stdout)
        assert n, collected.stdout[-2000:]
        assert int(counts[name]) == int(n.group(1)) > 0, (name, counts[name], n.group(1))
