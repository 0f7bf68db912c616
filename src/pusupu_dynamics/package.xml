<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>pusupu_dynamics</name>
  <version>0.1.0</version>
  <description>6PUS-UPU mechanism model: kinematics, Kane inverse dynamics and force distribution (numpy reference and compiled kernels), trajectories, the planner and calibration; and the planner node.</description>
  <maintainer email="dev@pusupu.invalid">pusupu developers</maintainer>
  <license>Apache-2.0</license>

  <!--
    Layer 1, a model package: a ROS-free numerical core (every module but *_node.py) and
    the thin planner node (planner_node.py). The core may import pusupu_common only; the
    node adds pusupu_ros, pusupu_msgs and the ROS message packages.
    The pusupu packages declared below are the ones it may import (test/test_structure.py
    holds the code to them; the layering is LAYERS in tools/structure_report.py).
  -->
  <exec_depend>pusupu_common</exec_depend>
  <exec_depend>pusupu_ros</exec_depend>
  <exec_depend>pusupu_msgs</exec_depend>
  <exec_depend>rclpy</exec_depend>
  <exec_depend>rosgraph_msgs</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-scipy</exec_depend>
  <!-- numba (pip, requirements.txt; the compiled kernels) -->
  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
