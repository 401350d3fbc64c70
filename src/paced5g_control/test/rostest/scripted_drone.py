#!/usr/bin/env python3
"""rostest helper node: a scripted drone and link closing the loop around the control pods.

The drone is the MPC's own model (paced5g_control.model) integrated at 500 Hz on the edge's
clock, starting at rest at the trajectory's first point. Each ``cmd_stamped`` lands
``~delay_down`` seconds after it is received and comes back on ``cmd_old`` ``~delay_up`` later;
``uav/odometry`` (100 Hz) reaches the edge ``~delay_up`` after it was measured (its stamp is
the measurement time). Every 50th odometry is NaN, the obstacle is published inactive
(``pose.covariance[0] = -1``), and the odometry stops for ``~gap`` seconds at ``~gap_at``
seconds after the first command. The true state goes out on ``sim/ground_truth`` (100 Hz).
"""
import threading

import numpy as np
import rospy
from nav_msgs.msg import Odometry

from paced5g_control.model import integrate
from paced5g_control.params import ModelParams, TrajectoryConfig
from paced5g_control.trajectory import make_shape
from paced5g_msgs.msg import ControlStamped, SimGroundTruth
from paced5g_msgs.rotations import euler_zyx_to_quaternion, rotate_to_body


def odom(stamp, x, child):
    m = Odometry()
    m.header.stamp = rospy.Time.from_sec(stamp)
    m.header.frame_id = "world"
    m.child_frame_id = child
    m.pose.pose.position.x, m.pose.pose.position.y, m.pose.pose.position.z = x[0:3]
    o = m.pose.pose.orientation
    o.x, o.y, o.z, o.w = euler_zyx_to_quaternion(x[6], x[7], 0.0)
    # the twist in child_frame_id (the body frame), as nav_msgs defines it (docs/interfaces.md)
    m.twist.twist.linear.x, m.twist.twist.linear.y, m.twist.twist.linear.z = rotate_to_body(o.x, o.y, o.z, o.w, x[3:6])
    return m


class Drone:
    """The plant and the link, on the edge's clock."""

    def __init__(self, model, start, d_up, d_down, gap_at, gap):
        self.model, self.d_up, self.d_down = model, d_up, d_down
        self.x = np.r_[start, np.zeros(5)]
        self.u = model.hover_input()
        self.lock = threading.Lock()
        self.inbox = []                      # (apply at, command)
        self.outbox = []                     # (publish at, publisher, message)
        self.gap_at, self.gap = gap_at, gap
        self.t_first = None
        self.pub_old = rospy.Publisher("cmd_old", ControlStamped, queue_size=50)
        self.pub_uav = rospy.Publisher("uav/odometry", Odometry, queue_size=50)
        self.pub_ob = rospy.Publisher("obstacle/odometry", Odometry, queue_size=50)
        self.pub_truth = rospy.Publisher("sim/ground_truth", SimGroundTruth, queue_size=50)
        rospy.Subscriber("cmd_stamped", ControlStamped, self.on_command, queue_size=50, tcp_nodelay=True)

    def on_command(self, msg):
        now = rospy.get_time()
        with self.lock:
            if self.t_first is None:
                self.t_first = now
            self.inbox.append((now + self.d_down, msg))

    def run(self):
        rate = rospy.Rate(500)
        t_last = rospy.get_time()
        next_odom, n = t_last, 0
        while not rospy.is_shutdown():
            now = rospy.get_time()
            with self.lock:
                self.x = integrate(self.x, self.u, self.model, now - t_last)
                t_last = now
                while self.inbox and self.inbox[0][0] <= now:
                    _, c = self.inbox.pop(0)
                    self.u = np.array([c.thrust, c.roll, c.pitch])
                    self.outbox.append((now + self.d_up, self.pub_old, c))
                if now >= next_odom:
                    next_odom += 0.01
                    n += 1
                    self._sample(now, n)
                self.outbox.sort(key=lambda e: e[0])
                due = [e for e in self.outbox if e[0] <= now]
                self.outbox = self.outbox[len(due):]
            for _, pub, msg in due:
                pub.publish(msg)
            rate.sleep()

    def _sample(self, now, n):
        truth = SimGroundTruth()
        truth.header.stamp = rospy.Time.from_sec(now)
        truth.position.x, truth.position.y, truth.position.z = self.x[0:3]
        truth.velocity.x, truth.velocity.y, truth.velocity.z = self.x[3:6]
        truth.roll, truth.pitch = self.x[6], self.x[7]
        self.pub_truth.publish(truth)
        if self.t_first is not None and self.gap_at <= now - self.t_first < self.gap_at + self.gap:
            return
        m = odom(now, self.x, "uav")
        if n % 50 == 0:
            m.pose.pose.position.x = float("nan")
        ob = odom(now, np.r_[1.0, 0.0, 0.5, np.zeros(5)], "obstacle")
        ob.pose.covariance[0] = -1.0      # not thrown: inactive
        self.outbox += [(now + self.d_up, self.pub_uav, m), (now + self.d_up, self.pub_ob, ob)]


def main():
    rospy.init_node("scripted_drone")
    model = ModelParams.from_dict(rospy.get_param("uav_model"))
    start = make_shape(TrajectoryConfig.from_dict(rospy.get_param("trajectory_generator")))(0.0)[0]
    drone = Drone(model, start, float(rospy.get_param("~delay_up")), float(rospy.get_param("~delay_down")),
                  float(rospy.get_param("~gap_at")), float(rospy.get_param("~gap")))
    try:
        drone.run()
    except rospy.ROSInterruptException:
        pass


if __name__ == "__main__":
    main()
