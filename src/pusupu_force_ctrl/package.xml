<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>pusupu_force_ctrl</name>
  <version>0.1.0</version>
  <description>DSP role: PI, fuzzy-PID and fractional-order fuzzy-PID force control of the redundant axis 6, Oustaloup filters, and the dsp node.</description>
  <maintainer email="dev@pusupu.invalid">pusupu developers</maintainer>
  <license>Apache-2.0</license>

  <!--
    Layer 1, a model package: a ROS-free numerical core (every module but *_node.py) and
    the thin dsp node (dsp_node.py). The core may import pusupu_common; the node adds
    pusupu_ros, pusupu_msgs and the ROS message packages. pusupu_plant_sim is a data
    dependency: its config/drives.yaml (screw lead, speed limit), read as YAML through
    pusupu_common.config, not imported.
    The pusupu packages declared below are the ones it may import (test/test_structure.py
    holds the code to them; the layering is LAYERS in tools/structure_report.py).
  -->
  <exec_depend>pusupu_common</exec_depend>
  <exec_depend>pusupu_plant_sim</exec_depend>
  <exec_depend>pusupu_ros</exec_depend>
  <exec_depend>pusupu_msgs</exec_depend>
  <exec_depend>rclpy</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-scipy</exec_depend>
  <!-- numba (pip, requirements.txt; the compiled kernels) -->
  <!-- test: fuzzy.direct_inference, the reference test_fuzzy checks the surface against, uses
       scikit-fuzzy (pip, requirements.txt; no rosdep key) -->
  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
