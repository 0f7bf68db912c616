<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>pusupu_sim</name>
  <version>0.1.0</version>
  <description>The in-process simulation: the lockstep engine over the node roles, pusupu simulate, the single-axis runs and Dou&apos;s example (no ROS imports).</description>
  <maintainer email="dev@pusupu.invalid">pusupu developers</maintainer>
  <license>Apache-2.0</license>

  <!--
    Layer 3, ROS-free: may import pusupu_common, the model packages' cores, pusupu_scenarios
    and pusupu_analysis (the summary of a run); no node module, rclpy or message package.
    The pusupu packages declared below are the ones it may import (test/test_structure.py
    holds the code to them; the layering is LAYERS in tools/structure_report.py).
  -->
  <exec_depend>pusupu_common</exec_depend>
  <exec_depend>pusupu_scenarios</exec_depend>
  <exec_depend>pusupu_dynamics</exec_depend>
  <exec_depend>pusupu_position_ctrl</exec_depend>
  <exec_depend>pusupu_force_ctrl</exec_depend>
  <exec_depend>pusupu_plant_sim</exec_depend>
  <exec_depend>pusupu_analysis</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>
  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
