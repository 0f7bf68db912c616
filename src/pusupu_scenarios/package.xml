<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>pusupu_scenarios</name>
  <version>0.1.0</version>
  <description>Scenarios: the shipped scenario files and the code that reads and checks them (no ROS imports).</description>
  <maintainer email="dev@pusupu.invalid">pusupu developers</maintainer>
  <license>Apache-2.0</license>

  <!--
    Layer 2, ROS-free: a scenario names the geometry and trajectory, the force controller's
    setting and the plant, so it may import pusupu_common and the model packages' cores
    (pusupu_dynamics, pusupu_force_ctrl, pusupu_plant_sim), never their nodes, rclpy or a
    message package.
    The pusupu packages declared below are the ones it may import (test/test_structure.py
    holds the code to them; the layering is LAYERS in tools/structure_report.py).
  -->
  <exec_depend>pusupu_common</exec_depend>
  <exec_depend>pusupu_dynamics</exec_depend>
  <exec_depend>pusupu_force_ctrl</exec_depend>
  <exec_depend>pusupu_plant_sim</exec_depend>
  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
