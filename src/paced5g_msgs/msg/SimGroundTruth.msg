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
