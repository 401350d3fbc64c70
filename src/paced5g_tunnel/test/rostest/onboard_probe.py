#!/usr/bin/env python3
"""Test helper on the ONBOARD graph (started by check_tunnel.py against the second master).

Publishes uav/odometry and obstacle/odometry at ``~rate`` Hz (a drone hovering at (0, 0, 1) m,
stamped now), and reports every cmd_vel and cmd_stamped it receives as one JSON line on stdout:
the check node reads them, since it lives on the other graph.
"""
import json
import sys
import threading

import rospy
from geometry_msgs.msg import Twist
from nav_msgs.msg import Odometry

from paced5g_msgs.msg import ControlStamped

_out_lock = threading.Lock()


def emit(d):
    with _out_lock:
        sys.stdout.write(json.dumps(d) + "\n")
        sys.stdout.flush()


def main():
    rospy.init_node("onboard_probe")
    rate = float(rospy.get_param("~rate", 100.0))
    rospy.Subscriber("cmd_vel", Twist, lambda m: emit({
        "topic": "cmd_vel", "t": rospy.get_time(), "x": m.linear.x, "y": m.linear.y, "z": m.linear.z,
        "az": m.angular.z}), tcp_nodelay=True)
    rospy.Subscriber("cmd_stamped", ControlStamped, lambda m: emit({
        "topic": "cmd_stamped", "t": rospy.get_time(), "seq": m.seq, "stamp": m.header.stamp.to_nsec()}),
        tcp_nodelay=True)
    pubs = {name: rospy.Publisher(name, Odometry, queue_size=10) for name in ("uav/odometry", "obstacle/odometry")}
    r = rospy.Rate(rate)
    emit({"topic": "ready"})
    n = 0
    while not rospy.is_shutdown():
        n += 1
        if n % 50 == 0:
            emit({"topic": "published", "n": n})    # lets the check compare rates over one window
        for name, pub in pubs.items():
            m = Odometry()
            m.header.stamp = rospy.Time.now()
            m.header.frame_id = "world"
            m.child_frame_id = name.split("/")[0]
            m.pose.pose.position.z = 1.0
            m.pose.pose.orientation.w = 1.0
            pub.publish(m)
        try:
            r.sleep()
        except rospy.ROSInterruptException:
            break


if __name__ == "__main__":
    main()
