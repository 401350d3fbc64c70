cmake_minimum_required(VERSION 3.0.2)
project(paced5g_control)

find_package(catkin REQUIRED)
catkin_python_setup()
catkin_package()

# Nodes: thin rospy shells over src/paced5g_control. Keep this list in step with nodes/.
catkin_install_python(
  PROGRAMS
  nodes/mpc
  nodes/optimizer
  nodes/state_estimator
  nodes/trajectory_generator
  nodes/live_view
  DESTINATION ${CATKIN_PACKAGE_BIN_DESTINATION}
)

install(DIRECTORY config launch rviz DESTINATION ${CATKIN_PACKAGE_SHARE_DESTINATION})

if(CATKIN_ENABLE_TESTING)
  find_package(rostest REQUIRED)
  add_rostest(test/rostest/trajectory_hz.test)
  add_rostest(test/rostest/estimator.test)
  add_rostest(test/rostest/estimator_off.test)
  add_rostest(test/rostest/control.test)
  add_rostest(test/rostest/live_view.test)
endif()
