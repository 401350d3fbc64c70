#!/usr/bin/env python3
"""rostest node: the live view's frames, rates, sphere sizes and transform, and that it empties.

Plays ``mpc/diagnostics`` (a 3-point plan), ``reference``, ``obstacles/predicted_state`` (one
confirmed track, one tentative, one ended) and ``uav/odometry`` at 30 Hz for a measurement window,
then stops them. Checks: every path and marker is in ``world``; the transform is world -> uav at
the odometry's pose; paths, markers and the transform come at live_view/publish_rate (+-15 %); the
clearance sphere's diameter is 2 (r_s + r_d) and the ball's 2 r_d; the ended track is not drawn;
after max_age without input the view is empty (not frozen).
"""
import threading
import unittest

import rospy
import rostest
from nav_msgs.msg import Odometry, Path
from tf2_msgs.msg import TFMessage
from visualization_msgs.msg import Marker, MarkerArray

from paced5g_control.live_view import LiveViewParams
from paced5g_control.params import NmpcConfig
from paced5g_msgs.msg import MpcDiagnostics, PredictedObstacle, PredictedObstacles, ReferenceHorizon, ReferencePoint

WINDOW = 3.0     # [s] of steady input measured
TIMEOUT = 20.0


class LiveViewTest(unittest.TestCase):
    def setUp(self):
        self.params = LiveViewParams.from_dict(rospy.get_param("live_view"))
        self.nmpc = NmpcConfig.from_dict(rospy.get_param("nmpc"))
        self.cond = threading.Condition()
        self.got = {"plan": [], "reference": [], "markers": [], "tf": []}
        for name, cls in (("plan", Path), ("reference", Path), ("markers", MarkerArray)):
            rospy.Subscriber("live_view/" + name, cls, self.recorder(name), queue_size=100)
        rospy.Subscriber("/tf", TFMessage, self.recorder("tf"), queue_size=100)
        self.pubs = [rospy.Publisher(t, c, queue_size=10) for t, c in (
            ("mpc/diagnostics", MpcDiagnostics), ("reference", ReferenceHorizon),
            ("obstacles/predicted_state", PredictedObstacles), ("uav/odometry", Odometry))]
        self.playing = True

    def recorder(self, name):
        def record(msg):
            with self.cond:
                self.got[name].append((rospy.get_time(), msg))
                self.cond.notify_all()
        return record

    def wait(self, pred):
        end = rospy.get_time() + TIMEOUT
        with self.cond:
            while not pred() and rospy.get_time() < end and not rospy.is_shutdown():
                self.cond.wait(0.1)
            return pred()

    def inputs(self):
        plan = MpcDiagnostics(predicted_positions=[0.0, 0.0, 1.0, 0.1, 0.0, 1.0, 0.2, 0.0, 1.0])
        ref = ReferenceHorizon(points=[ReferencePoint() for _ in range(4)])
        for i, pt in enumerate(ref.points):
            pt.position.x, pt.position.z = 0.1 * i, 1.0
        tracks = PredictedObstacles()
        for oid, x, active, track in ((0, 1.0, True, "confirmed"), (1, 2.0, False, "tentative"), (2, 3.0, False, "ended")):
            o = PredictedObstacle(id=oid, track=track)
            o.state.active, o.state.position.x, o.state.position.z = active, x, 1.0
            tracks.obstacles.append(o)
        odom = Odometry()
        odom.header.frame_id, odom.child_frame_id = "world", "uav"
        odom.pose.pose.position.x, odom.pose.pose.position.z = 0.5, 1.2
        odom.pose.pose.orientation.z, odom.pose.pose.orientation.w = 0.6, 0.8
        return plan, ref, tracks, odom

    def play(self):
        msgs = self.inputs()
        rate = rospy.Rate(30.0)
        while self.playing and not rospy.is_shutdown():
            for pub, msg in zip(self.pubs, msgs):
                pub.publish(msg)
            rate.sleep()

    def test_frames_rates_sizes_and_emptying(self):
        player = threading.Thread(target=self.play, daemon=True)
        player.start()
        self.assertTrue(self.wait(lambda: any(len(m.markers) > 1 for _, m in self.got["markers"])), "no markers")
        t0 = rospy.get_time()
        self.assertTrue(self.wait(lambda: rospy.get_time() > t0 + WINDOW and len(self.got["tf"]) > 0))
        self.playing = False
        player.join(2.0)
        t1 = rospy.get_time()
        hz = self.params.publish_rate
        for name in ("plan", "reference", "markers", "tf"):
            n = len([t for t, _ in self.got[name] if t0 <= t < t0 + WINDOW])
            self.assertAlmostEqual(n / WINDOW, hz, delta=0.15 * hz, msg=name)
        _, plan = [x for x in self.got["plan"] if x[0] < t1][-1]
        self.assertEqual(plan.header.frame_id, "world")
        self.assertEqual([round(p.pose.position.x, 6) for p in plan.poses], [0.0, 0.1, 0.2])
        _, ref = [x for x in self.got["reference"] if x[0] < t1][-1]
        self.assertEqual(len(ref.poses), 4)
        _, markers = [x for x in self.got["markers"] if x[0] < t1][-1]
        self.assertEqual(markers.markers[0].action, Marker.DELETEALL)
        drawn = {(m.ns, m.id): m for m in markers.markers[1:]}
        self.assertEqual(set(drawn), {("obstacle", 0), ("clearance", 0), ("obstacle", 1), ("clearance", 1), ("uav", 0)})
        self.assertTrue(all(m.header.frame_id == "world" for m in markers.markers))
        self.assertAlmostEqual(drawn["clearance", 0].scale.x, 2.0 * (self.nmpc.r_s + self.nmpc.r_d), places=9)
        self.assertAlmostEqual(drawn["obstacle", 0].scale.x, 2.0 * self.nmpc.r_d, places=9)
        self.assertGreater(drawn["obstacle", 0].color.r, drawn["obstacle", 1].color.r)   # avoided: red
        self.assertAlmostEqual(drawn["obstacle", 1].pose.position.x, 2.0)
        self.assertAlmostEqual(drawn["uav", 0].lifetime.to_sec(), 2.0 / hz, places=6)
        _, tf = [x for x in self.got["tf"] if x[0] < t1][-1]
        (tr,) = tf.transforms
        self.assertEqual((tr.header.frame_id, tr.child_frame_id), ("world", "uav"))
        self.assertAlmostEqual(tr.transform.translation.x, 0.5)
        self.assertAlmostEqual(tr.transform.rotation.z, 0.6)
        # inputs stopped: after max_age the paths are empty and only the DELETEALL is sent
        late = t1 + self.params.max_age + 2.0 / hz
        self.assertTrue(self.wait(lambda: any(t > late for t, _ in self.got["markers"])))
        _, markers = [x for x in self.got["markers"] if x[0] > late][-1]
        self.assertEqual([m.action for m in markers.markers], [Marker.DELETEALL])
        _, plan = [x for x in self.got["plan"] if x[0] > late - 1.0 / hz][-1]
        self.assertEqual(plan.poses, [])


if __name__ == "__main__":
    rospy.init_node("check_live_view")
    rostest.rosrun("paced5g_control", "live_view", LiveViewTest)
