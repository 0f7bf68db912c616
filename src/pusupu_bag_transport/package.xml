<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>pusupu_bag_transport</name>
  <version>0.1.0</version>
  <description>Bag transport nodes: the recorder node that writes the graph to MCAP and the player that replays a bag onto a graph.</description>
  <maintainer email="dev@pusupu.invalid">pusupu developers</maintainer>
  <license>Apache-2.0</license>

  <!--
    Layer 3, ROS: may import pusupu_common, pusupu_ros, pusupu_msgs and pusupu_bag.
    The pusupu packages declared below are the ones it may import (test/test_structure.py
    holds the code to them; the layering is LAYERS in tools/structure_report.py).
  -->
  <exec_depend>pusupu_common</exec_depend>
  <exec_depend>pusupu_ros</exec_depend>
  <exec_depend>pusupu_bag</exec_depend>
  <exec_depend>pusupu_msgs</exec_depend>
  <exec_depend>rclpy</exec_depend>
  <exec_depend>rcl_interfaces</exec_depend>
  <exec_depend>rosgraph_msgs</exec_depend>
  <exec_depend>std_srvs</exec_depend>
  <exec_depend>python3-tqdm</exec_depend>
  <!-- mcap, zstandard (pip, requirements.txt; no rosdep key) -->
  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
