# MPC pod (paper Sec. III): every nmpc.Ts (config/nmpc.yaml) takes a stamp, aligns the reference
# with the predicted state, calls optimizer/solve, publishes cmd_stamped and mpc/diagnostics.
# See mpc_core.py; typed: paced5g_control.params.MpcConfig.
mpc:
  wait_for_state: 0.012   # [s] a step waits up to this for the next prediction (100 Hz odometry), so it
                          # solves from a fresh one; steps stay on the 1/Ts grid (0: plain timer)
  time_budget: 0.025      # optimizer call timeout [s]: later, the fallback command is sent
  state_max_age: 0.25     # no new prediction for this long: the state is stale -> fallback [s]
  reference_max_age: 1.0  # older reference: counted as stale, its end is held [s]
  obstacle_max_age: 0.25  # older obstacle prediction: treated as no obstacle [s]
  obstacle_k_sigma: 2.0   # sphere margin r_extra = k_sigma (sigma_p + sigma_v t_c), t_c the time of the
                          # closest approach to the drone's predicted path (README "K obstacles")
  obstacle_margin_max: 0.1  # r_extra cap [m] (= r_d: a prediction that unsure should not be active)
  uplink_delay: -1.0      # d_up for the alignment [s]; < 0: auto (clock offset when synced, else measured
                          # when the clocks agree)
  max_clock_offset: 0.5   # auto d_up is trusted up to this (synced: clamped to [0, this]) [s]
  max_extrapolation: 0.5  # reference extrapolated this far beyond its ends [s]
  blind_after: 0.5        # a fallback from a solved plan older than this is health BLIND (not flown
                          # onboard: the link failsafe takes over) [s]
  yaw_setpoint: 0.0       # yaw held [rad, ENU, counter-clockwise]: the model has none (yaw_hold.py)
  yaw_gain: 1.5           # yaw hold: commanded yaw rate per rad of yaw error [1/s] (0: no hold)
  yaw_rate_max: 3.490659  # yaw hold's rate clamp [rad/s] (200 deg/s, the crazyflie_ros driver's range)
  reference_future_tolerance: 0.5  # a reference whose points[0] is due this far after its arrival: refused [s]
  state_future_tolerance: 0.1      # a prediction made this far after its arrival (same edge clock): refused [s]
  resync_after: 0.2       # an input stream refused for its times this long: its newest valid one is the
                          # new baseline (reference_resync, state_resync, obstacle_resync) [s]
  abandon_after: 0.5      # an optimizer call outstanding this long is abandoned (optimizer_abandoned) and
                          # the connection re-made, so a dead optimizer cannot hold the mpc busy [s]
  service: optimizer/solve
  service_wait: 60.0      # wait for the optimizer at start-up [s] (first compile: ~1 min)
