#!/usr/bin/env python3
"""rostest node: the trajectory generator pauses without loop-backs and rejoins from the drone.

It plays the rest of the loop over real topics: ``uav/odometry`` at 50 Hz (the drone where the
reference is, then 0.6 m below the frozen point during the outage, as the failsafe leaves it),
one ``cmd_stamped`` (the shape starts), ``cmd_old`` at 30 Hz with a 1 s gap. Checks: the
reference comes to rest within pause_after + two periods of the gap, near where it was when
the gap began; the first horizon after the gap starts at the drone; no reference point moves
faster than max(rejoin_speed, the shape's speed); the shape is back at full speed after the
rejoin and the ramp; the node's ``diagnostics`` count one pause and one rejoin.
"""
import threading
import unittest

import numpy as np
import rospy
import rostest
from diagnostic_msgs.msg import DiagnosticArray
from nav_msgs.msg import Odometry

from paced5g_control.params import TrajectoryConfig
from paced5g_control.reference_clock import RejoinProfile
from paced5g_control.trajectory import make_shape
from paced5g_msgs.msg import ControlStamped, ReferenceHorizon
from paced5g_msgs.ros_diagnostics import TOPIC as DIAGNOSTICS
from paced5g_msgs.ros_diagnostics import status_values

FLY, GAP, BELOW = 2.0, 1.0, 0.6   # [s] of loop-backs before the gap, the gap [s], drone drop [m]
TIMEOUT = 30.0


class TrajectoryPauseTest(unittest.TestCase):
    def setUp(self):
        self.cfg = TrajectoryConfig.from_dict(rospy.get_param("trajectory_generator"))
        self.first_point = make_shape(self.cfg)(0.0)[0]
        self.cond = threading.Condition()
        self.refs, self.status = [], []
        self.drone, self.loopbacks = None, False
        rospy.Subscriber("reference", ReferenceHorizon, self.on_ref, queue_size=100)
        rospy.Subscriber(DIAGNOSTICS, DiagnosticArray, self.on_status, queue_size=10)
        self.pub_odom = rospy.Publisher("uav/odometry", Odometry, queue_size=10)
        self.pub_cmd = rospy.Publisher("cmd_stamped", ControlStamped, queue_size=1, latch=True)
        self.pub_old = rospy.Publisher("cmd_old", ControlStamped, queue_size=10)
        rospy.Timer(rospy.Duration(0.02), self.send_odometry)
        rospy.Timer(rospy.Duration(1.0 / 30.0), self.send_loopback)

    def on_ref(self, msg):
        p = np.array([[q.position.x, q.position.y, q.position.z] for q in msg.points])
        v = np.array([[q.velocity.x, q.velocity.y, q.velocity.z] for q in msg.points])
        with self.cond:
            self.refs.append((rospy.get_time(), p, v))
            if self.drone is None or self.loopbacks:     # the drone tracks while the loop flies
                self.drone = p[0].copy()
            self.cond.notify_all()

    def on_status(self, msg):
        with self.cond:
            self.status.extend(status_values(s) for s in msg.status if s.name == "trajectory_generator")
            self.cond.notify_all()

    def send_odometry(self, _event):
        with self.cond:
            p = None if self.drone is None else self.drone.copy()
        msg = Odometry()
        msg.header.stamp, msg.header.frame_id, msg.child_frame_id = rospy.Time.now(), "world", "uav"
        msg.pose.pose.orientation.w = 1.0
        if p is None:
            p = self.first_point                 # at the first point before any reference
        msg.pose.pose.position.x, msg.pose.pose.position.y, msg.pose.pose.position.z = p
        self.pub_odom.publish(msg)

    def send_loopback(self, _event):
        with self.cond:
            on = self.loopbacks
        if on:
            self.pub_old.publish(ControlStamped())

    def wait(self, pred, what, timeout=TIMEOUT):
        with self.cond:
            self.assertTrue(self.cond.wait_for(pred, timeout=timeout), what)

    def test_pause_and_rejoin(self):
        cfg = self.cfg
        self.wait(lambda: self.refs, "no reference")
        self.pub_cmd.publish(ControlStamped())           # the first command: the shape starts
        with self.cond:
            self.loopbacks = True
        t0 = rospy.get_time()
        self.wait(lambda: self.refs[-1][0] > t0 + FLY, "the shape did not run")
        with self.cond:
            moving = self.refs[-1]
            self.loopbacks = False
        t_gap = moving[0]
        self.assertGreater(np.linalg.norm(moving[2][0]), 0.4, "the shape is not moving before the gap")
        self.wait(lambda: any(not r[2].any() for r in self.refs if r[0] > t_gap), "the reference never came to rest")
        with self.cond:
            t_rest, frozen = next((r[0], r[1][0]) for r in self.refs if r[0] > t_gap and not r[2].any())
            self.drone = frozen - [0.0, 0.0, BELOW]       # the failsafe descends
            drone = self.drone.copy()
        self.assertLess(t_rest - t_gap, cfg.pause_after + 2.0 / 30.0 + 0.05)
        self.assertLess(np.linalg.norm(frozen - moving[1][0]), 0.1)   # at the last loop-back, not 0.15 m on
        self.wait(lambda: self.refs[-1][0] > t_gap + GAP, "no reference during the gap")
        with self.cond:
            self.assertTrue(all(not r[2].any() for r in self.refs if r[0] >= t_rest), "it moved while paused")
            t_back = rospy.get_time()
            self.loopbacks = True
        line = RejoinProfile(frozen - [0, 0, BELOW], frozen, cfg.rejoin_speed, cfg.rejoin_accel)
        t_full = t_back + line.duration + cfg.ramp_time
        self.wait(lambda: self.refs[-1][0] > t_full + 1.0, "no reference after the rejoin")
        with self.cond:
            after = [r for r in self.refs if r[0] > t_back]
            refs = list(self.refs)
        moved = next(r for r in after if r[2].any())
        self.assertLess(np.linalg.norm(moved[1][0] - drone), 0.02, "the rejoin did not start at the drone")
        speed = max(float(np.linalg.norm(v, axis=1).max()) for _, _, v in refs)
        self.assertLessEqual(speed, max(cfg.rejoin_speed, cfg.speed) + 1e-6)
        self.assertAlmostEqual(float(np.linalg.norm(refs[-1][2][0])), cfg.speed, places=6)
        self.wait(lambda: self.status and self.status[-1]["rejoins"] >= 1, "no diagnostics with the rejoin",
                  timeout=5.0)
        with self.cond:
            last = self.status[-1]
        self.assertEqual((last["pauses"], last["rejoins"], last["start_rejoins"]), (1, 1, 0))


if __name__ == "__main__":
    rospy.init_node("check_trajectory")
    rostest.rosrun("paced5g_control", "trajectory_pause", TrajectoryPauseTest)
