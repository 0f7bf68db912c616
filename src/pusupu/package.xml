<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>pusupu</name>
  <version>0.1.0</version>
  <description>The pusupu Python API (import pusupu) and the pusupu command, argparse over that API.</description>
  <maintainer email="dev@pusupu.invalid">pusupu developers</maintainer>
  <license>Apache-2.0</license>

  <!--
    Layer 6, the top: may import every pusupu package (the subcommands' modules are imported
    by name in commands.py, so some of the packages below appear in no import statement).
    The pusupu packages declared below are the ones it may import (test/test_structure.py
    holds the code to them; the layering is LAYERS in tools/structure_report.py).
  -->
  <exec_depend>pusupu_common</exec_depend>
  <exec_depend>pusupu_ros</exec_depend>
  <exec_depend>pusupu_plant_sim</exec_depend>
  <exec_depend>pusupu_scenarios</exec_depend>
  <exec_depend>pusupu_sim</exec_depend>
  <exec_depend>pusupu_bringup</exec_depend>
  <exec_depend>pusupu_analysis</exec_depend>
  <exec_depend>pusupu_bag</exec_depend>
  <exec_depend>pusupu_bag_transport</exec_depend>
  <exec_depend>pusupu_experiments</exec_depend>
  <exec_depend>rclpy</exec_depend>
  <exec_depend>rcl_interfaces</exec_depend>
  <exec_depend>rosgraph_msgs</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>python3-pandas</exec_depend>
  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
