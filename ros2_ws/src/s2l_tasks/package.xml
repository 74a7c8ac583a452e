<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>s2l_tasks</name>
  <version>0.1.0</version>
  <description>shake2learn tasks: the grasp-shake-regrasp sequencer, motion primitives, MCAP recording and replay, and the live demo.</description>
  <maintainer email="s2l@example.com">shake2learn developers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>s2l_msgs</exec_depend>
  <exec_depend>s2l_common</exec_depend>
  <exec_depend>s2l_drivers</exec_depend>
  <exec_depend>s2l_inference</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>trajectory_msgs</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>rosgraph_msgs</exec_depend>
  <exec_depend>python3-yaml</exec_depend>

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
