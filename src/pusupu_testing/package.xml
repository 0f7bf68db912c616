<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>pusupu_testing</name>
  <version>0.1.0</version>
  <description>Test support for the pusupu packages: shared fixtures, builders and helper programs (not imported by product code).</description>
  <maintainer email="dev@pusupu.invalid">pusupu developers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>pusupu_common</exec_depend>
  <exec_depend>pusupu_bag</exec_depend>
  <exec_depend>pusupu_sim</exec_depend>
  <exec_depend>pusupu_ros</exec_depend>
  <exec_depend>pusupu_bringup</exec_depend>
  <exec_depend>python3-pytest</exec_depend>
  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
