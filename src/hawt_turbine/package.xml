<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>hawt_turbine</name>
  <version>0.2.0</version>
  <description>The turbine description shared by the simulator and the estimators: parameters, rotor tables, operating points and linear models.</description>
  <maintainer email="dev@hawt-fdi.invalid">HAWT FDI team</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>hawt_common</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-scipy</exec_depend>
  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
