"""What a ROS install of pusupu holds, and ``ros2 run`` against one: the packages, the
node executable of each role, an executable found as ``ros2 run`` finds it
(``pusupu_testing.ros2_run``), and the plant node started that way."""
from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest
from rcl_interfaces.srv import GetParameters

from pusupu_bringup.supervisor import LifecycleClient
from pusupu_ros.node_base import write_params_file

ROS2_RUN = [sys.executable, "-m", "pusupu_testing.ros2_run"]
# (package, executable): the node of each role; the pusupu command is the pusupu package's.
EXECUTABLES = [("pusupu_dynamics", "planner_node"), ("pusupu_position_ctrl", "pmac_node"),
               ("pusupu_force_ctrl", "dsp_node"), ("pusupu_plant_sim", "plant_node"),
               ("pusupu_bag_transport", "recorder_node"), ("pusupu", "pusupu")]
PACKAGES = ["pusupu_msgs", "pusupu_common", "pusupu_ros", "pusupu_dynamics", "pusupu_position_ctrl",
            "pusupu_force_ctrl", "pusupu_plant_sim", "pusupu_scenarios", "pusupu_bag", "pusupu_bag_transport",
            "pusupu_sim", "pusupu_analysis", "pusupu_bringup", "pusupu_experiments", "pusupu", "pusupu_testing"]


def which(package: str, executable: str, env: dict) -> Path:
    """The path ``ros2 run PACKAGE EXECUTABLE`` runs in the environment ``env``."""
    out = subprocess.run([*ROS2_RUN, "--which", package, executable], env=env, capture_output=True,
                         text=True, timeout=60)
    assert out.returncode == 0, out.stderr
    return Path(out.stdout.strip())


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
