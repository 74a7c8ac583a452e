<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>s2l_tasks</name>
  <version>0.1.0</version>
  <description>shake2learn tasks: the grasp-shake-regrasp sequencer, motion primitives, MCAP recording and replay, the live demo, and what needs both the rig and the readout: the paper's experiments (s2l-paper) and the simulated rig's calibration against them (s2l-sim).</description>
  <maintainer email="s2l@example.com">shake2learn developers</maintainer>
  <license>Apache-2.0</license>

  <!-- exactly what the package imports (tests/foundation/test_package_xml.py) -->
  <exec_depend>s2l_msgs</exec_depend>
  <exec_depend>s2l_common</exec_depend>
  <exec_depend>s2l_drivers</exec_depend>
  <exec_depend>s2l_inference</exec_depend>
  <exec_depend>rclpy</exec_depend>
  <exec_depend>builtin_interfaces</exec_depend>
  <exec_depend>std_srvs</exec_depend>
  <exec_depend>action_msgs</exec_depend>
  <exec_depend>trajectory_msgs</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>rosgraph_msgs</exec_depend>
  <exec_depend>ament_index_python</exec_depend>
  <!-- the recorder and the player import every topic's message class by its type name -->
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>action_msgs</exec_depend>
  <!-- the launch file (ros2 launch; s2l-graph needs neither) -->
  <exec_depend>launch</exec_depend>
  <exec_depend>launch_ros</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-scipy</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>
  <exec_depend>python3-tqdm</exec_depend>
  <!-- from PyPI (pip keys, defined in tools/rosdep.yaml) -->
  <exec_depend>python3-mcap-pip</exec_depend>
  <!-- s2l-bag export's Parquet table -->
  <exec_depend>python3-pyarrow-pip</exec_depend>
  <!-- s2l_viz: the Foxglove WebSocket server and layouts -->
  <exec_depend>python3-foxglove-sdk-pip</exec_depend>

  <test_depend>python3-pytest</test_depend>
  <!-- the Foxglove WebSocket client of the live-view test -->
  <test_depend>python3-websockets</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
