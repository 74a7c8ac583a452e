<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>s2l_drivers</name>
  <version>0.1.0</version>
  <description>shake2learn hardware drivers (Maestro servos, NI 9205 gauges, camera marker tracking) and the MuJoCo simulated rig behind the same topics.</description>
  <maintainer email="s2l@example.com">shake2learn developers</maintainer>
  <license>Apache-2.0</license>

  <!-- exactly what the package imports (tests/foundation/test_package_xml.py) -->
  <exec_depend>s2l_msgs</exec_depend>
  <exec_depend>s2l_common</exec_depend>
  <exec_depend>rclpy</exec_depend>
  <exec_depend>builtin_interfaces</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>trajectory_msgs</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>rosgraph_msgs</exec_depend>
  <exec_depend>std_srvs</exec_depend>
  <exec_depend>rcl_interfaces</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-scipy</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>python3-serial</exec_depend>
  <exec_depend>python3-opencv</exec_depend>
  <exec_depend>python3-tqdm</exec_depend>
  <!-- from PyPI (pip keys; python3-nidaqmx-pip is defined in tools/rosdep.yaml) -->
  <exec_depend>python3-mujoco-pip</exec_depend>
  <exec_depend>python3-nidaqmx-pip</exec_depend>

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
