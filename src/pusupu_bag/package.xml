<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>pusupu_bag</name>
  <version>0.1.0</version>
  <description>ROS-free MCAP bag input/output: the writer, the reader and metadata, repair of a damaged bag.</description>
  <maintainer email="dev@pusupu.invalid">pusupu developers</maintainer>
  <license>Apache-2.0</license>

  <!--
    Layer 2, ROS-free: may import pusupu_common only; no rclpy, no message package (messages
    are encoded and decoded from their definitions). It also holds the recorder node's
    parameter schema (recorder_params, schema/recorder.yaml; the node is pusupu_bag_transport's),
    so the ROS-free analysis reads a run's parameters back.
    The pusupu packages declared below are the ones it may import (test/test_structure.py
    holds the code to them; the layering is LAYERS in tools/structure_report.py).
  -->
  <exec_depend>pusupu_common</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <!-- mcap, mcap-ros2-support, zstandard, lz4 (pip, requirements.txt; no rosdep key) -->
  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
