"""Each node is an executable a ROS user starts alone, `ros2 run PKG EXE --ros-args
--params-file FILE`, and every pusupu package is in the venv's ament index as in a
colcon install. ros2cli is not on PyPI, so helpers/ros2_run.py does what `ros2 run`
does: the package's prefix from the ament index, then ``<prefix>/lib/PKG/EXE``."""
from __future__ import annotations

import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest
from rcl_interfaces.srv import GetParameters

from pusupu_bringup.supervisor import LifecycleClient
from pusupu_ros.node_base import write_params_file

VENV = Path(sys.prefix)
ROS2_RUN = [sys.executable, str(Path(__file__).resolve().parent / "helpers" / "ros2_run.py")]
# (package, executable): the node of each role; the pusupu command is the pusupu package's.
EXECUTABLES = [("pusupu_dynamics", "planner_node"), ("pusupu_position_ctrl", "pmac_node"),
               ("pusupu_force_ctrl", "dsp_node"), ("pusupu_plant_sim", "plant_node"),
               ("pusupu_bag_transport", "recorder_node"), ("pusupu", "pusupu")]
PACKAGES = ["pusupu_msgs", "pusupu_common", "pusupu_ros", "pusupu_dynamics", "pusupu_position_ctrl",
            "pusupu_force_ctrl", "pusupu_plant_sim", "pusupu_scenarios", "pusupu_bag", "pusupu_bag_transport",
            "pusupu_sim", "pusupu_analysis", "pusupu_bringup", "pusupu_experiments", "pusupu", "pusupu_testing"]


def venv_env() -> dict:
    """The environment of the venv install, as sourcing a ROS prefix would set it."""
    env = dict(os.environ)
    env["AMENT_PREFIX_PATH"] = str(VENV)
    return env


def which(package: str, executable: str, env: dict) -> Path:
    out = subprocess.run([*ROS2_RUN, "--which", package, executable], env=env, capture_output=True,
                         text=True, timeout=60)
    assert out.returncode == 0, out.stderr
    return Path(out.stdout.strip())


def test_every_package_is_in_the_venv_ament_index(monkeypatch):
    from ament_index_python.packages import get_package_share_directory, get_packages_with_prefixes

    monkeypatch.setenv("AMENT_PREFIX_PATH", str(VENV))   # read by ament_index_python at each call
    prefixes = get_packages_with_prefixes()
    for name in PACKAGES:
        assert Path(prefixes.get(name, "")) == VENV, name
        assert (Path(get_package_share_directory(name)) / "package.xml").is_file(), name


@pytest.mark.parametrize("package,executable", EXECUTABLES)
def test_every_executable_resolves_as_ros2_run_resolves_it(package, executable):
    path = which(package, executable, venv_env())
    assert path == VENV / "lib" / package / executable
    assert os.access(path, os.X_OK)


def test_pusupu_command_stays_on_the_venv_path():
    assert Path(shutil.which("pusupu", path=str(VENV / "bin"))) == VENV / "bin" / "pusupu"


def test_unknown_package_or_executable_is_refused():
    for args, expect in ((["no_such_pkg", "plant_node"], "no_such_pkg"),
                         (["pusupu_plant_sim", "no_such_node"], "no_such_node")):
        out = subprocess.run([*ROS2_RUN, *args], env=venv_env(), capture_output=True, text=True, timeout=60)
        assert out.returncode != 0 and expect in out.stderr


def start_plant_and_check(spawn, domain_id: int, env: dict, tmp_path: Path) -> None:
    """`ros2 run pusupu_plant_sim plant_node --ros-args --params-file FILE` on ``env``:
    the node comes up as /plant in its first lifecycle state with the file's value."""
    params = write_params_file(tmp_path / "plant_params.yaml", {"plant": {"command_timeout_s": 7.25}})
    proc = spawn([*ROS2_RUN, "pusupu_plant_sim", "plant_node", "--ros-args", "--params-file", str(params)],
                 env=env)

    def alive() -> None:
        if proc.poll() is not None:
            pytest.fail(f"plant_node exited with code {proc.returncode} before it came up")

    lc = LifecycleClient(domain_id, node_name="executable_probe")
    try:
        lc.wait_for_nodes(["plant"], timeout_s=60.0, check=alive)
        assert lc.get_state("plant") == "unconfigured"
        client = lc.node.create_client(GetParameters, "/plant/get_parameters")
        assert client.wait_for_service(timeout_sec=10.0)
        future = client.call_async(GetParameters.Request(names=["command_timeout_s"]))
        lc.executor.spin_until_future_complete(future, timeout_sec=10.0)
        assert future.done(), "/plant/get_parameters did not answer"
        assert future.result().values[0].double_value == 7.25
    finally:
        lc.close()
    assert proc.poll() is None   # still running; the spawn fixture stops it by pid


@pytest.mark.slow
def test_plant_node_starts_from_the_venv_install_as_ros2_run_starts_it(tmp_path, ros_env, spawn):
    start_plant_and_check(spawn, ros_env, venv_env(), tmp_path)
