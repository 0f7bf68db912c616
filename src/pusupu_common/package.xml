<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>pusupu_common</name>
  <version>0.1.0</version>
  <description>Shared pieces of the pusupu packages without ROS: input validation, strict YAML loading, parameter schemas, the time base, real-time scheduling and run folders.</description>
  <maintainer email="dev@pusupu.invalid">pusupu developers</maintainer>
  <license>Apache-2.0</license>

  <!--
    Layer 0, ROS-free: imports no other pusupu package, no rclpy, no message package.
  -->
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
