<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>s2l_common</name>
  <version>0.1.0</version>
  <description>shake2learn's shared layer above the interfaces: the name contract (topics with types, QoS and frames; services; actions), the typed parameter schema, the node entry point, diagnostics and sample blocks.</description>
  <maintainer email="s2l@example.com">shake2learn developers</maintainer>
  <license>Apache-2.0</license>

  <!-- exactly what the package imports (tests/foundation/test_package_xml.py) -->
  <exec_depend>s2l_msgs</exec_depend>
  <exec_depend>rclpy</exec_depend>
  <exec_depend>rcl_interfaces</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>ament_index_python</exec_depend>
  <!-- the message packages whose types the topic table names -->
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>trajectory_msgs</exec_depend>
  <exec_depend>rosgraph_msgs</exec_depend>
  <exec_depend>action_msgs</exec_depend>
  <exec_depend>python3-numpy</exec_depend>

  <exec_depend>python3-mcap-pip</exec_depend>
  <exec_depend>python3-rosbags-pip</exec_depend>
  <exec_depend>python3-ruamel.yaml</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
