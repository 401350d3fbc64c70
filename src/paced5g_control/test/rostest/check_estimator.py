#!/usr/bin/env python3
"""rostest node: a scripted drone + link for state_estimator, and the checks on what it publishes.

It publishes ``cmd_stamped`` at 30 Hz (hover commands), loops each one back on ``cmd_old`` after
``~delay`` seconds (edge clock; every OUTLIER_EVERY-th one OUTLIER_EXTRA later, which the
estimator's outlier gate must reject), and publishes ``uav/odometry`` at 100 Hz for a drone flying at a
constant velocity (every 25th odometry is NaN, one is stamped 100 s ahead, one is at 1e6 m) and
``obstacle/odometry`` for a free-falling obstacle (child_frame_id unset: ball 0) that turns
inactive after ``~obstacle_active_for`` seconds. The drone's clock runs CLOCK_OFFSET behind the edge's: the
odometry is stamped with it and each loop-back carries the drone's time of receipt
(``onboard_stamp``, half the delay after the stamp), so the estimator must learn the offset.

The delay checks hold the estimator to the loop-back delays this node actually realised and to
eq. 5 message by message, not to the scripted delay within a tolerance: on a loaded machine this
node and the estimator stall, and a stall is a real delay sample (a CI run failed in this test
when it compared with the scripted delay). A long stall may even look like a change of the link
to the change detector (six slow loop-backs in a row): the pair where ``changes`` rose restarts
the mean, and eq. 5 is checked from there.

The obstacles (PredictedObstacles) are published with every UAV prediction while a track lives, and
with none only when that became so and then every ``obstacle_keepalive``. With ``~trace_dir`` (the PACED5G_TRACE the
launch file gives the estimator), its timing marks are checked: ``odom_cb``, ``predicted`` and
``published`` in that order for the predictions received, keyed by their measurement_stamp.

Parameters: ~delay [s], ~compensation (what the estimator under test was configured with),
~trace_dir (optional).
"""
import bisect
import copy
import glob
import math
import os
import threading
import unittest

import rospy
import rostest
from diagnostic_msgs.msg import DiagnosticArray
from nav_msgs.msg import Odometry

from paced5g_msgs import trace
from paced5g_msgs.msg import ControlStamped, DelayEstimate, PredictedObstacles, PredictedState

V = (0.5, -0.25, 0.0)      # UAV velocity [m/s]
OB_P, OB_V = (1.0, 0.0, 1.0), (-2.0, 0.0, 3.0)
G = 9.81
TIMEOUT = 20.0
OUTLIER_EVERY, OUTLIER_EXTRA = 40, 0.2   # every 40th loop-back is held 200 ms longer (a link hiccup)
CLOCK_OFFSET = -0.2        # the drone's clock - the edge's [s] (the mission's fault: 0.2 s behind)
FUTURE_AT, FAR_AT = 151, 176             # these odometry: stamped 100 s ahead, at x = 1e6 m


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
        self.looped = {}      # command seq -> its loop-back delay as realised here [s]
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
                extra = OUTLIER_EXTRA if seq % OUTLIER_EVERY == 0 else 0.0
                back = copy.deepcopy(c)   # received on board half the delay later, on the drone's clock
                back.onboard_stamp = rospy.Time.from_sec(now + 0.5 * self.delay + CLOCK_OFFSET)
                bisect.insort(pending, (now + self.delay + extra, seq, back))
                next_cmd += 1.0 / 30
            while pending and pending[0][0] <= now:
                c = pending.pop(0)[2]
                self.looped[c.seq] = rospy.get_time() - c.header.stamp.to_sec()
                self.pub_old.publish(c)
            if now >= next_odom:
                n_odom += 1
                self._odometry(now, n_odom)
                next_odom += 0.01
            rate.sleep()

    def _odometry(self, now, n):
        t = now - self.t0
        stamp = rospy.Time.from_sec(now - 0.02 + CLOCK_OFFSET)  # measured 20 ms before it reaches the edge
        m = _odom(stamp, [0.1 + V[0] * t, 1.0 + V[1] * t, 0.8], V)
        if n % 25 == 0:
            m.pose.pose.position.x = float("nan")
            self.nan_sent += 1
        elif n == FUTURE_AT:
            m.header.stamp = rospy.Time.from_sec(stamp.to_sec() + 100.0)
        elif n == FAR_AT:
            m.pose.pose.position.x = 1e6
        else:
            self.sent[stamp.to_sec()] = ([m.pose.pose.position.x, m.pose.pose.position.y, 0.8], V)
        self.pub_uav.publish(m)
        tf = t % 0.5  # the obstacle is thrown again every 0.5 s
        ob = _odom(stamp, [OB_P[0] + OB_V[0] * tf, 0.0, OB_P[2] + OB_V[2] * tf - 0.5 * G * tf * tf],
                   [OB_V[0], 0.0, OB_V[2] - G * tf])
        ob.pose.covariance[0] = 0.0 if t < self.obstacle_active_for else -1.0
        self.pub_ob.publish(ob)


