<?xml version="1.0"?>
<package format="2">
  <name>paced5g_sim</name>
  <version>0.1.0</version>
  <description>PACED-5G hardware-free testing: a Crazyflie 2.0 simulator with motion capture and a thrown obstacle, and a user-space 5G link emulator.</description>
  <maintainer email="paced5g@example.org">PACED-5G developers</maintainer>
  <license>BSD-3-Clause</license>

  <buildtool_depend>catkin</buildtool_depend>
  <buildtool_depend>python3-setuptools</buildtool_depend>
  <depend>paced5g_msgs</depend>
  <exec_depend>rospy</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>nav_msgs</exec_depend>
  <exec_depend>rosgraph_msgs</exec_depend>
  <exec_depend>paced5g_tunnel</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>python3-rospkg</exec_depend>
  <exec_depend>roslaunch</exec_depend>
  <!-- The test bench on a workstation, not the drone: the ROS-free closed loop (drives the edge's
       core modules), the mission runner (finds nodes as rosrun does, records bags) and the report
       (reads bags, draws figures). The onboard image skips exactly these keys when it installs
       its run-time dependencies (docker/Dockerfile; tests/deploy/test_dockerfile.py checks it). -->
  <exec_depend>paced5g_control</exec_depend>
  <exec_depend>catkin</exec_depend>
  <exec_depend>rosbag</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>
  <test_depend>rostest</test_depend>
  <test_depend>python3-pytest</test_depend>
</package>
