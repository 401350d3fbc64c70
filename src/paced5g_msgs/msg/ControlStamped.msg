# Outer-loop command u = [F, phi_d, theta_d] (paper eq. 14), stamped by the MPC on the edge.
#
# header.stamp: edge time taken BEFORE the optimisation (paper Sec. III). It crosses the
#   link down and comes straight back up as cmd_old; edge_now - stamp = tau_new (eq. 5).
#   Only the edge's clock is ever compared with it.
# header.frame_id: "world" (ENU, Z up).
Header header
uint64 seq            # command counter, strictly increasing per MPC run (starts at 1)
float64 thrust        # collective thrust F [N]
float64 roll          # desired roll phi_d [rad]: world-frame tilt (the model's, at yaw 0); the drone turns it
float64 pitch         # desired pitch theta_d [rad]   into its heading (paced5g_msgs.crazyflie_cmd, docs/interfaces.md)
float64 yaw_rate      # desired yaw rate [rad/s, ENU: counter-clockwise positive], the mpc's yaw hold
float64 duration      # how long this command is meant to be applied [s] (the MPC period Ts)

# mode: how the command was produced
uint8 MODE_OPTIMAL=0       # solver result
uint8 MODE_SHIFTED=1       # fallback: previous solution shifted by one stage
uint8 MODE_HOVER=2         # fallback: hover thrust, level attitude
uint8 MODE_UNCOMPENSATED=3 # solver result on un-predicted state (estimator off)
uint8 mode

# health: what the edge knows when it sends this command. The onboard arbiter flies OPTIMAL and
# DEGRADED commands; a BLIND one is treated like silence (not flown, not looped back), so the
# link-loss failsafe takes over (paced5g_tunnel/README.md, "Edge health").
uint8 HEALTH_OPTIMAL=0     # solved this step on a fresh state
uint8 HEALTH_DEGRADED=1    # a fallback from a solved plan at most mpc.blind_after old, on a fresh state
uint8 HEALTH_BLIND=2       # no fresh solved plan behind it (hover fallback, stale state, old plan)
uint8 health

# Loop-back only (cmd_old): the drone's clock when its tunnel received this command, written by the
# onboard tunnel into the last 8 bytes of the looped-back payload (zero in cmd_stamped). With the
# stamp (edge clock, before the solve) and the loop-back's edge arrival it gives one NTP-style
# sample of the onboard clock's offset (docs/interfaces.md, "Clocks"). Keep it the LAST field.
time onboard_stamp
