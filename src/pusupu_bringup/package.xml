<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>pusupu_bringup</name>
  <version>0.1.0</version>
  <description>Graph bring-up: the orchestrator that launches, configures and supervises the node graph of a run, and the graph configuration.</description>
  <maintainer email="dev@pusupu.invalid">pusupu developers</maintainer>
  <license>Apache-2.0</license>

  <!--
    Layer 4, ROS: may import every package of the layers below (the nodes' packages, bag
    transport, the in-process simulation and analysis), never pusupu_experiments or pusupu.
    The pusupu packages declared below are the ones it may import (test/test_structure.py
    holds the code to them; the layering is LAYERS in tools/structure_report.py).
  -->
  <exec_depend>pusupu_common</exec_depend>
  <exec_depend>pusupu_ros</exec_depend>
  <exec_depend>pusupu_scenarios</exec_depend>
  <exec_depend>pusupu_bag_transport</exec_depend>
  <exec_depend>pusupu_sim</exec_depend>
  <exec_depend>pusupu_analysis</exec_depend>
  <exec_depend>pusupu_dynamics</exec_depend>
  <exec_depend>pusupu_position_ctrl</exec_depend>
  <exec_depend>pusupu_force_ctrl</exec_depend>
  <exec_depend>pusupu_plant_sim</exec_depend>
  <exec_depend>rclpy</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>lifecycle_msgs</exec_depend>
  <exec_depend>rcl_interfaces</exec_depend>
  <exec_depend>rosgraph_msgs</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>std_srvs</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>python3-tqdm</exec_depend>
  <!-- the tests also use mcap-ros2-support (pip, requirements.txt; no rosdep key) -->
  <test_depend>python3-pytest</test_depend>
  <test_depend>sensor_msgs</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
