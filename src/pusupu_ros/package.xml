<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>pusupu_ros</name>
  <version>0.1.0</version>
  <description>The ROS side shared by the pusupu nodes: the lifecycle node base, the lockstep protocol and the controller node shell.</description>
  <maintainer email="dev@pusupu.invalid">pusupu developers</maintainer>
  <license>Apache-2.0</license>

  <!--
    Layer 1, the rclpy side: what every node of the graph shares. May import pusupu_common
    and pusupu_msgs, nothing above.
    The pusupu packages declared below are the ones it may import (test/test_structure.py
    holds the code to them; the layering is LAYERS in tools/structure_report.py).
  -->
  <exec_depend>pusupu_common</exec_depend>
  <exec_depend>pusupu_msgs</exec_depend>
  <exec_depend>rclpy</exec_depend>
  <exec_depend>builtin_interfaces</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>lifecycle_msgs</exec_depend>
  <exec_depend>rcl_interfaces</exec_depend>
  <exec_depend>rosgraph_msgs</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