def _median(values):
    return sorted(values)[len(values) // 2]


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
                                          ("obstacles/predicted_state", PredictedObstacles, self.obstacle),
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
                   and any(not m.obstacles for m in self.obstacle[-20:]), "delay and predictions")
        # the diagnostics come at 1 Hz: wait for one that has seen the obstacle go inactive
        self._wait(lambda: int(self._diag().get("obstacle_inactive", 0)) > 0, "diagnostics")
        with self.cond:
            uav, obstacle, delays = list(self.uav), list(self.obstacle), list(self.delays)
            diag = self._diag()

        # On a loaded machine this node's loop (and the estimator's callbacks) can stall: the
        # loop-back delays actually realised, not the scripted one, are what the estimator saw.
        # Each DelayEstimate says whether its own sample was folded in (samples went up by one)
        # or rejected (rejected went up by one); eq. 5 is checked message by message.
        self.assertEqual((delays[0].samples, delays[0].rejected), (1, 0), "the first loop-back was missed")
        change_samples = int(rospy.get_param("state_estimator/delay/change_samples"))
        accepted, rejected, changed, lost = [delays[0]], [], [], 0
        k = 1                       # samples in eq. 5's mean (since the start or the last change)
        for prev, d in zip(delays, delays[1:]):
            self.assertEqual(d.method, "cumulative")
            if d.changes != prev.changes:   # the detector restarted the mean (a stall: see the docstring)
                changed.append(d)
                k = change_samples
                accepted = []
            elif (d.samples, d.rejected) == (prev.samples + 1, prev.rejected):
                accepted.append(d)
                k += 1
                # eq. 5: tau_hat(k+1) = tau_hat(k) + (tau_new - tau_hat(k)) / (k+1)
                self.assertAlmostEqual(d.tau_hat, prev.tau_hat + (d.tau_new - prev.tau_hat) / k, delta=1e-12)
            elif (d.samples, d.rejected) == (prev.samples, prev.rejected + 1):
                rejected.append(d)
                self.assertEqual(d.tau_hat, prev.tau_hat)
            else:  # a DelayEstimate dropped on the way (a stalled subscriber): this pair says nothing
                lost += 1
        self.assertLessEqual(lost, 2, "DelayEstimates lost on the way")
        self.assertLessEqual(len(changed), 4, "the change detector fired on a steady link")
        looped = [self.source.looped[d.cmd_seq] for d in delays]
        self.assertAlmostEqual(_median(looped), self.delay, delta=0.005)   # most loop-backs: as scripted
        median = _median([d.tau_new for d in delays])
        # only real outliers are rejected (the gate: 6 robust sigmas, at least 6 x 10 ms)
        for d in rejected:
            self.assertGreater(abs(d.tau_new - median), 0.05, "a plausible sample was rejected")
        hiccups = [d.cmd_seq for d in delays if d.cmd_seq % OUTLIER_EVERY == 0]
        self.assertGreaterEqual(len(hiccups), 2)
        self.assertLessEqual(set(hiccups), {d.cmd_seq for d in rejected}, "a held loop-back was folded in")
        # and every sample far off (a held loop-back, a long stall of either node) is rejected
        for d in delays[10:]:
            if abs(d.tau_new - median) > 0.1 and d not in changed:
                self.assertIn(d, rejected, "a sample %.0f ms off the median was folded in"
                              % (1e3 * (d.tau_new - median)))
        # each sample is the realised loop-back plus ROS transport on loopback (>= 0, ms)
        transport = [d.tau_new - t for d, t in zip(delays, looped)]
        self.assertGreaterEqual(min(transport), -1e-3)
        self.assertLess(_median(transport), 0.01)
        last = delays[-1]
        # tau_hat, eq. 5's mean of the accepted samples: their realised loop-back plus transport
        if not changed:
            mean_looped = sum(self.source.looped[d.cmd_seq] for d in accepted) / len(accepted)
            self.assertGreaterEqual(last.tau_hat, mean_looped - 1e-3)
            self.assertLess(last.tau_hat, mean_looped + 0.01)
        else:   # restarted from a median of six, then eq. 5: near the recent samples
            self.assertLess(abs(last.tau_hat - _median([d.tau_new for d in delays[-30:]])), 0.02)
        # the drone's clock, from the loop-backs: t2 - (t1 + t4)/2 = offset - transport/2
        self.assertTrue(last.clock_synced)
        self.assertLess(abs(last.clock_offset - CLOCK_OFFSET), 0.005)
        self.assertAlmostEqual(last.clock_offset_error, 0.5 * self.delay, delta=0.005)
        tau_hats = [(d.header.stamp.to_sec(), d.tau_hat) for d in delays]

        finite = [math.isfinite(a) for m in uav for a in (m.position.x, m.position.y, m.position.z, m.velocity.x,
                                                          m.velocity.y, m.velocity.z, m.roll, m.pitch, m.tau)]
        self.assertTrue(all(finite), "a predicted state is not finite")
        self.assertTrue(all(m.active for m in uav))
        self.assertGreaterEqual(int(diag["uav_odom_non_finite"]), 10)   # the injected NaN odometry
        # the stamp 100 s ahead and the 1e6 m one refused, nothing else (no lock-out after them)
        self.assertEqual((int(diag.get("uav_odom_future", 0)), int(diag.get("uav_odom_outside_volume", 0))), (1, 1))
        self.assertEqual(int(diag.get("uav_odom_out_of_order", 0)) + int(diag.get("uav_odom_resync", 0)), 0)
        self.assertEqual(int(diag["uav_odom_accepted"]), int(diag["uav_predictions"]))
        self.assertEqual(diag["predictor"], "rollout" if self.compensation else "none")

        late = uav[len(uav) // 2:]  # after tau_hat has settled
        sent = self.source.sent
        for m in late:
            self.assertTrue(m.clock_synced)
            self.assertLess(abs(m.clock_offset - CLOCK_OFFSET), 0.005)
            p_meas, v = sent[m.measurement_stamp.to_sec()]
            age = m.header.stamp.to_sec() - m.measurement_received.to_sec()
            p = (m.position.x, m.position.y, m.position.z)
            if self.compensation:
                self.assertEqual(m.predictor, "rollout")
                self.assertGreater(m.last_cmd_seq, 0)
                # tau = tau_hat + age, with the tau_hat of the latest loop-back folded in before the
                # prediction: that of the last one that arrived before it, or (still waiting for the
                # estimator's lock then) the one before that
                before = [th for t, th in tau_hats if t <= m.header.stamp.to_sec()][-2:]
                self.assertLess(min(abs(m.tau - age - th) for th in before), 1e-6)
                # hover commands at level attitude: drag and the observer's bias d act,
                # v_dot = d - A v, so p(tau) = p + v (1 - e^{-A tau}) / A + d (tau - (1 - e^{-A tau}) / A) / A
                d = (m.disturbance.x, m.disturbance.y, m.disturbance.z)
                for a, b, vi, k, di in zip(p, p_meas, v, self.drag, d):
                    e = (1 - math.exp(-k * m.tau)) / k
                    self.assertAlmostEqual(a, b + vi * e + di * (m.tau - e) / k, delta=1e-5)
                # this drone flies at a constant velocity against the model's drag: the observer
                # learns exactly the acceleration that explains it, d = A v
                for di, vi, k in zip(d, v, self.drag):
                    self.assertLessEqual(abs(di - k * vi), 0.2 * abs(k * vi) + 0.01, "d %r for A v" % (d,))
                # frozen is right too when this node stalls: no loop-back for input_timeout
                self.assertIn(m.disturbance_state, ("active", "frozen"))
            else:
                self.assertEqual((m.predictor, m.tau, m.last_cmd_seq), ("none", 0.0, 0))
                self.assertEqual(list(p), p_meas)

        active = [o.state for m in obstacle for o in m.obstacles if o.state.active]
        active = active[len(active) // 4:]
        self.assertGreater(len(active), 50)
        for o in active:
            tau = o.tau
            self.assertEqual(o.predictor, "kalman" if self.compensation else "none")
            # the obstacle's ground truth at measurement_stamp + tau (free fall, thrown every 0.5 s)
            t = o.measurement_stamp.to_sec() - CLOCK_OFFSET + 0.02 - self.source.t0
            tf = t % 0.5
            if tf + tau >= 0.5:
                continue  # the re-throw falls inside the prediction
            z_true = OB_P[2] + OB_V[2] * (tf + tau) - 0.5 * G * (tf + tau) ** 2
            self.assertAlmostEqual(o.position.z, z_true, delta=1e-3)
            if not self.compensation:
                self.assertEqual(tau, 0.0)
        self._check_obstacle_cadence(obstacle)
        self._check_trace(uav)

    def _check_obstacle_cadence(self, obstacle):
        """A live track: every UAV prediction (~100 Hz); none: at once (its end), then every keep-alive."""
        keepalive = float(rospy.get_param("state_estimator/obstacle_keepalive"))
        made = [(m.header.stamp.to_sec(), any(o.track != "ended" for o in m.obstacles)) for m in obstacle]
        last_active = max(i for i, (_, a) in enumerate(made) if a)
        absent = [t for t, a in made[last_active + 1:]]
        self.assertGreaterEqual(len(absent), 3)
        self.assertLess(absent[0] - made[last_active][0], 0.05, "the obstacle's going absent was not sent at once")
        gaps = [b - a for a, b in zip(absent, absent[1:])]
        self.assertGreaterEqual(min(gaps), keepalive - 1e-6, "an absent obstacle was sent more often than its keep-alive")
        active = [t for t, a in made if a]
        self.assertLess(sorted(b - a for a, b in zip(active, active[1:]))[len(active) // 2], 0.02,
                        "an active obstacle is not sent with every UAV prediction")

    def _check_trace(self, uav):
        directory = rospy.get_param("~trace_dir", "")
        if not directory:
            return
        keys = {trace.stamp_ns(m.measurement_stamp) for m in uav}
        done = []
        deadline = rospy.get_time() + 5.0     # the tracer appends every 0.5 s
        while rospy.get_time() < deadline:
            marks = {}
            for path in glob.glob(os.path.join(directory, "state_estimator-*.csv")):
                for event, key, _value, t in trace.read(path):
                    marks.setdefault(key, {}).setdefault(event, t)
            done = [k for k in keys if len(marks.get(k, {})) == 3]
            if len(done) >= 0.9 * len(keys):
                break
            rospy.sleep(0.2)
        self.assertGreaterEqual(len(done), 0.9 * len(keys), "timing marks missing")
        for k in done:
            m = marks[k]
            self.assertLessEqual(m["odom_cb"], m["predicted"])
            self.assertLessEqual(m["predicted"], m["published"])


if __name__ == "__main__":
    rospy.init_node("check_estimator")
    rostest.rosrun("paced5g_control", "check_estimator", EstimatorTest)
