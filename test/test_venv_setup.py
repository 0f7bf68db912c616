"""``source .venv/setup.bash``: the one way a user's shell, ROS tools and rclpy scripts find
pusupu's packages and interfaces (the venv as a ROS prefix, as a colcon install's
``setup.bash`` makes its install one); ``./with-venv`` sources the same file.

No ``ros2`` CLI is on PyPI, so the checks do what its verbs do under the hood, with the
ament index (``ament_index_python``), in a fresh shell whose environment holds only PATH
and HOME (``env -i``): ``ros2 pkg prefix`` (``get_package_prefix``), ``ros2 interface
show`` (the package's ``rosidl_interfaces`` resource and ``share/<pkg>/msg/<Type>.msg``),
``rosidl_runtime_py.utilities.get_message`` (the ``<pkg>.msg`` module's class, whose type
support then loads) and ``ros2 run`` (``<prefix>/lib/<pkg>/<exe>``). Without the script
the same lookups fail: the test shows that the script is what makes them work.
"""
from __future__ import annotations

import importlib.util
import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
VENV = Path(sys.prefix)
SETUP = VENV / "setup.bash"
MSG_SOURCES = ROOT / "src" / "pusupu_msgs" / "msg"
# package -> its node executables (setup.py console scripts, laid out in lib/<pkg>/)
EXECUTABLES = {"pusupu_plant_sim": "plant_node", "pusupu_dynamics": "planner_node",
               "pusupu_position_ctrl": "pmac_node", "pusupu_force_ctrl": "dsp_node",
               "pusupu_bag_transport": "recorder_node"}

# What the ros2 verbs look up, printed as JSON by the venv's python.
LOOKUPS = """
import importlib, json, os, sys
from ament_index_python import get_resource
from ament_index_python.packages import get_package_prefix, get_package_share_directory

execs = json.loads(sys.argv[1])
out = {"prefix": sys.prefix}
share = get_package_share_directory("pusupu_msgs")                 # ros2 interface show ...
out["share"] = share
out["interfaces"] = get_resource("rosidl_interfaces", "pusupu_msgs")[0].split()
with open(os.path.join(share, "msg", "AxisCommand.msg")) as f:
    out["msg_text"] = f.read()
pkg, kind, name = "pusupu_msgs/msg/AxisCommand".split("/")         # rosidl_runtime_py get_message
cls = getattr(importlib.import_module(pkg + "." + kind), name)
from rclpy.serialization import deserialize_message, serialize_message
out["round_trip_step"] = deserialize_message(serialize_message(cls(step=7)), cls).step
out["run"] = {p: os.path.join(get_package_prefix(p), "lib", p, e) for p, e in execs.items()}   # ros2 run
print(json.dumps(out))
"""


def clean_env(home: Path, **extra: str) -> dict:
    """A new login's environment as ``env -i PATH=... HOME=...`` leaves it."""
    return {"PATH": "/usr/bin:/bin", "HOME": str(home), **extra}


def in_fresh_shell(shell: str, script: str, home: Path, *args: str, **extra: str) -> subprocess.CompletedProcess:
    return subprocess.run([shell, "-c", script, shell, *args], cwd=home, env=clean_env(home, **extra),
                          capture_output=True, text=True, timeout=300)


