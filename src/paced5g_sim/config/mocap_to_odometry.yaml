# Motion capture to odometry (nodes/mocap_to_odometry, paced5g_sim/mocap_odometry.py), onboard graph.
# Keyed by node name: one instance per tracked object, started by launch/mocap_to_odometry.launch
# (onboard.launch mocap:=transform | pose). Every key: MocapOdometryParams; README "Motion capture".
mocap_uav: &uav
  body: uav                 # uav: child_frame_id uav on uav/odometry; ball: obstacle_<index> on obstacle/odometry
  index: 0                  # ball only
  input_type: transform     # transform (vicon_bridge TransformStamped) | pose (PoseStamped bridges)
  input_topic: ""           # "": vicon/<child>/<child> (transform) or mocap/<child>/pose (pose)
  position_noise: 0.0003    # std of a measured coordinate [m] (Vicon: sub-millimetre)
  stamp_noise: 0.0005       # std of a stamp against the capture time [s] (bridge stamps: receipt - latency)
  acceleration_noise: 0.3   # white acceleration of the constant-velocity model [m/s^2/sqrt(s)]: velocity
                            # noise vs lag (README "Motion capture": 0.3 is the finite difference's lag at half its noise)
  gravity: 9.81             # ball: known input -gravity on z [m/s^2]
  init_velocity_sigma: 2.0  # velocity std at (re-)initialisation [m/s]
  max_velocity_sigma: 0.1   # velocity std above this: unknown, the pose is not published [m/s]
  max_gap: 0.25             # no accepted pose for this long: re-initialise [s] (failsafe odom_timeout 0.2 s)
  ball_timeout: 0.3         # ball: not seen for this long -> published inactive [s]
  inactive_rate: 20.0       # ball: inactive odometry rate [Hz] (estimator obstacle_max_age 0.5 s)
  future_tolerance: 0.05    # a stamp later than its arrival by more is refused [s]
  gate: 36.0                # normalised innovation squared (3 axes) above this: outlier, not used
  max_outliers: 5           # this many outliers in a row: the body moved, re-initialise
  orientation_noise: 0.001  # std of the measured attitude [rad], into the pose covariance
  diagnostics_period: 1.0   # counters on `diagnostics` [s]
mocap_obstacle_0: &ball
  <<: *uav
  body: ball
  index: 0
  acceleration_noise: 0.2   # a ball in flight: gravity is the input, drag and spin the rest
  init_velocity_sigma: 10.0 # a thrown ball is fast
mocap_obstacle_1:
  <<: *ball
  index: 1
mocap_obstacle_2:
  <<: *ball
  index: 2
