<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>hawt_scada</name>
  <version>0.2.0</version>
  <description>OPC UA SCADA bridge: the FDI state and alarms of one turbine or a whole farm.</description>
  <maintainer email="dev@hawt-fdi.invalid">HAWT FDI team</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>hawt_common</exec_depend>
  <exec_depend>hawt_fdi_common</exec_depend>  <!-- the estimator registry: alarms, values -->
  <exec_depend>hawt_fdi_kf</exec_depend>
  <exec_depend>hawt_fdi_imm</exec_depend>
  <exec_depend>rclpy</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-asyncua</exec_depend>
  <exec_depend>python3-cryptography</exec_depend>
  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
