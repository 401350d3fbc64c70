# One reference state of the horizon (world frame, ENU).
geometry_msgs/Point position       # [m]
geometry_msgs/Vector3 velocity     # [m/s]
geometry_msgs/Vector3 acceleration # [m/s^2] (feed-forward; 0 where unknown)
