<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>s2l_inference</name>
  <version>0.1.0</version>
  <description>shake2learn readout: the paper's dynamic summary and linear readout as a ROS-free core, the inference node and offline training.</description>
  <maintainer email="s2l@example.com">shake2learn developers</maintainer>
  <license>Apache-2.0</license>

  <!-- exactly what the package imports (tests/foundation/test_package_xml.py) -->
  <exec_depend>s2l_msgs</exec_depend>
  <exec_depend>s2l_common</exec_depend>
  <exec_depend>rclpy</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-scipy</exec_depend>
  <exec_depend>python3-sklearn</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>python3-tqdm</exec_depend>
  <!-- from PyPI -->

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
