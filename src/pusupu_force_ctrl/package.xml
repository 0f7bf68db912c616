<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>pusupu_force_ctrl</name>
  <version>0.1.0</version>
  <description>DSP role: PI, fuzzy-PID and fractional-order fuzzy-PID force control of the redundant axis 6, Oustaloup filters, and the dsp node.</description>
  <maintainer email="dev@pusupu.invalid">pusupu developers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>pusupu_common</exec_depend>
  <exec_depend>pusupu_msgs</exec_depend>
  <!-- the drives' data (config/drives.yaml: screw lead, speed limit), read as YAML -->
  <exec_depend>pusupu_plant_sim</exec_depend>
  <exec_depend>rclpy</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-scipy</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>lifecycle_msgs</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <test_depend>python3-pytest</test_depend>
  <!-- test_fuzzy checks against scikit-fuzzy (pip, requirements.txt; no rosdep key) -->

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
