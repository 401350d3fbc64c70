# State estimator pod (paper Sec. II-B.1): delay estimate from the command loop-back (eq. 5) and
# the UAV / obstacle states predicted tau ahead of the latest odometry (eqs. 6-15, corrected).
# The UAV model is read from the shared relative parameter "uav_model" (config/model.yaml), the
# input bounds (when a command is saturated, for the disturbance observer) from "nmpc".
state_estimator:
  compensation: true       # false: the paper's "without estimator" (latest odometry, tau = 0)
  predictor: rollout       # rollout (model integrated through the commands in flight) | paper | none
  paper_position_velocity: old  # paper predictor, eq. 11: old (the paper's) | new | mean
  rollout_max_step: 0.02   # RK4 step of the rollout [s] (position error ~1e-8 m over 150 ms)
  obstacle_model: kalman   # kalman (the ballistic filter below) | ballistic (exact free fall) | euler (the paper's
                           # eq. 15): the last two from the ball's latest odometry (p and its twist v)
  obstacle_max_age: 0.5    # a ball without odometry this long [s] ends its track
  obstacle_keepalive: 0.1  # with no track, obstacles/predicted_state goes out when that became so and this often [s];
                           # while any track lives, with every UAV prediction (mpc: obstacle_max_age 0.25 s)
  obstacles:               # one ballistic Kalman filter per ball, on its positions (obstacle_tracker.py)
    max_tracks: 6          # balls tracked at once; a sample of one more is dropped (counted)
    measurement_noise: 0.0005  # std of a measured position coordinate [m] (the sim's mocap: 0.0003)
    stamp_noise: 0.0005    # std of a stamp against its capture time [s] (x speed = position noise): a bridge stamps at
                           # receipt (~0.5 ms; the sim's transform/pose output); 0 would let an 8 m/s ball's 4 mm slip
                           # through as an 8 cm active error (README "Obstacles: the ballistic filter")
    acceleration_noise: 0.1    # white acceleration the model misses (drag, spin) [m/s^2/sqrt(s)]
    initial_velocity_sigma: 10.0  # std of v on a track's first sample [m/s] (a mocap bridge gives none)
    activation_sigma: 0.02 # active only while the predicted position's sigma (largest axis) is below this [m]
                           # (with stamp_noise 0.0005: 1 cm waits too long at 150 ms, README "Obstacles")
    gate: 5.0              # a sample this many sigmas off the filter's prediction (sqrt NIS, 3 dof) is gated
    gate_resync: 3         # ... this many in a row: a bounce (below) ends the track, else it restarts from them
    bounce_speed: 1.0      # a velocity component reversed by more than this is a bounce [m/s]
    floor: 0.0             # floor height [m]; a ball centre below floor + radius ends its track
    radius: 0.05           # ball radius [m] (the sim's)
    volume_min: [-10.0, -10.0, -1.0]  # tracking volume [m]: a ball measured outside ends its track, one
    volume_max: [10.0, 10.0, 10.0]    # ... predicted outside (or at the floor) is published inactive
    drag: 0.0              # quadratic drag k, a = g - k |v| v [1/m] (EKF); 0: free fall (paper eq. 13)
    drag_max_step: 0.01    # with drag: the prediction's integration step [s]
  max_tau: 0.5             # predictions are clamped to this horizon [s] (counted)
  history_size: 256        # commands remembered for the rollout (~8.5 s at 30 Hz)
  clock_window: 10.0       # onboard clock offset from the loop-backs of the last this long [s] (clock_offset.py)
  clock_rtt_margin: 0.01   # ... those whose round trip is within this of the window's fastest [s]
  limits:                  # what an odometry may say; anything else is refused and counted (odometry.py)
    volume_min: [-10.0, -10.0, -1.0]  # flight volume, lower corner [m, world]
    volume_max: [10.0, 10.0, 10.0]    # ... upper corner [m]; a prediction leaving it is published inactive
    max_speed: 20.0        # odometry faster than this is refused [m/s]
    future_tolerance: 0.05 # stamp - clock_offset later than its own arrival by more: refused as future [s]
    jump_tolerance: 0.1    # stamp ahead of the recent ones by more than the arrival gap + this: future [s]
    jump_window: 10.0      # "the recent ones": the odometry accepted in the last this long [s]
    resync_after: 0.2      # every sample refused (time) this long: the newest becomes the baseline [s]
    late_tolerance: 0.3    # lag (arrival - stamp) above the recent smallest by more: late (a released queue) [s]
    late_resync_after: 1.0 # every sample late this long: a lasting change of the lag, the newest is the baseline [s]
  delay:
    method: cumulative     # cumulative (eq. 5 exactly) | ewma | window
    prior: 0.0             # tau_hat before the first loop-back [s] (eq. 5: tau(0) = 0)
    max_delay: 1.0         # samples above this [s] are rejected (e.g. after a link outage)
    outlier_k: 6.0         # reject samples this many robust sigmas off the recent median (0: off)
    outlier_history: 50    # samples in that median / MAD
    outlier_min_samples: 10  # no outlier gate before this many samples
    outlier_floor: 0.01    # smallest robust sigma [s]
    ewma_weight: 0.05      # method ewma: weight of the newest sample
    window: 60             # method window: samples averaged (2 s at 30 Hz)
    change_detection: true # restart the estimate on a lasting change of the link (false: eq. 5 exactly)
    change_samples: 6      # ... when this many samples in a row (outliers included) lie on one side of tau_hat
    change_k: 4.0          # ... by more than this many robust sigmas (1.4826 MAD of the outlier history)
    change_floor: 0.02     # ... and by more than this [s]
  disturbance:             # observer of the acceleration bias d the nominal model misses (disturbance_observer.py)
    enabled: true          # false: d = 0 everywhere (the paper's model)
    bound: [2.0, 2.0, 3.0] # |d_x|, |d_y|, |d_z| at most [m/s^2] (3 = thrust 30 % off the model's)
    disturbance_noise: 1.0 # random walk of d [m/s^2/sqrt(s)]: a step is 63 % learnt in 0.5 s, 90 % in 1.1 s
    acceleration_noise: 0.5  # unmodelled acceleration [m/s^2/sqrt(s)] (attitude response, motor lag)
    position_noise: 0.001  # odometry position noise [m]
    velocity_noise: 0.0    # odometry velocity noise [m/s]; 0: not used (a mocap velocity lags)
    initial_std: 1.0       # std of d after a reset [m/s^2]
    initial_velocity_std: 0.1  # std of v when started from a position [m/s]
    max_gap: 0.1           # odometry farther apart re-initialises p, v; d is kept [s]
    gate: 8.0              # innovations beyond this many sigmas are dropped (0: off)
    gate_resync: 5         # ... this many in a row re-initialise p, v
    ground_height: 0.03    # below this the floor holds the drone: d held at 0 (take-off starts at 0) [m]
    input_timeout: 0.2     # no loop-back for this long: the drone is not flying our commands, d frozen [s]
    saturation_margin: 0.01  # a command this close to a bound [N or rad] is saturated: d frozen
    thrust_time_constant: 0.1  # the rotors' lag the observer assumes [s]: on the slow side on purpose (0: none)
  log_period: 10.0         # counters to the log every this many seconds (0: never)
  diagnostics_period: 1.0  # diagnostic_msgs/DiagnosticArray on "diagnostics" [s] (0: never)
