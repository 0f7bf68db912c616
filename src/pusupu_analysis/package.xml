<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>pusupu_analysis</name>
  <version>0.1.0</version>
  <description>Analysis of recorded runs without ROS: metrics and statistics, results recomputed from a bag, the HTML report and figures.</description>
  <maintainer email="dev@pusupu.invalid">pusupu developers</maintainer>
  <license>Apache-2.0</license>

  <!--
    Layer 3, ROS-free: may import pusupu_common, pusupu_bag, pusupu_scenarios and the model
    packages' cores (pusupu_dynamics, pusupu_force_ctrl; and the four nodes' parameter
    modules, for a run's parameters: run_params); no node module, rclpy or message
    package. Reading a bag back loads neither numba nor scipy (test/test_analyze.py).
    The pusupu packages declared below are the ones it may import (test/test_structure.py
    holds the code to them; the layering is LAYERS in tools/structure_report.py).
  -->
  <exec_depend>pusupu_common</exec_depend>
  <exec_depend>pusupu_bag</exec_depend>
  <exec_depend>pusupu_scenarios</exec_depend>
  <exec_depend>pusupu_dynamics</exec_depend>
  <exec_depend>pusupu_force_ctrl</exec_depend>
  <exec_depend>pusupu_position_ctrl</exec_depend>
  <exec_depend>pusupu_plant_sim</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-scipy</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>
  <!-- plotly (pip, requirements.txt; no rosdep key) -->
  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
