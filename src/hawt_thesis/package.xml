<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>hawt_thesis</name>
  <version>0.2.0</version>
  <description>The thesis experiments reproduced offline (hawt experiment): development only, no product package depends on it.</description>
  <maintainer email="dev@hawt-fdi.invalid">HAWT FDI team</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>hawt_common</exec_depend>
  <exec_depend>hawt_controller</exec_depend>
  <exec_depend>hawt_fdi_common</exec_depend>
  <exec_depend>hawt_analysis</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
