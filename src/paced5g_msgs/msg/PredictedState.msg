# A state predicted tau ahead of the latest odometry (paper eqs. 6-13), for the UAV or an obstacle.
#
# It estimates the true state at time  measurement_stamp + tau  on the SOURCE's clock (the
# odometry's own stamp, e.g. the drone PC's or the simulator's): that is how an evaluation
# compares it with ground truth without assuming synchronised clocks.
# header.stamp: edge time the prediction was made. header.frame_id: "world" (ENU, Z up).
Header header
time measurement_stamp     # header.stamp of the odometry used (the source's clock, as received)
time measurement_received  # edge time that odometry arrived
float64 tau                # horizon from the measurement to the predicted state [s] (0: compensation off)
geometry_msgs/Point position   # [m]
geometry_msgs/Vector3 velocity # [m/s]
float64 roll               # [rad] (UAV only; 0 for an obstacle)
float64 pitch              # [rad] (UAV only; 0 for an obstacle)
# roll, pitch: the tilt as the model's ZYX angles at yaw 0 (the world-frame tilt: the MPC's model has no yaw)
float64 yaw                # measured yaw [rad, ENU, counter-clockwise] of the odometry used (UAV only; 0 for an obstacle)
bool active                # false: no valid state (no odometry yet, or obstacle gone)
string predictor           # "none", "paper" or "rollout"
uint64 last_cmd_seq        # seq of the newest command included in the prediction (0: none)
# UAV only (zero / "off" for an obstacle): the disturbance observer's acceleration bias d, what the
# nominal model misses (mass, thrust per PWM, wind), world frame; the prediction above includes it
geometry_msgs/Vector3 disturbance  # d [m/s^2]
string disturbance_state   # "off" (disabled), "init", "active", "frozen" (input unknown or saturated), "ground"
# The onboard clock's offset from the edge's, estimated from the loop-backs (docs/interfaces.md,
# "Clocks"): onboard time = edge time + clock_offset. measurement_stamp - clock_offset is the
# measurement's edge time. clock_synced false: no estimate yet (clock_offset 0).
float64 clock_offset       # [s]
float64 clock_offset_error # half-width of the interval the offset is known to lie in [s]
bool clock_synced
