<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>hawt_bringup</name>
  <version>0.2.0</version>
  <description>The hawt command: launcher, MCAP recorder and player, and the Jazzy launch file.</description>
  <maintainer email="dev@hawt-fdi.invalid">HAWT FDI team</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>hawt_common</exec_depend>
  <exec_depend>hawt_turbine</exec_depend>
  <exec_depend>hawt_bag</exec_depend>
  <exec_depend>hawt_fdi_common</exec_depend>
  <exec_depend>hawt_plant_sim</exec_depend>
  <exec_depend>hawt_controller</exec_depend>
  <exec_depend>hawt_fdi_kf</exec_depend>
  <exec_depend>hawt_fdi_imm</exec_depend>
  <exec_depend>hawt_scada</exec_depend>
  <exec_depend>rclpy</exec_depend>
  <exec_depend>rosgraph_msgs</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>python3-foxglove-sdk-pip</exec_depend>  <!-- hawt view, hawt launch --foxglove -->
  <exec_depend>launch</exec_depend>
  <exec_depend>launch_ros</exec_depend>
  <test_depend>python3-pytest</test_depend>
  <test_depend>python3-hypothesis</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
