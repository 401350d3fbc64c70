# Trajectory generator (edge pod; typed: paced5g_control.params.TrajectoryConfig). It publishes
# every nmpc.Ts (config/nmpc.yaml) N + 1 + extra_points points, nmpc.Ts apart.
trajectory_generator:
  extra_points: 15    # beyond the horizon, so the MPC can align a delayed state without extrapolating
  shape: fast_circle  # circle (paper: w = 0.05 rad/s), fast_circle, hover, figure_eight, waypoints
  hold: 0.0           # hold the first point this long before the shape starts (take-off) [s]
  start_on: cmd_stamped  # the shape's clock starts at the first message on this topic ("" = at node start)
  radius: 1.0         # [m] (figure_eight: half the width of the eight)
  speed: 0.5          # fast_circle tangential speed; figure_eight: r w (its speed is 0.66x..1.41x this) [m/s]
  center: [0.0, 0.0]  # [m]
  z: 0.8              # [m]
  position: [0.0, 1.0, 0.8]  # hover point [m]
  # waypoints: rows [t s, x m, y m, z m], or file: a CSV with rows t,x,y,z (header allowed)
  waypoints: [[0.0, 0.0, 1.0, 0.8], [4.0, 1.0, 0.0, 0.8], [8.0, 0.0, -1.0, 0.8], [12.0, -1.0, 0.0, 0.8], [16.0, 0.0, 1.0, 0.8]]
  file: ""
  loop: false         # waypoints: repeat from the first one after the last
  # pause and rejoin (paced5g_control.reference_clock): only flown commands are looped back, so no
  # cmd_old for pause_after means the drone's failsafe (or a link loss) has it: the shape pauses there
  pause: true         # false: the shape never pauses (the generator as before: no rejoin, no restart check)
  pause_after: 0.3    # no cmd_old for this long pauses the shape at the last loop-back [s]
  rejoin_speed: 0.3   # back from the drone's position to the frozen point along a line, at most [m/s]
  rejoin_accel: 0.5   # ... accelerating at most [m/s^2]
  ramp_time: 2.0      # then the shape's time rate rises smoothly from 0 to 1 over [s]
  start_radius: 0.1   # at the start a drone this close to the first point horizontally (and not above it)
                      # takes off as ever; farther, it is flying (a restarted generator): rejoin the first point [m]
  odometry_max_age: 0.5  # uav/odometry older than this is no drone position [s]
  odometry_wait: 3.0  # before the first uav/odometry publish nothing for up to this long (a respawn mid-flight) [s]
  # which uav/odometry is sane (volume, speed, stamps): state_estimator.limits in estimator.yaml
