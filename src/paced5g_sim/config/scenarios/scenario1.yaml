# Paper scenario 1: circle tracking with and without the estimator, no obstacle.
name: scenario1
description: UAV on the floor at the circle's first point (sin 0, cos 0) = (0, 1); no obstacle.
floor_z: 0.0
time_origin: first_thrust
uav:
  start: [0.0, 1.0, 0.0]
  yaw: 0.0
obstacle:
  throws: []
