<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>trms_identification</name>
  <version>0.1.0</version>
  <description>Recording and replay of TRMS experiments as rosbag2, datasets, identification and discrepancy diagnosis.</description>
  <maintainer email="trms-developers@example.com">trms developers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>trms_interfaces</exec_depend>
  <exec_depend>trms_sim</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-scipy</exec_depend>
  <exec_depend>trms_control</exec_depend>
  <exec_depend>rosgraph_msgs</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <!-- rosbags (pip), used to write and read rosbag2 bags -->
  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
