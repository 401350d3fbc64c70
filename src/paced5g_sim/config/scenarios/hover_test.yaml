# For the hover rostest: the UAV is held at 0.8 m (as by hand) and let go as its motors spin up.
name: hover_test
description: held at (0, 1, 0.8) until the motors spin up; no obstacle.
floor_z: 0.0
time_origin: start
uav:
  start: [0.0, 1.0, 0.8]
  held_until_thrust: true
