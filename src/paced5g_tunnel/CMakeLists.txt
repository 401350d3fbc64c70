cmake_minimum_required(VERSION 3.0.2)
project(paced5g_tunnel)

find_package(catkin REQUIRED)
catkin_python_setup()
catkin_package()

# Nodes: thin rospy shells over src/paced5g_tunnel. Keep this list in step with nodes/.
catkin_install_python(
  PROGRAMS
  nodes/udp_tunnel
  nodes/tunnel_keygen
  DESTINATION ${CATKIN_PACKAGE_BIN_DESTINATION}
)

install(DIRECTORY config launch DESTINATION ${CATKIN_PACKAGE_SHARE_DESTINATION})

if(CATKIN_ENABLE_TESTING)
  find_package(rostest REQUIRED)
  add_rostest(test/rostest/tunnel.test)
endif()
