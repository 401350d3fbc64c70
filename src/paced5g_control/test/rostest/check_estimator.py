#!/usr/bin/env python3
"""rostest node: a scripted drone + link for state_estimator, and the checks on what it publishes.

It publishes ``cmd_stamped`` at 30 Hz (hover commands), loops each one back on ``cmd_old`` after
``~delay`` seconds (edge clock), and publishes ``uav/odometry`` at 100 Hz for a drone flying at a
constant velocity (every 25th odometry is NaN) and ``obstacle/odometry`` for a free-falling
obstacle that turns inactive after ``~obstacle_active_for`` seconds.

Parameters: ~delay [s], ~compensation (what the estimator under test was configured with).
"""
import math
import threading
import unittest

import rospy
import rostest
from diagnostic_msgs.msg import DiagnosticArray
from nav_msgs.msg import Odometry

from paced5g_msgs.msg import ControlStamped, DelayEstimate, PredictedState

V = (0.5, -0.25, 0.0)      # UAV velocity [m/s]
OB_P, OB_V = (1.0, 0.0, 1.0), (-2.0, 0.0, 3.0)
G = 9.81
TIMEOUT = 20.0


class Source:
    """The scripted drone: commands, loop-backs after a fixed delay, odometry."""

    def __init__(self, delay, obstacle_active_for, hover_thrust):
        self.delay = delay
        self.hover_thrust = hover_thrust
        self.obstacle_active_for = obstacle_active_for
        self.pub_cmd = rospy.Publisher("cmd_stamped", ControlStamped, queue_size=50)
        self.pub_old = rospy.Publisher("cmd_old", ControlStamped, queue_size=50)
        self.pub_uav = rospy.Publisher("uav/odometry", Odometry, queue_size=50)
        self.pub_ob = rospy.Publisher("obstacle/odometry", Odometry, queue_size=50)
        self.sent = {}        # odometry stamp (sec) -> (position, velocity) of the valid ones
        self.nan_sent = 0
        self.t0 = None

    def run(self):
        try:
            self._run()
        except rospy.ROSException:  # shut down while publishing or sleeping: the test is over
            pass

    def _run(self):
        rate = rospy.Rate(500)
        pending, seq, n_odom = [], 0, 0
        self.t0 = rospy.get_time()
        next_cmd = next_odom = self.t0
        while not rospy.is_shutdown() and rospy.get_time() - self.t0 < TIMEOUT:
            now = rospy.get_time()
            if now >= next_cmd:
                seq += 1
                c = ControlStamped(seq=seq, thrust=self.hover_thrust, duration=1.0 / 30)
                c.header.stamp = rospy.Time.from_sec(now)
                self.pub_cmd.publish(c)
                pending.append((now + self.delay, c))
                next_cmd += 1.0 / 30
            while pending and pending[0][0] <= now:
                self.pub_old.publish(pending.pop(0)[1])
            if now >= next_odom:
                n_odom += 1
                self._odometry(now, n_odom)
                next_odom += 0.01
            rate.sleep()

    def _odometry(self, now, n):
        t = now - self.t0
        stamp = rospy.Time.from_sec(now - 0.02)  # measured 20 ms before it reaches the edge
        m = _odom(stamp, [0.1 + V[0] * t, 1.0 + V[1] * t, 0.8], V)
        if n % 25 == 0:
            m.pose.pose.position.x = float("nan")
            self.nan_sent += 1
        else:
            self.sent[stamp.to_sec()] = ([m.pose.pose.position.x, m.pose.pose.position.y, 0.8], V)
        self.pub_uav.publish(m)
        tf = t % 0.5  # the obstacle is thrown again every 0.5 s
        ob = _odom(stamp, [OB_P[0] + OB_V[0] * tf, 0.0, OB_P[2] + OB_V[2] * tf - 0.5 * G * tf * tf],
                   [OB_V[0], 0.0, OB_V[2] - G * tf])
        ob.pose.covariance[0] = 0.0 if t < self.obstacle_active_for else -1.0
        self.pub_ob.publish(ob)


def _odom(stamp, p, v):
    m = Odometry()
    m.header.stamp = stamp
    m.header.frame_id = "world"
    m.pose.pose.position.x, m.pose.pose.position.y, m.pose.pose.position.z = p
    m.pose.pose.orientation.w = 1.0
    m.twist.twist.linear.x, m.twist.twist.linear.y, m.twist.twist.linear.z = v
    return m


