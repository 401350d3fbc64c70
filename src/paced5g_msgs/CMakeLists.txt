cmake_minimum_required(VERSION 3.0.2)
project(paced5g_msgs)

find_package(catkin REQUIRED COMPONENTS geometry_msgs message_generation std_msgs)
# src/paced5g_msgs: the plain-Python conventions that ship with the messages (modes, cmd_vel map, ...)
catkin_python_setup()

add_message_files(
  FILES
  ControlStamped.msg
  DelayEstimate.msg
  LinkStats.msg
  MpcDiagnostics.msg
  PredictedObstacle.msg
  PredictedObstacles.msg
  PredictedState.msg
  ReferenceHorizon.msg
  ReferencePoint.msg
  SimGroundTruth.msg
  TopicStats.msg
  TunnelStats.msg
)
add_service_files(FILES SolveMpc.srv)
generate_messages(DEPENDENCIES geometry_msgs std_msgs)

catkin_package(CATKIN_DEPENDS geometry_msgs message_runtime std_msgs)

# config/realtime.yaml: the real-time settings every control-path node reads (paced5g_msgs.realtime)
install(DIRECTORY config DESTINATION ${CATKIN_PACKAGE_SHARE_DESTINATION})
