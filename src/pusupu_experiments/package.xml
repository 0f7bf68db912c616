<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>pusupu_experiments</name>
  <version>0.1.0</version>
  <description>Experiments over many runs: controller comparisons, the plant-sensitivity study, gain tuning, and Dask task distribution.</description>
  <maintainer email="dev@pusupu.invalid">pusupu developers</maintainer>
  <license>Apache-2.0</license>

  <!--
    Layer 5: may import every package of the layers below, never pusupu (the API and CLI).
    The pusupu packages declared below are the ones it may import (test/test_structure.py
    holds the code to them; the layering is LAYERS in tools/structure_report.py).
  -->
  <exec_depend>pusupu_common</exec_depend>
  <exec_depend>pusupu_scenarios</exec_depend>
  <exec_depend>pusupu_sim</exec_depend>
  <exec_depend>pusupu_analysis</exec_depend>
  <exec_depend>pusupu_bringup</exec_depend>
  <exec_depend>pusupu_dynamics</exec_depend>
  <exec_depend>pusupu_force_ctrl</exec_depend>
  <exec_depend>pusupu_plant_sim</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-scipy</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>python3-tqdm</exec_depend>
  <!-- dask distributed (pip, requirements.txt; no rosdep key) -->
  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
