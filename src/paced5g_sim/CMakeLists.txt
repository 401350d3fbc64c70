cmake_minimum_required(VERSION 3.0.2)
project(paced5g_sim)

find_package(catkin REQUIRED)
catkin_python_setup()
catkin_package()

# Nodes: thin rospy shells over src/paced5g_sim. Keep this list in step with nodes/.
catkin_install_python(
  PROGRAMS
  nodes/cflib_driver
  nodes/crazyflie_sim
  nodes/fault_injector
  nodes/link_emulator
  nodes/mocap_to_odometry
  DESTINATION ${CATKIN_PACKAGE_BIN_DESTINATION}
)

install(DIRECTORY config launch DESTINATION ${CATKIN_PACKAGE_SHARE_DESTINATION})

if(CATKIN_ENABLE_TESTING)
  find_package(rostest REQUIRED)
  add_rostest(test/rostest/sim_hover.test)
  add_rostest(test/rostest/sim_clock.test)
  # the whole loop over the emulated link (issue 6): scenario 1 both ways, scenario 2
  add_rostest(test/rostest/mission_s1.test)
  add_rostest(test/rostest/mission_s2.test)
  # faults of issue 12, one flight each (bench/bench_faults.py flies the whole table)
  add_rostest(test/rostest/fault_future_odometry.test)
  add_rostest(test/rostest/fault_optimizer_kill.test)
  add_rostest(test/rostest/fault_delay_step.test)
  # the mission through the motion-capture path: bridge poses with jitter and occlusions (issue 14)
  add_rostest(test/rostest/mission_mocap.test)
endif()