def load_bootstrap():
    spec = importlib.util.spec_from_file_location("bootstrap_under_test", ROOT / "tools" / "bootstrap.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_bootstrap_writes_the_setup_script_once(tmp_path):
    """Idempotent: written when missing or different, left alone when current; it names the
    venv and every bundled library folder of the ROS wheels, quoted for the shell."""
    bootstrap = load_bootstrap()
    venv = tmp_path / "a venv's 'dir'"
    libs = venv / "lib" / "python3.11" / "site-packages" / "ros_rcl.libs"
    libs.mkdir(parents=True)
    assert bootstrap.write_setup_script(venv) is True
    first = (venv / "setup.bash").read_text()
    assert bootstrap.write_setup_script(venv) is False
    assert (venv / "setup.bash").read_text() == first
    (venv / "setup.bash").write_text("# edited\n")
    assert bootstrap.write_setup_script(venv) is True
    assert (venv / "setup.bash").read_text() == first
    assert not list(venv.glob("*.tmp"))


@pytest.mark.slow
@pytest.mark.parametrize("shell", ["bash", "sh"])
def test_ros_lookups_find_pusupu_after_sourcing_the_script(shell, tmp_path):
    assert SETUP.is_file(), "the bootstrap writes .venv/setup.bash"
    r = in_fresh_shell(shell, '. "$1" && python -c "$2" "$3"', tmp_path, str(SETUP), LOOKUPS,
                       json.dumps(EXECUTABLES))
    assert r.returncode == 0, r.stderr[-3000:]
    out = json.loads(r.stdout.strip().splitlines()[-1])
    assert Path(out["prefix"]) == VENV                              # `python` is the venv's
    assert Path(out["share"]) == VENV / "share" / "pusupu_msgs"
    assert {f"msg/{p.name}" for p in MSG_SOURCES.glob("*.msg")} <= set(out["interfaces"])
    assert out["msg_text"] == (MSG_SOURCES / "AxisCommand.msg").read_text()
    assert out["round_trip_step"] == 7
    for package, exe in EXECUTABLES.items():
        path = Path(out["run"][package])
        assert path == VENV / "lib" / package / exe and os.access(path, os.X_OK), path


@pytest.mark.slow
def test_the_same_lookups_fail_without_the_script(tmp_path):
    """The venv's python alone (no AMENT_PREFIX_PATH) has no ament index: what the test above
    checks comes from the script, not from the test's own environment."""
    r = in_fresh_shell("bash", '"$1" -c "$2" "$3"', tmp_path, str(VENV / "bin" / "python"), LOOKUPS,
                       json.dumps(EXECUTABLES))
    assert r.returncode != 0 and "AMENT_PREFIX_PATH" in r.stderr, (r.stdout, r.stderr[-3000:])


@pytest.mark.slow
def test_message_libraries_resolve_after_sourcing_the_script(tmp_path):
    """The generated libraries have no RPATH: a program that is not the venv's python (and
    ldd) finds their dependencies through LD_LIBRARY_PATH, which the script sets."""
    libraries = [*(VENV / "lib").glob("libpusupu_msgs__*.so"),
                 *VENV.glob("lib/python3*/site-packages/pusupu_msgs/*.so")]
    assert len(libraries) >= 8
    check = 'for f in "$@"; do ldd "$f" | grep "not found" && exit 1; done; exit 0'
    without = in_fresh_shell("bash", check, tmp_path, *map(str, libraries))
    assert without.returncode == 1 and "not found" in without.stdout
    sourced = in_fresh_shell("bash", f'. "$1" || exit 3; shift; {check}', tmp_path, str(SETUP), *map(str, libraries))
    assert sourced.returncode == 0, sourced.stdout[-3000:] + sourced.stderr[-3000:]


@pytest.mark.slow
def test_sourcing_twice_adds_each_entry_once_and_keeps_the_user_s(tmp_path):
    show = 'printf "%s\\n" "$AMENT_PREFIX_PATH" "$CMAKE_PREFIX_PATH" "$PATH" "$LD_LIBRARY_PATH" "$VIRTUAL_ENV" "$ROS_DISTRO"'
    r = in_fresh_shell("bash", f'. "$1" && . "$1" && {show}', tmp_path, str(SETUP),
                       AMENT_PREFIX_PATH="/opt/other_ws", LD_LIBRARY_PATH="/opt/other_lib")
    assert r.returncode == 0, r.stderr
    ament, cmake, path, ld, virtual_env, distro = r.stdout.splitlines()
    assert ament.split(":") == [str(VENV), "/opt/other_ws"] and cmake == str(VENV)
    assert path.split(":") == [str(VENV / "bin"), "/usr/bin", "/bin"]
    ld_parts = ld.split(":")
    assert ld_parts[0] == str(VENV / "lib") and ld_parts[-1] == "/opt/other_lib"
    assert len(ld_parts) == len(set(ld_parts))
    assert (virtual_env, distro) == (str(VENV), "jazzy")


@pytest.mark.slow
def test_with_venv_runs_commands_with_the_script_sourced(tmp_path):
    """``./with-venv CMD`` from a bare environment: CMD sees what the script sets. PYTHON is
    this venv's interpreter, so the bootstrap it runs finds its stamps current."""
    r = subprocess.run([str(ROOT / "with-venv"), "python", "-c", LOOKUPS, json.dumps(EXECUTABLES)],
                       cwd=tmp_path, env=clean_env(tmp_path, PYTHON=sys.executable), capture_output=True,
                       text=True, timeout=600)
    assert r.returncode == 0, r.stderr[-3000:]
    out = json.loads(r.stdout.strip().splitlines()[-1])
    assert Path(out["prefix"]) == VENV and Path(out["share"]) == VENV / "share" / "pusupu_msgs"
