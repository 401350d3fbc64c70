"""Hostile messages for the edge graph (ROS-free): what the fault benchmark's injector publishes.

Each kind starts from a copy of the newest genuine message on its topic (so everything the
fault is not about stays plausible) and changes one thing; ``stamp`` is "now" on the
template's clock (the template's stamp plus the time since it arrived), so a hostile message
is no older than the genuine ones around it. ``nodes/fault_injector`` publishes them.

=================== ============== ===== ======= ================================================
kind                topic          count period  what is wrong
=================== ============== ===== ======= ================================================
future_odometry     uav/odometry   1     -       stamped FUTURE (100 s) ahead
far_odometry        uav/odometry   40    0.01 s  at FAR (1e6 m) on every axis, velocity 1e6 m/s
nan_odometry        uav/odometry   10    0.01 s  position and velocity NaN
future_reference    reference      1     -       stamped 100 s ahead, every point 100 m away
malformed_reference reference      5     0.1 s   3 points; a NaN point; dt 0; dt < 0; no points
=================== ============== ===== ======= ================================================
"""
import collections
import copy
import math

FUTURE = 100.0             # [s] "in the future"
FAR = 1e6                  # [m] "absurdly far"
AWAY = (100.0, 100.0, 10.0)  # [m] a future reference's shift

Hostile = collections.namedtuple("Hostile", "topic type count period doc")

HOSTILE = collections.OrderedDict([
    ("future_odometry", Hostile("uav/odometry", "nav_msgs/Odometry", 1, 0.0,
                                "one odometry stamped %g s in the future" % FUTURE)),
    ("far_odometry", Hostile("uav/odometry", "nav_msgs/Odometry", 40, 0.01, "40 odometry at %g m" % FAR)),
    ("nan_odometry", Hostile("uav/odometry", "nav_msgs/Odometry", 10, 0.01, "10 odometry with NaN position")),
    ("future_reference", Hostile("reference", "paced5g_msgs/ReferenceHorizon", 1, 0.0,
                                 "one reference stamped %g s in the future, %g m away" % (FUTURE, AWAY[0]))),
    ("malformed_reference", Hostile("reference", "paced5g_msgs/ReferenceHorizon", 5, 0.1,
                                    "references with 3 points, a NaN point, dt 0, dt < 0, no points")),
])


def set_stamp(header, t):
    """header.stamp = ``t`` [s] (a genpy Time is changed in place: no rospy needed)."""
    secs = int(math.floor(t))
    header.stamp.secs, header.stamp.nsecs = secs, min(int(round((t - secs) * 1e9)), 999999999)


def stamp_of(header):
    return header.stamp.secs + 1e-9 * header.stamp.nsecs


def _xyz(v, x, y, z):
    v.x, v.y, v.z = x, y, z


def hostile(kind, template, i, stamp):
    """Message ``i`` (0 .. count-1) of ``kind``: a changed deep copy of the genuine ``template``."""
    if kind not in HOSTILE:
        raise ValueError("unknown hostile message kind %r (%s)" % (kind, ", ".join(HOSTILE)))
    msg = copy.deepcopy(template)
    set_stamp(msg.header, stamp)
    if kind == "future_odometry":
        set_stamp(msg.header, stamp + FUTURE)
    elif kind == "far_odometry":
        _xyz(msg.pose.pose.position, FAR, FAR, FAR)
        _xyz(msg.twist.twist.linear, FAR, FAR, FAR)
    elif kind == "nan_odometry":
        _xyz(msg.pose.pose.position, math.nan, math.nan, math.nan)
        _xyz(msg.twist.twist.linear, math.nan, math.nan, math.nan)
    elif kind == "future_reference":
        set_stamp(msg.header, stamp + FUTURE)
        for pt in msg.points:
            p = pt.position
            _xyz(p, p.x + AWAY[0], p.y + AWAY[1], p.z + AWAY[2])
    elif kind == "malformed_reference":
        which = i % 5
        if which == 0:
            msg.points = msg.points[:3]
        elif which == 1:
            msg.points[len(msg.points) // 2].position.x = math.nan
        elif which == 2:
            msg.dt = 0.0
        elif which == 3:
            msg.dt = -abs(msg.dt)
        else:
            msg.points = []
    return msg
