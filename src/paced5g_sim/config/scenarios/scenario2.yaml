# Paper scenario 2: the ball is thrown at the drone twice while it flies the circle.
# Timed for the default mission: take-off and ~3 s hold at (0, 1, 0.8), then the fast circle
# (r = 1 m, 0.5 m/s, clockwise seen from above, 12.6 s a lap). Scenario t = 0 is the first
# thrust reaching the motors. Each throw aims at where the UAV will be 0.8 s after launch if
# it kept its velocity, so it threatens the drone whatever the exact timing; the throwers
# stand outside the circle near where the drone is expected at t = 8 s and t = 13 s.
# At t = 15 s two balls leave together from nearly opposite sides (issue 17: a pair, ball 0 and
# ball 1, odometry obstacle_0 / obstacle_1), the second aimed at where the drone will be with its
# acceleration (it follows the circle's bend), so the drone must dodge across both paths.
name: scenario2
description: two throws at the UAV on the fast circle (t = 8 s and t = 13 s), aimed 0.8 s ahead, then a pair at t = 15 s.
floor_z: 0.0
time_origin: first_thrust
uav:
  start: [0.0, 1.0, 0.0]
  yaw: 0.0
obstacle:
  radius: 0.1
  throws:
    - t: 8.0
      start: [1.2, -2.6, 1.0]
      aim: {target: uav, lead_time: 0.8}
    - t: 13.0
      start: [-2.6, 1.6, 1.0]
      aim: {target: uav, lead_time: 0.8}
    - t: 15.0
      start: [-2.6, -1.0, 1.0]
      aim: {target: uav, lead_time: 0.8}
    - t: 15.0
      ball: 1
      start: [0.6, 2.8, 1.3]
      aim: {target: uav, lead_time: 0.75, predict: acceleration}
