"""Each node is an executable a ROS user starts alone, `ros2 run PKG EXE --ros-args
--params-file FILE`, and every pusupu package is in the venv's ament index as in a
colcon install. ros2cli is not on PyPI, so pusupu_testing.ros2_run does what `ros2 run`
does: the package's prefix from the ament index, then ``<prefix>/lib/PKG/EXE``."""
from __future__ import annotations

import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from pusupu_testing.ros_install import EXECUTABLES, PACKAGES, ROS2_RUN, start_plant_and_check, which

VENV = Path(sys.prefix)


def venv_env() -> dict:
    """The environment of the venv install, as sourcing a ROS prefix would set it."""
    env = dict(os.environ)
    env["AMENT_PREFIX_PATH"] = str(VENV)
    return env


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


@pytest.mark.slow
def test_plant_node_starts_from_the_venv_install_as_ros2_run_starts_it(tmp_path, ros_env, spawn):
    start_plant_and_check(spawn, ros_env, venv_env(), tmp_path)
