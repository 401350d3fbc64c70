# Scenario 1 with the drone set down facing 30 deg counter-clockwise of +x (issue #14): the mpc's
# yaw hold turns it to mpc.yaw_setpoint (0) during the take-off hold, and the onboard conversion
# flies the MPC's world-frame tilts in the drone's heading meanwhile.
name: scenario1_yaw30
description: as scenario1, the UAV's heading 30 deg (0.5235988 rad) at the start.
floor_z: 0.0
time_origin: first_thrust
uav:
  start: [0.0, 1.0, 0.0]
  yaw: 0.5235988
obstacle:
  throws: []
