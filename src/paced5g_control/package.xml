<?xml version="1.0"?>
<package format="2">
  <name>paced5g_control</name>
  <version>0.1.0</version>
  <description>PACED-5G edge control: delay estimator, state predictor, NMPC, optimizer and trajectory generator (ROS-free core plus rospy nodes).</description>
  <maintainer email="paced5g@example.org">PACED-5G developers</maintainer>
  <license>BSD-3-Clause</license>

  <buildtool_depend>catkin</buildtool_depend>
  <buildtool_depend>python3-setuptools</buildtool_depend>
  <depend>paced5g_msgs</depend>
  <exec_depend>rospy</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>nav_msgs</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>visualization_msgs</exec_depend>
  <exec_depend>tf2_msgs</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>python3-rospkg</exec_depend>
  <!-- edge.launch starts the edge tunnel endpoint beside the control nodes: a launch-time
       dependency only (paced5g_control never imports paced5g_tunnel, tests/test_structure.py) -->
  <exec_depend>paced5g_tunnel</exec_depend>
  <!-- casadi comes from PyPI (requirements.txt): it has no rosdep key on Debian 12 -->
  <test_depend>rostest</test_depend>
  <test_depend>python3-pytest</test_depend>
</package>
