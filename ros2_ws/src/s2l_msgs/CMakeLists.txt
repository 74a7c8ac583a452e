cmake_minimum_required(VERSION 3.8)
project(s2l_msgs)

find_package(ament_cmake REQUIRED)
find_package(rosidl_default_generators REQUIRED)
find_package(std_msgs REQUIRED)
find_package(geometry_msgs REQUIRED)
find_package(unique_identifier_msgs REQUIRED)

rosidl_generate_interfaces(${PROJECT_NAME}
  "msg/SensorBlock.msg"
  "msg/MarkerFrame.msg"
  "msg/TrialEvent.msg"
  "msg/ComEstimate.msg"
  "msg/TaskState.msg"
  "msg/SimTruth.msg"
  "msg/GoalEvent.msg"
  "srv/LoadReadout.srv"
  "action/Regrasp.action"
  "action/CollectTrials.action"
  DEPENDENCIES std_msgs geometry_msgs unique_identifier_msgs
)

ament_export_dependencies(rosidl_default_runtime)
ament_package()
