<?xml version="1.0"?>
<package format="2">
  <name>paced5g_msgs</name>
  <version>0.1.0</version>
  <description>Stamped messages and the optimizer service of PACED-5G (edge-offloaded, delay-compensated drone control).</description>
  <maintainer email="paced5g@example.org">PACED-5G developers</maintainer>
  <license>BSD-3-Clause</license>

  <buildtool_depend>catkin</buildtool_depend>
  <buildtool_depend>python3-setuptools</buildtool_depend>
  <build_depend>message_generation</build_depend>
  <depend>std_msgs</depend>
  <depend>geometry_msgs</depend>
  <exec_depend>message_runtime</exec_depend>
  <!-- master_watch.start() (called by the nodes; its logic is ROS-free) -->
  <exec_depend>rospy</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <test_depend>python3-pytest</test_depend>
</package>