class EstimatorTest(unittest.TestCase):
    def setUp(self):
        self.delay = float(rospy.get_param("~delay", 0.08))
        self.compensation = bool(rospy.get_param("~compensation", True))
        model = rospy.get_param("uav_model")
        self.drag = [float(a) for a in model["drag"]]
        self.cond = threading.Condition()
        self.uav, self.obstacle, self.delays, self.diags = [], [], [], []
        subs = [rospy.Subscriber(topic, cls, self._store, callback_args=store, tcp_nodelay=True)
                for topic, cls, store in (("uav/predicted_state", PredictedState, self.uav),
                                          ("obstacle/predicted_state", PredictedState, self.obstacle),
                                          ("delay", DelayEstimate, self.delays),
                                          ("diagnostics", DiagnosticArray, self.diags))]
        self.source = Source(self.delay, 3.0, float(model["mass"]) * float(model["gravity"]))
        # wait until the estimator and this node are connected both ways (polling the graph
        # state: rospy offers no event for it); the source starts only then
        deadline = rospy.get_time() + TIMEOUT
        for end in [self.source.pub_cmd, self.source.pub_old, self.source.pub_uav, self.source.pub_ob] + subs:
            while end.get_num_connections() == 0 and rospy.get_time() < deadline:
                rospy.sleep(0.05)
        threading.Thread(target=self.source.run, daemon=True).start()

    def _store(self, msg, store):
        with self.cond:
            store.append(msg)
            self.cond.notify_all()

    def _wait(self, pred, what):
        with self.cond:
            self.assertTrue(self.cond.wait_for(pred, timeout=TIMEOUT), "timed out waiting for " + what)

    def _diag(self):
        return {kv.key: kv.value for kv in self.diags[-1].status[0].values} if self.diags else {}

    def test_estimator(self):
        # 4 s of traffic: ~120 loop-backs, ~380 valid odometry, obstacle inactive for the last second
        self._wait(lambda: len(self.delays) >= 110 and len(self.uav) >= 350
                   and any(not o.active for o in self.obstacle[-20:]), "delay and predictions")
        # the diagnostics come at 1 Hz: wait for one that has seen the obstacle go inactive
        self._wait(lambda: int(self._diag().get("obstacle_inactive", 0)) > 0, "diagnostics")
        with self.cond:
            uav, obstacle, delays = list(self.uav), list(self.obstacle), list(self.delays)
            diag = self._diag()

        # tau_hat converges to the scripted loop-back delay (plus ROS transport: a few ms)
        last = delays[-1]
        self.assertEqual(last.method, "cumulative")
        self.assertAlmostEqual(last.tau_hat, self.delay, delta=0.01)
        self.assertEqual(last.rejected, 0)
        self.assertAlmostEqual(sum(d.tau_new for d in delays) / len(delays), last.tau_hat, delta=1e-6)  # eq. 5

        finite = [math.isfinite(a) for m in uav for a in (m.position.x, m.position.y, m.position.z, m.velocity.x,
                                                          m.velocity.y, m.velocity.z, m.roll, m.pitch, m.tau)]
        self.assertTrue(all(finite), "a predicted state is not finite")
        self.assertTrue(all(m.active for m in uav))
        self.assertGreaterEqual(int(diag["uav_odom_non_finite"]), 10)   # the injected NaN odometry
        self.assertEqual(int(diag["uav_odom_accepted"]), int(diag["uav_predictions"]))
        self.assertEqual(diag["predictor"], "rollout" if self.compensation else "none")

        late = uav[len(uav) // 2:]  # after tau_hat has settled
        sent = self.source.sent
        for m in late:
            p_meas, v = sent[m.measurement_stamp.to_sec()]
            age = m.header.stamp.to_sec() - m.measurement_received.to_sec()
            p = (m.position.x, m.position.y, m.position.z)
            if self.compensation:
                self.assertEqual(m.predictor, "rollout")
                self.assertGreater(m.last_cmd_seq, 0)
                self.assertAlmostEqual(m.tau, self.delay + age, delta=0.012)
                # hover commands at level attitude: only drag acts, v(t) = v exp(-A t)
                for a, b, vi, k in zip(p, p_meas, v, self.drag):
                    self.assertAlmostEqual(a, b + vi * (1 - math.exp(-k * m.tau)) / k, delta=1e-5)
            else:
                self.assertEqual((m.predictor, m.tau, m.last_cmd_seq), ("none", 0.0, 0))
                self.assertEqual(list(p), p_meas)

        active = [o for o in obstacle if o.active][len(obstacle) // 4:]
        self.assertGreater(len(active), 50)
        for o in active:
            tau = o.tau
            self.assertEqual(o.predictor, "ballistic" if self.compensation else "none")
            # the obstacle's ground truth at measurement_stamp + tau (free fall, thrown every 0.5 s)
            t = o.measurement_stamp.to_sec() + 0.02 - self.source.t0
            tf = t % 0.5
            if tf + tau >= 0.5:
                continue  # the re-throw falls inside the prediction
            z_true = OB_P[2] + OB_V[2] * (tf + tau) - 0.5 * G * (tf + tau) ** 2
            self.assertAlmostEqual(o.position.z, z_true, delta=1e-3)
            if not self.compensation:
                self.assertEqual(tau, 0.0)


if __name__ == "__main__":
    rospy.init_node("check_estimator")
    rostest.rosrun("paced5g_control", "check_estimator", EstimatorTest)
