"""Fill ROS messages from the simulator's plain tuples (needs the message modules, not a master).

Conventions (docs/interfaces.md): frame "world" (ENU), child "uav"/"obstacle_<i>",
twist.linear = the velocity in child_frame_id (the body frame of the pose's orientation, as
nav_msgs defines it: the world velocity rotated by paced5g_msgs.rotations.rotate_to_body), an
inactive obstacle has pose.covariance[0] = -1.
Messages are filled in place so a node can reuse one object per topic (rospy serialises on
publish, so reuse is safe and saves allocations at 100-500 Hz).
"""
from nav_msgs.msg import Odometry

from paced5g_msgs.msg import LinkStats, SimGroundTruth
from paced5g_msgs.rotations import rotate_to_body


def new_odometry(child):
    msg = Odometry()
    msg.header.frame_id = "world"
    msg.child_frame_id = child
    return msg


def fill_odometry(msg, stamp, sample, position_var, orientation_var):
    """sample = (active, position, quaternion (w, x, y, z), world-frame velocity); the twist goes
    out in the body frame of that quaternion."""
    active, p, q, v = sample
    msg.header.stamp = stamp
    pose = msg.pose.pose
    _xyz(pose.position, p)
    o = pose.orientation
    o.w, o.x, o.y, o.z = q
    _xyz(msg.twist.twist.linear, rotate_to_body(o.x, o.y, o.z, o.w, v))
    cov = [0.0] * 36
    if active:
        cov[0] = cov[7] = cov[14] = position_var
        cov[21] = cov[28] = cov[35] = orientation_var
    else:
        cov[0] = -1.0
    msg.pose.covariance = cov
    return msg


def fill_ground_truth(msg, stamp, gt):
    msg.header.stamp = stamp
    _xyz(msg.position, gt["position"])
    _xyz(msg.velocity, gt["velocity"])
    o = msg.orientation
    o.w, o.x, o.y, o.z = gt["orientation"]
    msg.roll, msg.pitch, msg.yaw = gt["roll"], gt["pitch"], gt["yaw"]
    msg.motor_thrust = list(gt["motor_thrust"])
    msg.motors_locked = bool(gt["motors_locked"])
    msg.obstacle_active = bool(gt["obstacle_active"])
    _xyz(msg.obstacle_position, gt["obstacle_position"])
    _xyz(msg.obstacle_velocity, gt["obstacle_velocity"])
    if "obstacles_active" in gt:
        msg.obstacles_active = [bool(a) for a in gt["obstacles_active"]]
        msg.obstacles_position = [float(c) for p in gt["obstacles_position"] for c in p]
        msg.obstacles_velocity = [float(c) for v in gt["obstacles_velocity"] for c in v]
    return msg


def _xyz(m, v):
    m.x, m.y, m.z = v


def new_ground_truth():
    msg = SimGroundTruth()
    msg.header.frame_id = "world"
    return msg


def link_stats_msg(stamp, direction, profile, s):
    """LinkStats from one direction's :meth:`paced5g_sim.link_stats.ChannelStats.as_dict`."""
    msg = LinkStats()
    msg.header.stamp = stamp
    msg.direction, msg.profile = direction, profile
    for k in ("received", "delivered", "dropped_loss", "dropped_outage", "duplicated", "reordered"):
        setattr(msg, k, int(s[k]))
    nan = float("nan")      # no datagram delivered yet
    msg.delay_mean = nan if s["delay_mean"] is None else float(s["delay_mean"])
    msg.delay_std = nan if s["delay_std"] is None else float(s["delay_std"])
    msg.histogram_edges = [float(e) for e in s["histogram_edges"]]
    msg.histogram_counts = [int(c) for c in s["histogram_counts"]]
    return msg
