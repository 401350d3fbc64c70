# Simulator truth at full physics rate. For evaluation only: never fed to the controller.
Header header                    # sim time
geometry_msgs/Point position     # UAV [m]
geometry_msgs/Vector3 velocity   # UAV [m/s]
geometry_msgs/Quaternion orientation
float64 roll                     # [rad] ZYX Euler
float64 pitch                    # [rad]
float64 yaw                      # [rad]
float64[] motor_thrust           # per motor [N]
bool motors_locked               # firmware thrust lock or watchdog cut-off active
bool obstacle_active
geometry_msgs/Point obstacle_position   # [m]
geometry_msgs/Vector3 obstacle_velocity # [m/s]
# Every ball (index i = the simulator's ball i, odometry child_frame_id obstacle_<i>); the single
# obstacle_* fields above are the active ball nearest the UAV (ball 0 when none is active).
bool[] obstacles_active
float64[] obstacles_position            # M x 3 [m], row i = ball i
float64[] obstacles_velocity            # M x 3 [m/s]
