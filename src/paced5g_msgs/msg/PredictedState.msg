# A state predicted tau ahead of the latest odometry (paper eqs. 6-13), for the UAV or an obstacle.
#
# header.stamp: edge time at which this state is expected to hold, i.e. the arrival time of
#   the odometry it came from plus tau (the moment a command sent now takes effect).
# header.frame_id: "world" (ENU, Z up).
Header header
time measurement_stamp     # header.stamp of the odometry used (the source's clock, as received)
time measurement_received  # edge time that odometry arrived
float64 tau                # prediction horizon actually used [s] (0 when compensation is off)
geometry_msgs/Point position   # [m]
geometry_msgs/Vector3 velocity # [m/s]
float64 roll               # [rad] (UAV only; 0 for an obstacle)
float64 pitch              # [rad] (UAV only; 0 for an obstacle)
bool active                # false: no valid state (no odometry yet, or obstacle gone)
string predictor           # "none", "paper" or "rollout"
uint64 last_cmd_seq        # seq of the newest command included in the prediction (0: none)
