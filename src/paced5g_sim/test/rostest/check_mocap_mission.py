#!/usr/bin/env python3
"""rostest: check_mission.py's flights and checks, flown through the motion-capture path, plus
what that path must show in the onboard bag: the odometry is mocap_to_odometry's (twist
covariance set, twist in the body frame), the scripted occlusions are gaps in it, and its
velocity follows the simulator's truth across them without a spike."""
import math
import os
import sys

import numpy as np
import rosbag
import rospy
import rostest
import yaml

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from check_mission import MissionTest  # noqa: E402  (the flights and their checks, shared)

from paced5g_msgs.rotations import rotate_to_world  # noqa: E402


def onboard_odometry(run_dir):
    """(stamps, world velocities (n, 3), twist covariance traces, child ids) of onboard.bag's
    uav/odometry; the ground truth's (stamps, velocities); the scenario's origin (the first
    thrust: the first ground truth with the motors unlocked), on which the occlusions are timed."""
    odo, gt, t0 = [], [], []
    with rosbag.Bag(os.path.join(run_dir, "onboard.bag")) as bag:
        for topic, m, _ in bag.read_messages(topics=["/uav/odometry", "/sim/ground_truth"]):
            if topic == "/uav/odometry":
                q, v = m.pose.pose.orientation, m.twist.twist.linear
                odo.append((m.header.stamp.to_sec(), rotate_to_world(q.x, q.y, q.z, q.w, (v.x, v.y, v.z)),
                            m.twist.covariance[0] + m.twist.covariance[7] + m.twist.covariance[14], m.child_frame_id))
            else:
                gt.append((m.header.stamp.to_sec(), (m.velocity.x, m.velocity.y, m.velocity.z)))
                if not m.motors_locked:
                    t0.append(m.header.stamp.to_sec())
    odo.sort()
    gt.sort()
    return ((np.array([o[0] for o in odo]), np.array([o[1] for o in odo]), np.array([o[2] for o in odo]),
             {o[3] for o in odo}), (np.array([g[0] for g in gt]), np.array([g[1] for g in gt])), min(t0))


class MocapMissionTest(MissionTest):
    def _s1(self):
        run, window, spec = self._run(True)
        (t, v, tr, children), (tg, vg), t0 = onboard_odometry(run.source)
        inside = (t >= window[0]) & (t <= window[1])
        truth = np.column_stack([np.interp(t, tg, vg[:, i]) for i in range(3)])
        occ = yaml.safe_load(spec.extra_onboard_args["mocap_occlusions"])
        return t, v, tr, children, truth, inside, [(t0 + a, t0 + a + d) for a, d in occ]

    def _gaps(self, t):
        """(start, end) of every stamp gap of 95 ms or more."""
        i = np.nonzero(np.diff(t) >= 0.095)[0]
        return list(zip(t[i].tolist(), t[i + 1].tolist()))

    def test_odometry_is_the_mocap_nodes(self):
        t, _, tr, children, _, _, _ = self._s1()
        self.assertEqual(children, {"uav"})
        self.assertGreater(len(t), 1000)
        self.assertTrue(np.all(tr > 0.0), "a uav/odometry without twist covariance: not mocap_to_odometry's")

    def test_occlusions_are_gaps(self):
        """Each scripted occlusion is one gap of 100-130 ms in the odometry, where it was scripted.
        (Other gaps would be the simulator's pacer shifting its schedule on a starved machine:
        logged, not judged here; the tracking test judges their effect.)"""
        t, _, _, _, _, _, occ = self._s1()
        gaps = self._gaps(t)
        rospy.loginfo("uav/odometry gaps >= 95 ms [s after the first]: %s; occlusions scripted at %s",
                      [(round(a - t[0], 3), round(b - a, 4)) for a, b in gaps], [round(a - t[0], 3) for a, _ in occ])
        self.assertEqual(len(occ), int(self.p["occlusions"]))
        for a, b in occ:
            hit = [g for g in gaps if g[0] <= a + 0.011 and g[1] >= b - 0.011]
            self.assertEqual(len(hit), 1, "occlusion %.3f-%.3f: gaps %s" % (a, b, gaps))
            self.assertLess(hit[0][1] - hit[0][0], 0.13)

    def test_velocity_follows_the_truth_across_the_occlusions(self):
        t, v, _, _, truth, inside, occ = self._s1()
        err = np.linalg.norm(v - truth, axis=1)
        rms = math.sqrt(float(np.mean(err[inside] ** 2)))
        after = [float(np.max(err[(t >= b) & (t < b + 0.3)])) for _, b in occ]
        rospy.loginfo("odometry velocity vs truth over the lap: RMS %.4f m/s, max %.4f m/s; max in the 0.3 s after "
                      "each occlusion: %s m/s", rms, float(np.max(err[inside])), np.round(after, 4).tolist())
        self.assertLessEqual(rms, float(self.p["max_velocity_rms"]))
        self.assertEqual(len(after), int(self.p["occlusions"]))
        self.assertLessEqual(max(after), float(self.p["max_velocity_error_after_gap"]))


if __name__ == "__main__":
    rospy.init_node("check_mission")
    rostest.rosrun("paced5g_sim", "check_mocap_mission", MocapMissionTest, sys.argv)
