<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>hawt_analysis</name>
  <version>0.2.0</version>
  <description>Offline analysis: bag replay, identification, evaluation campaigns, statistics and reports (hawt replay, report, identify, analyze, evaluate).</description>
  <maintainer email="dev@hawt-fdi.invalid">HAWT FDI team</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>hawt_common</exec_depend>
  <exec_depend>hawt_turbine</exec_depend>
  <exec_depend>hawt_bag</exec_depend>
  <exec_depend>hawt_plant_sim</exec_depend>
  <exec_depend>hawt_controller</exec_depend>
  <exec_depend>hawt_fdi_common</exec_depend>
  <exec_depend>hawt_fdi_kf</exec_depend>
  <exec_depend>hawt_fdi_imm</exec_depend>
  <exec_depend>hawt_bringup</exec_depend>  <!-- preflight of a campaign, the hawt CLI helpers -->
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-scipy</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>
  <exec_depend>python3-distributed</exec_depend>  <!-- hawt evaluate --scheduler only -->
  <test_depend>python3-pytest</test_depend>
  <test_depend>python3-hypothesis</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
