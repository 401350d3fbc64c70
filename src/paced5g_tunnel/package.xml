<?xml version="1.0"?>
<package format="2">
  <name>paced5g_tunnel</name>
  <version>0.1.0</version>
  <description>PACED-5G secure UDP tunnel joining the edge and onboard ROS graphs (authenticated encryption, anti-replay, fragmentation).</description>
  <maintainer email="paced5g@example.org">PACED-5G developers</maintainer>
  <license>BSD-3-Clause</license>

  <buildtool_depend>catkin</buildtool_depend>
  <buildtool_depend>python3-setuptools</buildtool_depend>
  <depend>paced5g_msgs</depend>
  <exec_depend>rospy</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>nav_msgs</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>python3-cryptography</exec_depend>
  <test_depend>rostest</test_depend>
  <test_depend>python3-pytest</test_depend>
</package>
